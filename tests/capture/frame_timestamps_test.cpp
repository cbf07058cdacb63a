#include <gtest/gtest.h>
#include <tilf/capture/frame_timestamps.hpp>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

namespace tilf::capture {
namespace {

std::filesystem::path temp_file(const std::string& name) {
  return std::filesystem::path(testing::TempDir()) / ("frame_timestamps_" + name);
}

std::string error_of(const std::filesystem::path& path) {
  try {
    read_frame_timestamps(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

void write_text(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

TEST(FrameTimestamps, RoundTrips) {
  const auto path = temp_file("ok.json");
  const FrameTimestamps ts{{-5, 0, 33'333'333, 66'666'667, 9'000'000'000'000'000'000}};
  write_frame_timestamps(path, ts);
  EXPECT_EQ(read_frame_timestamps(path).t_ns, ts.t_ns);
}

TEST(FrameTimestamps, ReadsTheDocumentedFormat) {
  const auto path = temp_file("doc.json");
  write_text(path, R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": [10, 20, 35]})");
  EXPECT_EQ(read_frame_timestamps(path).t_ns, (std::vector<std::int64_t>{10, 20, 35}));
}

TEST(FrameTimestamps, RejectsNonIncreasing) {
  const auto path = temp_file("equal.json");
  write_text(path, R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": [10, 20, 20]})");
  const std::string msg = error_of(path);
  EXPECT_NE(msg.find("t_ns[2]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("strictly increasing"), std::string::npos) << msg;
  EXPECT_THROW(write_frame_timestamps(temp_file("w.json"), FrameTimestamps{{3, 2}}),
               std::runtime_error);
}

TEST(FrameTimestamps, EveryBadFileNamesTheProblem) {
  EXPECT_NE(error_of(temp_file("missing.json")).find("cannot open"), std::string::npos);
  const struct {
    const char* text;
    const char* expect;
  } cases[] = {
      {"{not json", "not valid JSON"},
      {"[1, 2]", "expected a JSON object"},
      {R"({"version": 1, "t_ns": [1]})", "format"},
      {R"({"format": "tilf-frame-timestamps", "version": 2, "t_ns": [1]})", "version"},
      {R"({"format": "tilf-frame-timestamps", "version": 1})", "t_ns: missing"},
      {R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": 5})", "t_ns: expected"},
      {R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": []})", "t_ns: empty"},
      {R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": [1, 2.5]})", "t_ns[1]"},
  };
  for (const auto& c : cases) {
    const auto path = temp_file("bad.json");
    write_text(path, c.text);
    const std::string msg = error_of(path);
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.text << " -> " << msg;
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
  }
}

}  // namespace
}  // namespace tilf::capture
