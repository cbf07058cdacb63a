#pragma once
// An exposure bracket: photographs of one scene from one viewpoint at several exposure times,
// as files with their times. Given on the command line (--images, --exposure-times) or by a
// sidecar (docs/capture.md):
//   {"format": "tilf-bracket", "version": 1,
//    "frames": [{"file": "ev-2.png", "exposure_time": 0.004}, ...]}
// File names in a sidecar are relative to its folder.
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace tilf::capture {

struct BracketFrame {
  std::filesystem::path file;
  double exposure_time = 0.0;  // seconds, > 0
};

struct Bracket {
  std::vector<BracketFrame> frames;
};

// "1/250", "0.004", "2" -> seconds; throws std::invalid_argument naming field when the text is
// not a positive finite number or fraction.
double parse_exposure_time(std::string_view text, const std::string& field);

// --images A,B,C with --exposure-times t1,t2,t3 (the same count, each time parsed as above).
Bracket bracket_from_lists(const std::vector<std::string>& images,
                           const std::vector<std::string>& exposure_times);

// Reads a sidecar; errors name the file and the field ("frames[2].exposure_time").
Bracket read_bracket_sidecar(const std::filesystem::path& path);
// Writes a sidecar whose file names are relative to its folder (temp file, then rename).
void write_bracket_sidecar(const std::filesystem::path& path, const Bracket& bracket);

}  // namespace tilf::capture
