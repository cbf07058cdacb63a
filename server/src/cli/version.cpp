// `tilf version`: tilf's version and the versions of the libraries as linked.
#include <tilf/capture/libcamera_cameras.hpp>
#include <tilf/render/embree.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/server/http_service.hpp>
#include <tilf/tracking/tag_detector.hpp>

#include <iostream>

#include "commands.hpp"
#include "version.hpp"  // generated

namespace tilf::cli {

void add_version_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("version", "Print tilf's version and its libraries' versions");
  cmd->callback([] {
    std::cout << "tilf " << server::kTilfVersion << "\n"
              << "  embree        " << embree_version() << "\n"
              << "  opencv        " << opencv_version() << "\n"
              << "  openexr       " << openexr_version() << "\n"
              << "  apriltag      " << tracking::apriltag_version() << "\n"
              << "  cpp-httplib   " << server::httplib_version() << "\n"
              << "  nlohmann-json " << server::json_version() << "\n"
              << "  libcamera     " << capture::libcamera_version() << "\n";
  });
}

}  // namespace tilf::cli
