#pragma once
// Helpers the render tests share: the bundled scenes, scratch files, vector and image checks.
#include <gtest/gtest.h>
#include <tilf/render/image.hpp>
#include <tilf/render/mesh.hpp>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace tilf::test {

inline const std::filesystem::path kScenes =
    std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes";
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();

inline std::filesystem::path temp_path(const std::string& name) {
  return std::filesystem::path(testing::TempDir()) / name;
}
inline void write_file(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}
inline std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

// Edits a JSON document at JSON pointers: each value is set there, or, when it is discarded,
// the member is removed (how the rejection tests derive bad inputs from a valid one).
inline void apply_edits(nlohmann::json& j,
                        const std::vector<std::pair<std::string, nlohmann::json>>& edits) {
  for (const auto& [pointer, value] : edits) {
    const nlohmann::json::json_pointer p(pointer);
    if (value.is_discarded()) {
      j[p.parent_pointer()].erase(p.back());
    } else {
      j[p] = value;
    }
  }
}

inline void expect_vec(const Vec3& v, const Vec3& expected, float tol = 1e-5f) {
  EXPECT_NEAR(v.x, expected.x, tol);
  EXPECT_NEAR(v.y, expected.y, tol);
  EXPECT_NEAR(v.z, expected.z, tol);
}

inline bool same_bits(const Image& a, const Image& b) {
  return a.width == b.width && a.height == b.height &&
         std::memcmp(a.pixels.data(), b.pixels.data(), a.size() * sizeof(Rgb)) == 0;
}

inline Vec3 face_normal(const TriangleMesh& m, const glm::uvec3& t) {
  return glm::normalize(
      glm::cross(m.positions[t.y] - m.positions[t.x], m.positions[t.z] - m.positions[t.x]));
}

}  // namespace tilf::test
