#include <tilf/tracking/change_detector.hpp>

#include <algorithm>
#include <cmath>

namespace tilf::tracking {

const char* event_kind_name(TrackerEvent::Kind kind) {
  switch (kind) {
    case TrackerEvent::Kind::Change:
      return "change";
    case TrackerEvent::Kind::Lost:
      return "lost";
    case TrackerEvent::Kind::Found:
      return "found";
  }
  return "?";
}

void ChangeDetector::Accumulator::add(const LightObservation& o) {
  ++count;
  position += glm::dvec3(o.position);
  direction += glm::dvec3(o.direction);
  if (o.on) (*o.on ? on_count : off_count) += 1;
  // An off light's brightness says nothing about the intensity it will have when back on.
  if (o.intensity && o.on.value_or(true)) {
    intensity += *o.intensity;
    ++intensity_count;
  }
}

LightChange ChangeDetector::Accumulator::mean(const std::string& id,
                                              const std::optional<LightChange>& fallback) const {
  LightChange c;
  c.id = id;
  c.position = Vec3(position / static_cast<double>(count));
  const double len = glm::length(direction);
  c.direction = len > 0.0 ? Vec3(direction / len) : Vec3(0.0f, -1.0f, 0.0f);
  if (intensity_count > 0) {
    c.intensity = static_cast<float>(intensity / intensity_count);
  } else if (fallback && fallback->intensity) {
    c.intensity = fallback->intensity;
  }
  if (on_count + off_count > 0) {
    c.on = on_count >= off_count;
  } else if (fallback && fallback->on) {
    c.on = fallback->on;
  }
  return c;
}

ChangeDetector::ChangeDetector(std::vector<std::string> lights, const ChangeThresholds& thresholds)
    : lights_(std::move(lights)), thresholds_(thresholds), tracks_(lights_.size()) {}

namespace {

float angle_deg(const Vec3& a, const Vec3& b) {
  return glm::degrees(std::acos(std::clamp(glm::dot(a, b), -1.0f, 1.0f)));
}

}  // namespace

ChangeDetector::Limits ChangeDetector::limits(const Track& tr) const {
  const auto& t = thresholds_;
  const auto k = static_cast<double>(t.noise_factor);
  // Until a few still frames have been seen the noise is unknown: configured values only.
  if (tr.noise.samples < 3) return {t.position, t.direction_deg, t.intensity};
  return {static_cast<float>(std::max<double>(t.position, k * std::sqrt(tr.noise.position2))),
          static_cast<float>(std::max<double>(t.direction_deg, k * std::sqrt(tr.noise.direction2))),
          static_cast<float>(std::max<double>(t.intensity, k * std::sqrt(tr.noise.intensity2)))};
}

ChangeThresholds ChangeDetector::effective_thresholds(std::size_t i) const {
  ChangeThresholds t = thresholds_;
  const Limits l = limits(tracks_[i]);
  t.position = l.position;
  t.direction_deg = l.direction_deg;
  t.intensity = l.intensity;
  return t;
}

void ChangeDetector::learn_noise(Track& tr, const LightObservation& o) const {
  const LightChange& e = *tr.emitted;
  // α = 0.1: about the last ten still frames, quick enough to learn within one still spell.
  constexpr double a = 0.1;
  const double w = tr.noise.samples == 0 ? 1.0 : a;
  const double dp = glm::length(o.position - *e.position);
  const double dd = angle_deg(o.direction, *e.direction);
  tr.noise.position2 += w * (dp * dp - tr.noise.position2);
  tr.noise.direction2 += w * (dd * dd - tr.noise.direction2);
  if (o.intensity && e.intensity && o.on.value_or(true) && e.on.value_or(true)) {
    const double di = (*o.intensity - *e.intensity) / std::max(*e.intensity, 1e-3f);
    tr.noise.intensity2 += w * (di * di - tr.noise.intensity2);
  }
  ++tr.noise.samples;
}

bool ChangeDetector::differs(const LightChange& e, const LightObservation& o, const Limits& l,
                             float scale) const {
  LightChange c;
  c.position = o.position;
  c.direction = o.direction;
  c.intensity = o.intensity;
  c.on = o.on;
  return differs(e, c, l, scale);
}

bool ChangeDetector::differs(const LightChange& e, const LightChange& c, const Limits& l,
                             float scale) const {
  if (glm::length(*c.position - *e.position) > scale * l.position) return true;
  if (angle_deg(*c.direction, *e.direction) > scale * l.direction_deg) return true;
  if (c.on && e.on && *c.on != *e.on) return scale >= 1.0f;  // on/off has no "half" change
  const bool both_on = c.on.value_or(true) && e.on.value_or(true);
  if (both_on && c.intensity && e.intensity) {
    const float ref = std::max(*e.intensity, 1e-3f);
    if (std::abs(*c.intensity - *e.intensity) / ref > scale * l.intensity) return true;
  }
  return false;
}

std::vector<TrackerEvent> ChangeDetector::update(
    std::int64_t t_ns, std::int64_t frame,
    const std::vector<std::optional<LightObservation>>& observations) {
  std::vector<TrackerEvent> events;
  const auto emit = [&](std::size_t i, TrackerEvent::Kind kind, bool settled) {
    TrackerEvent ev;
    ev.kind = kind;
    ev.t_ns = t_ns;
    ev.frame = frame;
    ev.light = lights_[i];
    ev.state = tracks_[i].emitted.value_or(LightChange{lights_[i]});
    ev.settled = settled;
    events.push_back(std::move(ev));
  };
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    Track& tr = tracks_[i];
    const auto& obs = i < observations.size() ? observations[i] : std::nullopt;
    if (!obs) {
      // Hold: the emitted state stays; a confirmation in progress does not survive a gap.
      tr.pending.clear();
      ++tr.missed;
      if (!tr.lost && tr.missed >= thresholds_.lost_frames) {
        tr.lost = true;
        emit(i, TrackerEvent::Kind::Lost, false);
      }
      continue;
    }
    tr.missed = 0;
    if (tr.lost) {
      tr.lost = false;
      emit(i, TrackerEvent::Kind::Found, false);
    }
    const Limits lim = limits(tr);
    if (!tr.emitted || differs(*tr.emitted, *obs, lim, 1.0f)) {
      tr.pending.add(*obs);
      tr.still.clear();
      tr.settled = false;
      if (tr.pending.count >= thresholds_.confirm_frames) {
        tr.emitted = tr.pending.mean(lights_[i], tr.emitted);
        tr.pending.clear();
        emit(i, TrackerEvent::Kind::Change, false);
      }
      continue;
    }
    tr.pending.clear();
    tr.still.add(*obs);
    learn_noise(tr, *obs);
    if (!tr.settled && tr.still.count >= thresholds_.settle_frames) {
      tr.settled = true;
      const LightChange mean = tr.still.mean(lights_[i], tr.emitted);
      if (differs(*tr.emitted, mean, lim, thresholds_.settle_fraction)) {
        tr.emitted = mean;
        emit(i, TrackerEvent::Kind::Change, true);
      }
    }
  }
  return events;
}

}  // namespace tilf::tracking
