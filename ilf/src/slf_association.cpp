#include "slf_association.hpp"

#include <algorithm>
#include <string>
#include <utility>

#include "slf_math.hpp"
#include "slf_triangulation.hpp"

namespace tilf::ilf::slf {
namespace {

// owner: light index, or one of these.
constexpr int kFree = -1, kDropped = -2;

struct Association {
  std::vector<int> owner;  // per blob
  std::vector<std::vector<int>> members;
  std::vector<Vec3> points;  // per light, its last triangulation
  std::vector<char> alive;
};

void drop(const BlobRays& rays, int b, SlfReport& rep, std::string message) {
  rep.dropped.push_back(rays.blobs[b]);
  rep.messages.push_back(std::move(message));
}

// The best free blob per probe (other than `fixed`'s probe) whose ray passes near x.
std::vector<int> support(const BlobRays& rays, const std::vector<int>& owner, const Vec3& x,
                         int fixed, double& score) {
  const std::span<const LightBlob> blobs = rays.blobs;
  std::vector<int> best(rays.probes.size(), -1);
  std::vector<float> best_miss(rays.probes.size(), 1.0f);
  for (int b = 0; b < rays.size(); ++b) {
    if (owner[b] != kFree || blobs[b].probe == blobs[fixed].probe) continue;
    const float mb = rays.miss(x, b);
    if (mb <= best_miss[blobs[b].probe]) {
      best_miss[blobs[b].probe] = mb;
      best[blobs[b].probe] = b;
    }
  }
  std::vector<int> s{fixed};
  score = rays.miss(x, fixed);
  for (std::size_t k = 0; k < rays.probes.size(); ++k) {
    if (best[k] >= 0) {
      s.push_back(best[k]);
      score += best_miss[k];
    }
  }
  return s;
}

// More probes first, then the tighter bundle (mean normalised miss).
bool better_support(const std::vector<int>& s, double score, const std::vector<int>& than,
                    double than_score) {
  return s.size() > than.size() ||
         (s.size() == than.size() &&
          score / s.size() < than_score / std::max<std::size_t>(1, than.size()));
}

// The best-supported light through free blob b (of probe r): b paired with every other free
// blob, the pair's point supported by the free blobs of the other probes.
std::vector<int> best_support_of(const BlobRays& rays, const std::vector<int>& owner, int b, int r,
                                 double& b_score) {
  const std::span<const LightBlob> blobs = rays.blobs;
  std::vector<int> b_support;
  b_score = 0.0;
  for (int c = 0; c < rays.size(); ++c) {
    if (owner[c] != kFree || blobs[c].probe == r) continue;
    const Vec3 os[2] = {rays.origin(b), rays.origin(c)};
    const Vec3 ds[2] = {blobs[b].direction, blobs[c].direction};
    const auto t = triangulate_angular(os, ds, rays.min_angle);
    if (!t || rays.miss(t->point, b) > 1.0f || rays.miss(t->point, c) > 1.0f) continue;
    double score = 0.0;
    std::vector<int> s = support(rays, owner, t->point, b, score);
    if (better_support(s, score, b_support, b_score)) {
      b_support = std::move(s);
      b_score = score;
    }
  }
  return b_support;
}

// Greedy hypotheses: seed from the probe with the most free blobs (it sees the most lights),
// pair each of its blobs with every other free blob, keep the best-supported point.
void seed_lights(const BlobRays& rays, Association& a, SlfReport& rep) {
  const std::span<const LightBlob> blobs = rays.blobs;
  const int nb = rays.size();
  for (;;) {
    std::vector<int> count(rays.probes.size(), 0);
    for (int b = 0; b < nb; ++b)
      count[blobs[b].probe] += a.owner[b] == kFree;
    const int r = static_cast<int>(std::max_element(count.begin(), count.end()) - count.begin());
    if (count[r] == 0) break;
    std::vector<int> best_support;
    double best_score = 0.0;
    for (int b = 0; b < nb; ++b) {
      if (a.owner[b] != kFree || blobs[b].probe != r) continue;
      double b_score = 0.0;
      std::vector<int> b_support = best_support_of(rays, a.owner, b, r, b_score);
      if (b_support.size() < 2) {
        a.owner[b] = kDropped;
        drop(rays, b, rep,
             "probe " + std::to_string(r) + ": blob towards (" + num(blobs[b].direction.x) + ", " +
                 num(blobs[b].direction.y) + ", " + num(blobs[b].direction.z) +
                 ") has no counterpart in another probe: a light seen once cannot be "
                 "triangulated");
        continue;
      }
      if (better_support(b_support, b_score, best_support, best_score)) {
        best_support = std::move(b_support);
        best_score = b_score;
      }
    }
    if (best_support.empty()) continue;
    for (int b : best_support)
      a.owner[b] = static_cast<int>(a.members.size());
    a.members.push_back(std::move(best_support));
  }
}

// Each live light's point from its blobs; a light whose rays no longer fix a point frees them.
void retriangulate(const BlobRays& rays, Association& a) {
  for (std::size_t j = 0; j < a.members.size(); ++j) {
    if (!a.alive[j]) continue;
    const auto t = rays.triangulate(a.members[j]);
    if (!t) {
      a.alive[j] = 0;
      for (int b : a.members[j])
        a.owner[b] = kFree;
      a.members[j].clear();
      continue;
    }
    a.points[j] = t->point;
  }
}

// Merge: two lights at (nearly) one point, seen by disjoint probe sets.
void merge_converged(const BlobRays& rays, Association& a) {
  for (std::size_t j = 0; j < a.members.size(); ++j) {
    for (std::size_t k = j + 1; k < a.members.size() && a.alive[j]; ++k) {
      if (!a.alive[k]) continue;
      bool disjoint = true;
      for (int x : a.members[j]) {
        for (int y : a.members[k])
          disjoint = disjoint && rays.blobs[x].probe != rays.blobs[y].probe;
      }
      if (!disjoint ||
          glm::length(a.points[j] - a.points[k]) > rays.tol(a.points[j], a.members[k][0])) {
        continue;
      }
      a.members[j].insert(a.members[j].end(), a.members[k].begin(), a.members[k].end());
      for (int b : a.members[k])
        a.owner[b] = static_cast<int>(j);
      a.members[k].clear();
      a.alive[k] = 0;
    }
  }
}

// Every blob to the live light whose point its ray passes nearest, one blob per probe and
// light; lights left with fewer than two blobs die. Returns whether any owner changed.
bool reassign(const BlobRays& rays, Association& a) {
  const std::span<const LightBlob> blobs = rays.blobs;
  const int nb = rays.size();
  std::vector<int> next(nb, kFree);
  std::vector<float> next_miss(nb, kInf);
  for (int b = 0; b < nb; ++b) {
    if (a.owner[b] == kDropped) {
      next[b] = kDropped;
      continue;
    }
    for (std::size_t j = 0; j < a.members.size(); ++j) {
      if (!a.alive[j]) continue;
      const float mb = rays.miss(a.points[j], b);
      if (mb <= 1.0f && mb < next_miss[b]) {
        next_miss[b] = mb;
        next[b] = static_cast<int>(j);
      }
    }
  }
  // One blob per probe and light: the nearest.
  for (int x = 0; x < nb; ++x) {
    for (int y = x + 1; y < nb; ++y) {
      if (next[x] < 0 || next[x] != next[y] || blobs[x].probe != blobs[y].probe) continue;
      (next_miss[x] <= next_miss[y] ? next[y] : next[x]) = kFree;
    }
  }
  const bool changed = next != a.owner;
  a.owner = next;
  for (auto& m : a.members)
    m.clear();
  for (int b = 0; b < nb; ++b) {
    if (a.owner[b] >= 0) a.members[a.owner[b]].push_back(b);
  }
  for (std::size_t j = 0; j < a.members.size(); ++j) {
    if (a.members[j].size() < 2) a.alive[j] = 0;
    if (!a.alive[j]) {
      for (int b : a.members[j])
        a.owner[b] = kFree;
      a.members[j].clear();
    }
  }
  return changed;
}

void refine(const BlobRays& rays, Association& a) {
  a.points.assign(a.members.size(), Vec3(0.0f));
  a.alive.assign(a.members.size(), 1);
  for (int it = 0; it <= rays.options.refine_iterations; ++it) {
    retriangulate(rays, a);
    merge_converged(rays, a);
    if (it == rays.options.refine_iterations) break;
    if (!reassign(rays, a)) break;
  }
}

}  // namespace

float BlobRays::tol(const Vec3& x, int b) const {
  const float pixel = kPi / static_cast<float>(probes[blobs[b].probe].image.height);
  return options.association_distance +
         (options.association_angle + options.association_pixels * pixel) *
             glm::length(x - origin(b));
}

float BlobRays::miss(const Vec3& x, int b) const {
  return ray_distance(x, origin(b), blobs[b].direction) / tol(x, b);
}

std::optional<RayTriangulation> BlobRays::triangulate(const std::vector<int>& members) const {
  std::vector<Vec3> os, ds;
  for (int b : members) {
    os.push_back(origin(b));
    ds.push_back(blobs[b].direction);
  }
  return triangulate_angular(os, ds, min_angle);
}

std::vector<std::vector<int>> associate(const BlobRays& rays, SlfReport& report) {
  Association a;
  a.owner.assign(rays.size(), kFree);
  seed_lights(rays, a, report);
  refine(rays, a);
  for (int b = 0; b < rays.size(); ++b) {
    if (a.owner[b] != kFree) continue;
    a.owner[b] = kDropped;
    drop(rays, b, report,
         "probe " + std::to_string(rays.blobs[b].probe) +
             ": blob left without a light after refinement (no other probe's ray agrees)");
  }
  for (std::size_t j = 0; j < a.members.size(); ++j) {
    if (!a.alive[j]) a.members[j].clear();
  }
  return std::move(a.members);
}

}  // namespace tilf::ilf::slf
