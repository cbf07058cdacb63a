#pragma once
// The viewer's static files (server/web/), compiled into the binary by cmake/embed_web.cmake:
// `GET /` and the files it loads, with no data folder or network to find.
#include <span>
#include <string_view>

namespace tilf::server {

struct WebAsset {
  std::string_view path;          // "/", "/viewer.js", …
  std::string_view content_type;  // with its charset
  std::string_view body;
};

std::span<const WebAsset> web_assets();

}  // namespace tilf::server
