#include "config/waypoints_csv.hpp"

#include "config/yaml_reader.hpp"

#include <charconv>
#include <cmath>

namespace flockd::config {

namespace {

struct CsvField {
  std::string_view text;
  int column = 1;  // 1-based, of the field's first non-blank character
};

bool is_blank(char c) {
  return c == ' ' || c == '\t';
}

std::vector<CsvField> split_row(std::string_view line) {
  std::vector<CsvField> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    const std::size_t end = comma == std::string_view::npos ? line.size() : comma;
    std::size_t b = start, e = end;
    while (b < e && is_blank(line[b])) ++b;
    while (e > b && is_blank(line[e - 1])) --e;
    fields.push_back(CsvField{line.substr(b, e - b), static_cast<int>(b) + 1});
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

std::optional<double> parse_number(std::string_view s) {
  if (s.size() > 1 && s.front() == '+') s.remove_prefix(1);
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace

Result<formation::WaypointsSegment, std::vector<Diagnostic>> parse_waypoints_csv(
    std::string_view text, std::string_view file, bool with_yaw, std::string_view key) {
  formation::WaypointsSegment segment;
  std::vector<Diagnostic> errors;
  const auto fail = [&](int line, int column, std::string reason) {
    errors.push_back(Diagnostic{std::string(file), line, column, std::string(key), reason});
  };
  const std::size_t want = with_yaw ? 4 : 3;
  const char* columns = with_yaw ? "x,y,z,yaw" : "x,y,z";

  bool seen_row = false;
  int line_no = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t nl = text.find('\n', pos);
    std::string_view line = text.substr(pos, nl == std::string_view::npos ? text.npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() + 1 : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    std::size_t first = 0;
    while (first < line.size() && is_blank(line[first])) ++first;
    if (first == line.size() || line[first] == '#') continue;

    const auto fields = split_row(line);
    bool numeric = true;
    for (const auto& f : fields) numeric = numeric && parse_number(f.text).has_value();
    // A first row that is not all numbers is a header such as "x,y,z".
    if (!seen_row && !numeric && !parse_number(fields.front().text)) {
      seen_row = true;
      continue;
    }
    seen_row = true;
    if (fields.size() != want) {
      std::string reason = "expected " + std::to_string(want) + " columns (" + columns + "), got " +
                           std::to_string(fields.size());
      if (!with_yaw && fields.size() == 4) {
        reason += "; a yaw column is only used with trajectory.yaw: waypoints";
      }
      fail(line_no, 1, reason);
      continue;
    }
    double v[4] = {0, 0, 0, 0};
    bool ok = true;
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const auto n = parse_number(fields[i].text);
      if (!n) {
        fail(line_no, fields[i].column,
             "expected a number, got \"" + std::string(fields[i].text) + "\"");
        ok = false;
      } else {
        v[i] = *n;
      }
    }
    if (!ok) continue;
    // The same bounds as waypoints in the config (config/yaml_reader.hpp).
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const Range& range = i < 3 ? kCoordinate : kWaypointYawDegrees;
      if (!range.contains(v[i])) {
        fail(line_no, fields[i].column,
             "must be in " + range.to_string() + ", got " + std::string(fields[i].text));
        ok = false;
      }
    }
    if (!ok) continue;
    if (segment.points.size() >= kMaxListItems) {
      fail(line_no, 1, "more than " + std::to_string(kMaxListItems) + " waypoints");
      break;
    }
    if (!(v[2] > 0.0)) {
      fail(line_no, fields[2].column,
           "z must be > 0 (above the ground), got " + std::string(fields[2].text));
      continue;
    }
    segment.points.emplace_back(v[0], v[1], v[2]);
    if (with_yaw) segment.yaws.push_back(formation::deg2rad(v[3]));
  }
  if (errors.empty() && segment.points.empty()) fail(0, 0, "the file has no waypoints");
  if (!errors.empty()) return unexpected(std::move(errors));
  return segment;
}

}  // namespace flockd::config
