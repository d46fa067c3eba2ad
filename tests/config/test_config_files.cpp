// Files: waypoint CSVs (written to a temp dir), the shipped examples, and the docs kept in
// step with the code (every printed key documented, documented defaults = real defaults).

#include <doctest/doctest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <map>
#include <optional>
#include <set>

#include "config/waypoints_csv.hpp"
#include "config/yaml_reader.hpp"
#include "config_test_support.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::config::test {
namespace {

const std::string kDrones = R"(drones:
  - name: cf1
    uri: radio://0/80/2M/E7E7E7E701
  - name: cf2
    uri: radio://0/80/2M/E7E7E7E702
)";

const std::string kReference = std::string(FLOCKD_SOURCE_DIR) + "/config/examples/reference.yaml";
const std::string kDemo = std::string(FLOCKD_SOURCE_DIR) + "/config/examples/demo.yaml";

TEST_CASE("waypoints from a CSV file next to the config") {
  TempDir dir;
  dir.write("path.csv", "# a short loop\nx,y,z\n0,0,1\r\n 4, 0, 1.0\n\n6,2,1.5\n");
  const auto cfg = dir.write("flight.yaml", kDrones + "trajectory:\n  waypoints_csv: path.csv\n");
  auto r = load_config(cfg.string());
  INFO(all(r));
  REQUIRE(r.has_value());
  REQUIRE(r->trajectory.segments.size() == 1);
  const auto& w = std::get<formation::WaypointsSegment>(r->trajectory.segments[0]);
  CHECK(w.points == std::vector<formation::Vec3>{{0, 0, 1}, {4, 0, 1}, {6, 2, 1.5}});
  CHECK(w.yaws.empty());
  CHECK(r->trajectory.start == formation::Vec3(0, 0, 1));
}

TEST_CASE("a CSV with a yaw column, for yaw: waypoints") {
  TempDir dir;
  dir.write("path.csv", "0,0,1,0\n4,0,1,90\n");
  const auto cfg = dir.write(
      "flight.yaml", kDrones + "trajectory:\n  yaw: waypoints\n  waypoints_csv: path.csv\n");
  auto r = load_config(cfg.string());
  INFO(all(r));
  REQUIRE(r.has_value());
  const auto& w = std::get<formation::WaypointsSegment>(r->trajectory.segments[0]);
  CHECK(w.yaws == std::vector<double>{0.0, formation::deg2rad(90)});
}

TEST_CASE("bad CSV rows are reported with the CSV file, line and column, all at once") {
  TempDir dir;
  const auto csv = dir.write("path.csv", "x,y,z\n0,0,1\n4, zero,1\n6,2\n7,2,0\n8,2,1,45\n");
  const auto cfg = dir.write("flight.yaml", kDrones + "trajectory:\n  waypoints_csv: path.csv\n");
  auto r = load_config(cfg.string());
  REQUIRE(!r.has_value());
  const auto& e = r.error();
  INFO(to_string(e));
  CHECK(e.size() == 4);
  const std::string f = csv.string();
  const char* key = "trajectory.waypoints_csv";
  CHECK(has_diagnostic(e, f, 3, 4, key, "expected a number, got \"zero\""));
  CHECK(has_diagnostic(e, f, 4, 1, key, "expected 3 columns (x,y,z), got 2"));
  CHECK(has_diagnostic(e, f, 5, 5, key, "z must be > 0 (above the ground), got 0"));
  CHECK(
      has_diagnostic(e, f, 6, 1, key, "a yaw column is only used with trajectory.yaw: waypoints"));
  CHECK(e[0].to_string() == f + ":3:4: trajectory.waypoints_csv: expected a number, got \"zero\"");
}

TEST_CASE("a CSV that cannot be read is reported at the key that names it") {
  TempDir dir;
  const auto cfg =
      dir.write("flight.yaml", kDrones + "trajectory:\n  waypoints_csv: missing.csv\n");
  auto r = load_config(cfg.string());
  REQUIRE(!r.has_value());
  REQUIRE(r.error().size() == 1);
  CHECK(has_diagnostic(
      r.error(), cfg.string(), 7, 18, "trajectory.waypoints_csv",
      "cannot read \"" + (dir.path() / "missing.csv").string() + "\": No such file or directory"));
}

TEST_CASE("a CSV named by --set is taken from the working directory") {
  TempDir dir;
  const auto cfg =
      dir.write("flight.yaml", kDrones + "trajectory:\n  waypoints: [[0, 0, 1], [3, 0, 1]]\n");
  SUBCASE("relative") {
    auto r = load_config(cfg.string(), sets({"trajectory={waypoints_csv: flockd-no-such.csv}"}));
    REQUIRE(!r.has_value());
    CHECK(has_diagnostic(r.error(), "--set trajectory={waypoints_csv: flockd-no-such.csv}", 1, 17,
                         "trajectory.waypoints_csv", "cannot read \"flockd-no-such.csv\""));
  }
  SUBCASE("absolute") {
    const auto csv = dir.write("other.csv", "0,0,1\n2,2,1\n");
    auto r = load_config(cfg.string(), sets({"trajectory={waypoints_csv: " + csv.string() + "}"}));
    INFO(all(r));
    REQUIRE(r.has_value());
    CHECK(std::get<formation::WaypointsSegment>(r->trajectory.segments[0]).points.size() == 2);
  }
}

TEST_CASE("parse_waypoints_csv: headers, comments and empty files") {
  auto ok = parse_waypoints_csv("x, y, z\n# comment\n\n1,2,3\n", "p.csv", false, "k");
  REQUIRE(ok.has_value());
  CHECK(ok->points.size() == 1);
  auto empty = parse_waypoints_csv("x,y,z\n", "p.csv", false, "k");
  REQUIRE(!empty.has_value());
  CHECK(empty.error()[0].reason == "the file has no waypoints");
  auto no_yaw = parse_waypoints_csv("1,2,3\n", "p.csv", true, "k");
  REQUIRE(!no_yaw.has_value());
  CHECK(no_yaw.error()[0].to_string() == "p.csv:1:1: k: expected 4 columns (x,y,z,yaw), got 3");
}

// ---- the shipped examples ----------------------------------------------------------------

TEST_CASE("config/examples/reference.yaml and demo.yaml load cleanly and round-trip") {
  for (const auto& path : {kReference, kDemo}) {
    CAPTURE(path);
    auto r = load_config(path);
    INFO(all(r));
    REQUIRE(r.has_value());
    auto back = load_config_from_string(print_config(*r), "printed.yaml");
    INFO(all(back));
    REQUIRE(back.has_value());
    check_same(*r, *back);
  }
}

TEST_CASE("demo.yaml: three drones on the mock radio, a triangle, a 12-20 m path") {
  auto r = load_config(kDemo);
  INFO(all(r));
  REQUIRE(r.has_value());
  const FlightConfig& c = *r;
  REQUIRE(c.radios.size() == 1);
  CHECK(c.radios[0].driver == RadioDriver::mock);
  REQUIRE(c.drones.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) {
    CHECK(c.drones[i].name == "cf" + std::to_string(i + 1));
    CHECK(c.drones[i].uri == "radio://0/80/2M/E7E7E7E70" + std::to_string(i + 1));
    CHECK(c.drones[i].initial_position.z() == 0.0);
    if (i > 0) {
      const double gap = (c.drones[i].initial_position - c.drones[i - 1].initial_position).norm();
      CHECK(gap == doctest::Approx(1.0).epsilon(0.2).scale(0));
    }
  }
  CHECK(c.formation.shape.kind == formation::ShapeKind::polygon);
  CHECK(c.formation.limits.d_max == 1.0);
  CHECK(c.formation.limits.d_min == 0.5);
  CHECK(c.trajectory.yaw == formation::YawMode::path_facing);
  CHECK(c.trajectory.limits.max_speed == 0.5);
  CHECK(c.trajectory.start.z() == 1.0);
  auto traj = formation::VcTrajectory::build(c.trajectory);
  REQUIRE(traj.has_value());
  double length = 0.0;
  for (const auto& s : traj->segments()) {
    if (s.kind != "rotate") length += s.length;
  }
  CHECK(length >= 12.0);
  CHECK(length <= 20.0);
}

TEST_CASE("demo.yaml: its script kills one drone 40 % into the trajectory and lands the rest") {
  auto r = load_config(kDemo);
  INFO(all(r));
  REQUIRE(r.has_value());
  const auto& s = r->mission.script;
  REQUIRE(s.size() == 5);
  CHECK(s[0].action == ScriptAction::takeoff);
  CHECK(s[1].action == ScriptAction::assemble);
  CHECK(s[2].action == ScriptAction::go);
  CHECK(s[3].action == ScriptAction::fault);
  CHECK(s[3].fault == SimFault::dead);
  CHECK(s[4].action == ScriptAction::land);
  CHECK(s[4].drone.empty());
  for (std::size_t i = 0; i < 5; ++i) CHECK(s[i].after_s.has_value() == (i == 3));
  // The fault comes about 40 % into the trajectory, and at least 8 s of flight follow it.
  auto traj = formation::VcTrajectory::build(r->trajectory);
  REQUIRE(traj.has_value());
  const double duration = traj->duration();
  CHECK(*s[3].after_s == doctest::Approx(0.4 * duration).epsilon(0.05).scale(0));
  CHECK(duration - *s[3].after_s >= 8.0);
  // The two that are left are enough to fly on.
  CHECK(r->mission.min_drones <= 2);
  CHECK(r->radios[0].driver == RadioDriver::mock);
}

// ---- docs/configuration.md and reference.yaml against the printer ------------------------

// Leaf key paths of a printed config: drones[].uri, trajectory.segments[].arc.radius, ...
void collect_keys(const YAML::Node& n, const std::string& path, std::set<std::string>& out) {
  if (n.IsMap()) {
    for (auto it = n.begin(); it != n.end(); ++it) {
      const std::string key = it->first.Scalar();
      collect_keys(it->second, path.empty() ? key : path + "." + key, out);
    }
  } else if (n.IsSequence() && n.size() > 0 && n[0].IsMap()) {
    for (const auto& item : n) collect_keys(item, path + "[]", out);
  } else {
    out.insert(path);
  }
}

// Configs that between them make the printer emit every key it knows.
std::vector<FlightConfig> printer_variants() {
  std::vector<std::vector<Override>> variants = {
      {},
      sets({"formation={shape: line, spacing: 1, axis: lateral}"}),
      sets({"formation={shape: grid, spacing: 1, columns: 2}"}),
      sets({"formation={shape: wedge, spacing: 1, angle: 90}"}),
      sets({"formation={shape: layers, layers: 2, layer_spacing: 1, layer_shape: wedge, "
            "spacing: 1, angle: 60, d_max: 3}"}),
      sets({"formation={shape: offsets, offsets: [[0, 0, 0], [1, 0, 0], [0, 1, 0, 90]]}"}),
      sets({"positioning={source: external, mocap: {listen: \"127.0.0.1:5005\"}}",
            "drones[1].mocap_name=body-2"}),
      sets({"mission.landing=pads", "drones[0].landing_pad=[0, -1, 0]",
            "drones[1].landing_pad=[0, 0, 0]", "drones[2].landing_pad=[0, 1, 0]"}),
      sets({"trajectory.segments=[{line: {to: [2, 0, 1]}}, {line: {length: 1}}, "
            "{arc: {radius: 2, angle: 90}}, {figure8: {length: 3, width: 1.5}}, {rotate: 45}, "
            "{hold: 1}]"}),
      // A script with every action, every kind of fault key and every shape.
      sets({"radios=[{id: 0, driver: mock}]",
            "mission.script=[takeoff, assemble, go, pause, resume, "
            "{do: formation, after_s: 1, shape: {type: polygon, radius: 1}}, "
            "{do: formation, shape: {type: line, spacing: 1}}, "
            "{do: formation, shape: {type: grid, spacing: 1, columns: 2}}, "
            "{do: formation, shape: {type: wedge, spacing: 1, angle: 90}}, "
            "{do: formation, shape: {type: layers, layers: 2, layer_spacing: 0.8, "
            "layer_shape: line, spacing: 0.8}}, "
            "{do: formation, shape: {type: offsets, offsets: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}}, "
            "{do: detach, drone: cf3}, {do: attach, drone: cf3}, {do: wait, duration_s: 1}, "
            "{do: fault, drone: cf1, fault: latency, value: 0.1}, "
            "{do: fault, radio: 0, fault: stall}, {do: land, drone: cf2}, estop]"}),
  };
  std::vector<FlightConfig> out;
  for (const auto& o : variants) {
    auto r = load_config(kReference, o);
    INFO(all(r));
    REQUIRE(r.has_value());
    out.push_back(*r);
  }
  return out;
}

std::set<std::string> printed_keys() {
  std::set<std::string> keys;
  for (const auto& c : printer_variants()) collect_keys(YAML::Load(print_config(c)), "", keys);
  return keys;
}

TEST_CASE("docs/configuration.md documents every key the printer emits") {
  const std::string docs = read_source_file("docs/configuration.md");
  const auto keys = printed_keys();
  CHECK(keys.size() > 60);
  for (const auto& key : keys) {
    CAPTURE(key);
    CHECK(docs.find("| `" + key + "` |") != std::string::npos);
  }
}

TEST_CASE("reference.yaml mentions every key the printer emits") {
  const std::string reference = read_source_file("config/examples/reference.yaml");
  for (const auto& key : printed_keys()) {
    const std::string leaf =
        key.substr(key.find_last_of(".]") == std::string::npos ? 0 : key.find_last_of(".]") + 1);
    CAPTURE(key);
    CHECK(reference.find(leaf + ":") != std::string::npos);
  }
}

// ---- documented defaults = the code's defaults -------------------------------------------

struct DocRow {
  std::string key;
  std::string default_literal;  // the default cell when it is one `literal`, else empty
  std::string range;            // the range cell
};

std::vector<DocRow> doc_rows(const std::string& docs) {
  std::vector<DocRow> rows;
  std::size_t pos = 0;
  while (pos < docs.size()) {
    const std::size_t nl = docs.find('\n', pos);
    const std::string line = docs.substr(pos, nl == std::string::npos ? nl : nl - pos);
    pos = nl == std::string::npos ? docs.size() : nl + 1;
    if (!line.starts_with("| `")) continue;
    std::vector<std::string> cells;
    std::size_t start = 1;
    for (std::size_t bar = line.find('|', start); bar != std::string::npos;
         bar = line.find('|', start)) {
      std::string cell = line.substr(start, bar - start);
      while (!cell.empty() && cell.front() == ' ') cell.erase(0, 1);
      while (!cell.empty() && cell.back() == ' ') cell.pop_back();
      cells.push_back(cell);
      start = bar + 1;
    }
    if (cells.size() < 3) continue;
    DocRow row{cells[0].substr(1, cells[0].size() - 2), "", cells.size() > 3 ? cells[3] : ""};
    const std::string& d = cells[2];
    if (d.size() >= 2 && d.front() == '`' && d.back() == '`' && d.find('`', 1) == d.size() - 1) {
      row.default_literal = d.substr(1, d.size() - 2);
    }
    rows.push_back(row);
  }
  return rows;
}

// The node at a documented path (radios[].id: the first radio's id), if printed.
std::optional<YAML::Node> node_at(const YAML::Node& root, const std::string& path) {
  YAML::Node n;
  n.reset(root);
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t dot = path.find('.', start);
    std::string part = path.substr(start, dot == std::string::npos ? dot : dot - start);
    const bool item = part.ends_with("[]");
    if (item) part.resize(part.size() - 2);
    if (!n.IsMap() || !n[part]) return std::nullopt;
    n.reset(n[part]);
    if (item) {
      if (!n.IsSequence() || n.size() == 0) return std::nullopt;
      n.reset(n[0]);
    }
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  return n;
}

bool same_value(const YAML::Node& a, const YAML::Node& b) {
  if (a.IsSequence() || b.IsSequence()) {
    if (!a.IsSequence() || !b.IsSequence() || a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!same_value(a[i], b[i])) return false;
    }
    return true;
  }
  if (a.IsNull() || b.IsNull()) return a.IsNull() && b.IsNull();
  const auto as_number = [](const std::string& s, double& v) {
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    return ec == std::errc() && end == s.data() + s.size();
  };
  double x = 0, y = 0;
  if (as_number(a.Scalar(), x) && as_number(b.Scalar(), y)) return x == y;
  return a.Scalar() == b.Scalar();
}

TEST_CASE("the defaults in docs/configuration.md are the code's defaults") {
  const auto rows = doc_rows(read_source_file("docs/configuration.md"));
  CHECK(rows.size() > 60);
  // The minimal config, and one per shape with only `shape` given, print every default.
  std::vector<YAML::Node> printed;
  for (const char* shape : {"", "line", "grid", "wedge", "layers"}) {
    const auto o =
        *shape ? sets({std::string("formation.shape=") + shape}) : std::vector<Override>{};
    // Two layers of a polygon of radius d_max reach beyond d_max: only the printout is needed.
    const auto o2 =
        std::string(shape) == "layers"
            ? sets({"formation.shape=layers", "formation.d_max=null", "formation.radius=1"})
            : o;
    printed.push_back(YAML::Load(print_config(load_ok(kMinimal, o2))));
  }
  std::size_t checked = 0;
  for (const auto& row : rows) {
    if (row.default_literal.empty()) continue;
    CAPTURE(row.key);
    CAPTURE(row.default_literal);
    bool found = false;
    for (std::size_t i = 0; i < printed.size(); ++i) {
      // The shape variants set these themselves.
      if (i > 0 && (row.key == "formation.shape" || row.key == "formation.d_max" ||
                    row.key == "formation.radius")) {
        continue;
      }
      const auto value = node_at(printed[i], row.key);
      if (!value) continue;
      found = true;
      CHECK(same_value(*value, YAML::Load(row.default_literal)));
    }
    checked += found ? 1 : 0;
  }
  CHECK(checked > 45);
}

// "(0, 1000]" at the start of a range cell: the interval, its ends and whether they are open.
struct Interval {
  std::string text;
  double lo, hi;
  bool lo_open, hi_open;
};
std::optional<Interval> leading_interval(const std::string& cell) {
  if (cell.empty() || (cell[0] != '(' && cell[0] != '[')) return std::nullopt;
  const std::size_t comma = cell.find(", ");
  const std::size_t close = cell.find_first_of(")]");
  if (comma == std::string::npos || close == std::string::npos || close < comma)
    return std::nullopt;
  Interval iv{cell.substr(0, close + 1), 0, 0, cell[0] == '(', cell[close] == ')'};
  const std::string lo = cell.substr(1, comma - 1), hi = cell.substr(comma + 2, close - comma - 2);
  const auto [e1, c1] = std::from_chars(lo.data(), lo.data() + lo.size(), iv.lo);
  const auto [e2, c2] = std::from_chars(hi.data(), hi.data() + hi.size(), iv.hi);
  if (c1 != std::errc() || c2 != std::errc() || e1 != lo.data() + lo.size() ||
      e2 != hi.data() + hi.size()) {
    return std::nullopt;
  }
  return iv;
}

TEST_CASE("the ranges in docs/configuration.md are the code's ranges") {
  const auto rows = doc_rows(read_source_file("docs/configuration.md"));
  // Shape keys need their shape.
  const std::map<std::string, std::string> shape_of = {{"formation.spacing", "line"},
                                                       {"formation.columns", "grid"},
                                                       {"formation.angle", "wedge"},
                                                       {"formation.layers", "layers"},
                                                       {"formation.layer_spacing", "layers"}};
  std::size_t checked = 0;
  for (const auto& row : rows) {
    const auto iv = leading_interval(row.range);
    if (!iv || row.key.find("[]") != std::string::npos) continue;
    CAPTURE(row.key);
    CAPTURE(row.range);
    const auto set_value = [&](double v) {
      std::vector<Override> o;
      if (auto it = shape_of.find(row.key); it != shape_of.end()) {
        o.push_back(Override{"formation.shape", it->second});
        o.push_back(Override{"formation.d_max", "null"});
      }
      o.push_back(Override{row.key, format_number(v)});
      auto r = load(kMinimal, o);
      return r ? std::vector<Diagnostic>{} : r.error();
    };
    const auto refused_with_range = [&](double v) {
      for (const auto& d : set_value(v)) {
        if (d.key == row.key && d.reason.find("must be in " + iv->text) != std::string::npos) {
          return true;
        }
      }
      return false;
    };
    // Just outside each end is refused, naming the documented interval.
    const double below = iv->lo_open ? iv->lo : iv->lo - 1.0;
    const double above = iv->hi_open ? iv->hi : iv->hi + 1.0;
    CHECK(refused_with_range(below));
    CHECK(refused_with_range(above));
    // The ends that are in are not refused by the range.
    if (!iv->lo_open) CHECK(!refused_with_range(iv->lo));
    if (!iv->hi_open) CHECK(!refused_with_range(iv->hi));
    ++checked;
  }
  CHECK(checked > 30);
}

TEST_CASE("docs: telemetry.period_s is 0 or in [0.01, 1], as documented") {
  const auto rows = doc_rows(read_source_file("docs/configuration.md"));
  const auto row = std::find_if(rows.begin(), rows.end(),
                                [](const DocRow& r) { return r.key == "telemetry.period_s"; });
  REQUIRE(row != rows.end());
  CHECK(row->range == "0 or [0.01, 1]");
  for (const char* v : {"0", "0.01", "0.5", "1"}) {
    CAPTURE(v);
    CHECK(load(kMinimal, {Override{"telemetry.period_s", v}}).has_value());
  }
  for (const char* v : {"-0.01", "0.001", "0.0099", "1.01"}) {
    CAPTURE(v);
    auto r = load(kMinimal, {Override{"telemetry.period_s", v}});
    REQUIRE(!r.has_value());
    CHECK(r.error()[0].reason.find("must be 0 (no telemetry) or in [0.01, 1]") !=
          std::string::npos);
  }
}

TEST_CASE("battery levels: a drone's type's, else the top-level ones") {
  auto r = load_config(kReference,
                       sets({"drone_types={big: {battery: {warning_v: 3.7, takeoff_min_v: 3.9, "
                             "critical_v: 3.5}}}",
                             "drones[1].type=big", "battery.warning_v=3.45"}));
  INFO(all(r));
  REQUIRE(r.has_value());
  CHECK(battery_levels(*r, 0) == BatteryLevels{3.45, 3.2, 3.8});
  CHECK(battery_levels(*r, 1) == BatteryLevels{3.7, 3.5, 3.9});
  // The printer writes the type's levels back, and they load again the same.
  auto again = load_config_from_string(print_config(*r), "printed.yaml");
  INFO(all(again));
  REQUIRE(again.has_value());
  CHECK(battery_levels(*again, 1) == BatteryLevels{3.7, 3.5, 3.9});
  CHECK(again->battery.levels.warning_v == 3.45);
}

}  // namespace
}  // namespace flockd::config::test
