#include "web/web_assets.hpp"

namespace flockd::web {

const Asset* find_asset(std::string_view target) {
  const auto q = target.find_first_of("?#");
  if (q != std::string_view::npos) target = target.substr(0, q);
  if (target == "/") target = "/index.html";
  for (const Asset& a : assets()) {
    if (a.path == target) return &a;
  }
  return nullptr;
}

}  // namespace flockd::web
