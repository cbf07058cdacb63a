#pragma once
// The JSON sidecars (probe manifest, bracket, camera response, footage truth; tracking's
// calibration files) read whole through parse_json, their "format" and "version" checked, and each
// field error rethrown naming the file: "probes.json: probes[2].position[1]: must be a number".
#include <tilf/render/json_reader.hpp>

#include <filesystem>
#include <stdexcept>
#include <string>

namespace tilf::capture::detail {

// The document in path; a runtime_error "PATH: cannot open the WHAT" or "PATH: not valid JSON:
// ..." otherwise.
nlohmann::json read_sidecar_json(const std::filesystem::path& path, const std::string& what);

// A FieldError at "format" or "version" unless the root holds these.
void check_sidecar_format(const json_reader::JsonObject& root, const std::string& format,
                          int version);

// read(), its FieldError rethrown as a runtime_error "PATH: FIELD: MESSAGE" ("PATH: (the
// document): MESSAGE" for the root).
template <typename Read>
auto naming_file(const std::filesystem::path& path, const Read& read) {
  try {
    return read();
  } catch (const FieldError& e) {
    throw std::runtime_error(path.string() + ": " +
                             (e.field().empty() ? "(the document): " + e.message() : e.what()));
  }
}

}  // namespace tilf::capture::detail
