#include "daemon/scan_table.hpp"

#include <algorithm>
#include <vector>

namespace flockd::daemon {
namespace {

using nlohmann::json;

std::string text(const json& j, const char* key) {
  if (!j.is_object()) return "?";
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return "-";
  if (it->is_string()) return it->get<std::string>();
  if (it->is_boolean()) return it->get<bool>() ? "yes" : "no";
  return it->dump();
}

const json& list(const json& j, const char* key) {
  static const json empty = json::array();
  if (!j.is_object()) return empty;
  const auto it = j.find(key);
  return it != j.end() && it->is_array() ? *it : empty;
}

}  // namespace

std::string text_table(const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::size_t> width;
  for (const auto& r : rows) {
    width.resize(std::max(width.size(), r.size()), 0);
    for (std::size_t i = 0; i < r.size(); ++i) width[i] = std::max(width[i], r[i].size());
  }
  std::string out;
  for (const auto& r : rows) {
    std::string line = "  ";
    for (std::size_t i = 0; i < r.size(); ++i) {
      line += r[i];
      if (i + 1 < r.size()) line += std::string(width[i] - r[i].size() + 2, ' ');
    }
    out += line + '\n';
  }
  return out;
}

std::string scan_table(const json& r) {
  std::string out = "dongles\n";
  std::vector<std::vector<std::string>> rows{
      {"radio", "driver", "serial", "kind", "firmware", "inline", "state", "swept"}};
  for (const json& d : list(r, "dongles")) {
    rows.push_back({text(d, "radio"), text(d, "driver"), text(d, "serial"), text(d, "kind"),
                    text(d, "firmware"), text(d, "inline"), text(d, "state"),
                    text(d, "swept_s") + " s"});
  }
  out += text_table(rows);
  out += "drones\n";
  rows = {{"drone", "configured", "verdict", "detail"}};
  for (const json& d : list(r, "drones")) {
    rows.push_back({text(d, "drone"), text(d, "uri"), text(d, "verdict"), text(d, "detail")});
  }
  out += text_table(rows);
  if (!list(r, "unconfigured").empty()) {
    out += "answering, but no drone of the config\n";
    rows.clear();
    for (const json& u : list(r, "unconfigured")) rows.push_back({text(u, "uri")});
    out += text_table(rows);
  }
  for (const char* key : {"not_scanned", "errors"}) {
    if (list(r, key).empty()) continue;
    out += std::string(key == std::string("errors") ? "failed sweeps" : "not scanned") + "\n";
    for (const json& line : list(r, key)) {
      out += "  " + (line.is_string() ? line.get<std::string>() : line.dump()) + '\n';
    }
  }
  const json s = r.is_object() && r.contains("summary") ? r["summary"] : json::object();
  out += "  " + text(s, "found") + " found, " + text(s, "elsewhere") + " elsewhere, " +
         text(s, "silent") + " silent, " + text(s, "not_scanned") + " not scanned; " +
         text(s, "unconfigured") + " unconfigured; " + text(r, "sweeps") + " sweeps in " +
         text(r, "took_s") + " s\n";
  return out;
}

}  // namespace flockd::daemon
