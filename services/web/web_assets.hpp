#pragma once
// The web view's pages, compiled into pickerd from services/web/assets/ (embed_assets.cmake), so
// that the pages and the API they call always come from one version.
#include <cstddef>
#include <string>
#include <vector>

namespace picker::web {

struct Asset {
  std::string path;  // relative to the site root, e.g. "app.js"
  const char* content_type;
  const char* data;
  size_t size;
};

const std::vector<Asset>& assets();

}  // namespace picker::web
