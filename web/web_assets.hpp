#pragma once
// The live view's page (web/assets/), built into the binary so that flockd serves it with
// nothing installed beside it and the page loads nothing from the network.

#include <span>
#include <string_view>

namespace flockd::web {

struct Asset {
  std::string_view path;          // "/index.html", "/app.js", ...
  std::string_view content_type;  // "text/html; charset=utf-8", ...
  std::string_view body;
};

// Every file of web/assets/.
std::span<const Asset> assets();

// The asset a request target names: "/" is "/index.html"; a query or fragment is ignored.
// nullptr when there is none.
const Asset* find_asset(std::string_view target);

}  // namespace flockd::web
