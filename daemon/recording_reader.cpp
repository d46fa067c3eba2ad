#include "daemon/recording_reader.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string_view>

namespace flockd::daemon {

namespace {

constexpr std::size_t kColumns = 19;  // t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px..pvz,vbat
// The recorder's longest row is under 400 characters (its buffer); a longer line is not its.
constexpr std::size_t kMaxLine = 4096;

std::optional<double> number(std::string_view s) {
  if (s.empty()) return std::nullopt;
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || end != s.data() + s.size()) return std::nullopt;
  return v;
}

std::uint8_t intern(std::vector<std::string>& table, std::string_view s) {
  for (std::size_t i = 0; i < table.size(); ++i) {
    if (table[i] == s) return static_cast<std::uint8_t>(i);
  }
  table.emplace_back(s);
  return static_cast<std::uint8_t>(table.size() - 1);
}

}  // namespace

Result<Recording> read_recording(std::istream& in, const std::string& source) {
  Recording r;
  std::string line;
  std::size_t line_no = 0;
  std::vector<std::string_view> cols;
  auto fail = [&](const std::string& why) -> Result<Recording> {
    return unexpected(source + ":" + std::to_string(line_no) + ": " + why);
  };
  // A flight that ended in a crash leaves its last line half-written: that line (and only
  // the last) is dropped, and said, instead of refusing the whole flight.
  auto last_line = [&in] { return in.peek() == std::char_traits<char>::eof(); };
  auto broken = [&](const std::string& why) -> std::optional<Result<Recording>> {
    if (last_line() && !r.ticks.empty()) {
      r.dropped_last_line = source + ":" + std::to_string(line_no) + ": " + why;
      return std::nullopt;
    }
    return fail(why);
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (line.size() > kMaxLine) {
      if (auto e = broken("a line of " + std::to_string(line.size()) + " characters")) return *e;
      break;
    }
    if (line_no == 1 && line.rfind("t,who,", 0) == 0) continue;  // the header
    cols.clear();
    std::string_view rest(line);
    for (;;) {
      const auto comma = rest.find(',');
      cols.push_back(rest.substr(0, comma));
      if (comma == std::string_view::npos) break;
      rest.remove_prefix(comma + 1);
    }
    if (cols.size() != kColumns) {
      if (auto e =
              broken(std::to_string(cols.size()) + " columns, not " + std::to_string(kColumns))) {
        return *e;
      }
      break;
    }
    const auto t = number(cols[0]);
    if (!t || !std::isfinite(*t)) {
      if (auto e = broken("t '" + std::string(cols[0]) + "' is not a number")) return *e;
      break;
    }
    std::array<double, 3> xyz{};
    bool numbers = true;
    for (int k = 0; k < 3; ++k) {
      const auto v = number(cols[5 + static_cast<std::size_t>(k)]);
      numbers = numbers && v.has_value();
      if (v) xyz[static_cast<std::size_t>(k)] = *v;
    }
    if (!numbers) {
      if (auto e = broken("x, y or z is not a number")) return *e;
      break;
    }
    if (cols[1] == "vc") {
      if (!r.ticks.empty() && *t < r.ticks.back().t) return fail("t goes backwards");
      if (r.labels.size() >= 250) return fail("more than 250 distinct states, roles and links");
      RecordedTick tick;
      tick.t = *t;
      tick.state = intern(r.labels, cols[2]);
      tick.vc = xyz;
      tick.vc_yaw = number(cols[8]).value_or(0.0);
      tick.drones.reserve(r.drones.size());
      r.ticks.push_back(std::move(tick));
      continue;
    }
    if (r.ticks.empty()) return fail("a drone's row before the first VC row");
    RecordedTick& tick = r.ticks.back();
    if (*t != tick.t) return fail("a drone's row at another t than its VC row");
    if (r.labels.size() >= 250) return fail("more than 250 distinct states, roles and links");
    RecordedDrone d;
    const auto name = cols[1];
    const auto known = std::find(r.drones.begin(), r.drones.end(), name);
    if (known == r.drones.end()) {
      if (r.drones.size() >= 1000) return fail("more than 1000 drones");
      r.drones.emplace_back(name);
    }
    d.drone = static_cast<std::uint16_t>(std::find(r.drones.begin(), r.drones.end(), name) -
                                         r.drones.begin());
    d.role = intern(r.labels, cols[3]);
    d.link = intern(r.labels, cols[4]);
    d.reference = xyz;
    const auto px = number(cols[12]), py = number(cols[13]), pz = number(cols[14]);
    if (px && py && pz) d.position = std::array<double, 3>{*px, *py, *pz};
    d.vbat = number(cols[18]);
    tick.drones.push_back(d);
  }
  return r;
}

const RecordedTick* tick_at(const Recording& recording, double t) {
  const auto& ticks = recording.ticks;
  if (ticks.empty()) return nullptr;
  auto it = std::upper_bound(ticks.begin(), ticks.end(), t,
                             [](double v, const RecordedTick& k) { return v < k.t; });
  if (it == ticks.begin()) return &ticks.front();
  return &*std::prev(it);
}

}  // namespace flockd::daemon
