#include <tilf/capture/sidecar_json.hpp>
#include <tilf/render/json_reader.hpp>
#include <tilf/tracking/camera_files.hpp>
#include <tilf/tracking/room_tags.hpp>
#include <tilf/tracking/tag_detector.hpp>

#include <glm/geometric.hpp>

#include <cmath>
#include <set>
#include <stdexcept>

namespace tilf::tracking {
namespace {

using json_reader::fail;
using json_reader::field_index;
using json_reader::JsonObject;
using json_reader::kNonNegative;
using json_reader::kPositive;
using nlohmann::json;

glm::dvec3 read_point(const JsonObject& o, std::string_view key) {
  const json& a = o.array(key);
  if (a.size() != 3) fail(o.field(key), "must be 3 numbers");
  glm::dvec3 p;
  for (std::size_t i = 0; i < 3; ++i)
    p[static_cast<int>(i)] = json_reader::read_double(a[i], field_index(o.field(key), i));
  return p;
}

RoomTag read_tag(const JsonObject& t) {
  t.allow({"id", "size", "position", "facing", "up", "orientation"});
  RoomTag tag;
  tag.id = t.integer("id", kNonNegative);
  tag.size = t.number_double("size", kPositive);
  tag.position = read_point(t, "position");
  if (t.has("orientation") == t.has("facing"))
    fail(t.field("facing"), "give exactly one of facing (with up) and orientation");
  if (t.has("orientation")) {
    if (t.has("up")) fail(t.field("up"), "only goes with facing");
    tag.world_from_tag = read_rotation_rows(t.at("orientation"), t.field("orientation"));
    return tag;
  }
  const glm::dvec3 up = t.has("up") ? read_point(t, "up") : glm::dvec3(0, 1, 0);
  try {
    tag.world_from_tag = tag_orientation(read_point(t, "facing"), up);
  } catch (const std::invalid_argument& e) {
    fail(t.field("facing"), e.what());
  }
  return tag;
}

}  // namespace

std::array<glm::dvec3, 4> RoomTag::corners() const {
  const double h = 0.5 * size;
  // AprilTag's corner order in its tag frame (tag_pose.cpp's object_corners).
  const glm::dvec3 local[4] = {{-h, h, 0.0}, {h, h, 0.0}, {h, -h, 0.0}, {-h, -h, 0.0}};
  std::array<glm::dvec3, 4> out;
  for (int i = 0; i < 4; ++i)
    out[static_cast<std::size_t>(i)] = position + world_from_tag * local[i];
  return out;
}

const RoomTag* RoomTags::find(int id) const {
  for (const RoomTag& t : tags) {
    if (t.id == id) return &t;
  }
  return nullptr;
}

glm::dmat3 tag_orientation(const glm::dvec3& facing, const glm::dvec3& up) {
  const double lf = glm::length(facing);
  if (!(lf > 1e-9) || !std::isfinite(lf)) throw std::invalid_argument("has zero length");
  const glm::dvec3 z = -facing / lf;  // into the tag
  const glm::dvec3 down = -up + glm::dot(up, z) * z;
  const double ld = glm::length(down);
  if (!(ld > 1e-6 * glm::length(up))) throw std::invalid_argument("is parallel to up");
  const glm::dvec3 y = down / ld;
  return glm::dmat3(glm::cross(y, z), y, z);
}

RoomTags parse_room_tags(const json& j) {
  const JsonObject root(j, "");
  root.allow({"format", "version", "family", "tags", "description"});
  capture::detail::check_sidecar_format(root, "tilf-room-tags", 1);
  RoomTags out;
  out.family = root.string_or("family", out.family);
  const TagDetector family = [&] {
    try {
      return TagDetector(TagDetectorOptions{.family = out.family});
    } catch (const std::invalid_argument&) {
      fail("family", "unknown tag family '" + out.family + "'");
    }
  }();
  const json& tags = root.array("tags");
  if (tags.empty()) fail("tags", "must list at least one tag");
  std::set<int> ids;
  for (std::size_t i = 0; i < tags.size(); ++i) {
    const std::string f = field_index("tags", i);
    RoomTag t = read_tag(JsonObject(tags[i], f));
    if (t.id >= family.family_size())
      fail(f + ".id", "id " + std::to_string(t.id) + " is outside " + out.family);
    if (!ids.insert(t.id).second)
      fail(f + ".id", "tag " + std::to_string(t.id) + " is listed twice");
    out.tags.push_back(t);
  }
  return out;
}

RoomTags load_room_tags(const std::filesystem::path& path) {
  const json j = capture::detail::read_sidecar_json(path, "room tags");
  return capture::detail::naming_file(path, [&] { return parse_room_tags(j); });
}

}  // namespace tilf::tracking
