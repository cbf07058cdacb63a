#pragma once
// AprilTags fixed in the room at measured places, the reference `tilf calibrate pose` finds
// the tracker camera against (docs/tracking.md, "Calibration"):
//   {"format": "tilf-room-tags", "version": 1, "family": "tag36h11",
//    "tags": [{"id": 10, "size": 0.2, "position": [x, y, z],
//              "facing": [0, 0, -1], "up": [0, 1, 0]}, ...]}
// size is the edge of the black square (m); position its centre (scene frame). The
// orientation is either "facing" (the direction the printed side looks) with an optional
// "up" (default +Y, the tag's top edge towards it), or "orientation": 3 rows of the
// world_from_tag rotation whose columns are AprilTag's tag axes (x right, y down, z into the
// tag). Errors are FieldErrors naming the file and field.
#include <tilf/render/math.hpp>

#include <nlohmann/json_fwd.hpp>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace tilf::tracking {

struct RoomTag {
  int id = 0;
  double size = 0.0;
  glm::dvec3 position{0.0};
  glm::dmat3 world_from_tag{1.0};

  // The corners in the scene frame, in AprilTag's corner order (tag_pose.hpp).
  std::array<glm::dvec3, 4> corners() const;
};

struct RoomTags {
  std::string family = "tag36h11";
  std::vector<RoomTag> tags;

  const RoomTag* find(int id) const;
};

// The world_from_tag rotation of a tag whose printed side looks along facing, its top edge
// towards up. Throws std::invalid_argument when they are parallel or zero.
glm::dmat3 tag_orientation(const glm::dvec3& facing, const glm::dvec3& up);

RoomTags parse_room_tags(const nlohmann::json& json);
RoomTags load_room_tags(const std::filesystem::path& path);

}  // namespace tilf::tracking
