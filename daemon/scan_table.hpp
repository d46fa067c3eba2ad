#pragma once
// The scan's result (the `scan` event, the scan_result command) as the table flockctl scan
// and flockd --scan print. Shared by both; it reads the JSON defensively, so a field that
// is missing or of another type prints as "?", never throws.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace flockd::daemon {

std::string scan_table(const nlohmann::json& result);

// Rows as columns two spaces apart, each line indented by two (flockctl's tables too).
std::string text_table(const std::vector<std::vector<std::string>>& rows);

}  // namespace flockd::daemon
