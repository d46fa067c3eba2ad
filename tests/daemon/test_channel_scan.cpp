// The scan's plan and its reading, against sweeps and answers worked out by hand from the
// rules in daemon/channel_scan.hpp: the 2.0 reaches channel 100 and never sends 250K; each
// sweep at most max_sweep_s at 1 ms a try (3 ms at 250K); the least loaded dongle first,
// the first listed on a tie.
#include <doctest/doctest.h>

#include <algorithm>
#include <set>

#include "daemon/channel_scan.hpp"

namespace {

using namespace flockd;
using crtp::DataRate;
using daemon::ScanDongle;
using daemon::ScanDrone;
using daemon::ScanPlace;
using daemon::ScanVerdict;

constexpr std::uint64_t kDefault = 0xE7E7E7E7E7;

ScanDrone drone(const char* name, int radio, std::uint64_t address, int channel,
                DataRate rate = DataRate::rate_2m) {
  return {name, radio, {channel, rate, address}};
}

const ScanDongle kCr2{0, true, true, 100, false};
const ScanDongle kPa{1, true, true, 125, true};

// Every channel swept for (address, rate), from the plan.
std::set<int> swept(const daemon::ScanPlan& plan, std::uint64_t address, DataRate rate) {
  std::set<int> out;
  for (const auto& s : plan.sweeps) {
    if (s.request.address != address || s.request.rate != rate) continue;
    for (int ch = s.request.first; ch <= s.request.last; ++ch) CHECK(out.insert(ch).second);
  }
  return out;
}

std::set<int> range(int a, int b) {
  std::set<int> s;
  for (int i = a; i <= b; ++i) s.insert(i);
  return s;
}

TEST_CASE("plan: a 2.0 and a PA share the sweeps; 250K and channels above 100 on the PA") {
  const std::vector<ScanDrone> drones = {drone("cf1", 0, 0xE7E7E7E701, 80),
                                         drone("cf2", 1, 0xE7E7E7E702, 110, DataRate::rate_250k)};
  const std::vector<ScanDongle> dongles = {kCr2, kPa};
  const auto plan = daemon::plan_scan(config::ScanConfig{}, drones, dongles);
  CHECK(plan.not_scanned.empty());
  // 3 addresses (cf1's, cf2's, the factory default) x (2M: 0-100, 101-125; 1M: the same;
  // 250K: 41 channels a sweep at 6 ms a channel, 0-40, 41-81, 82-100, 101-125) = 24.
  CHECK(plan.sweeps.size() == 24);
  for (std::uint64_t a : {std::uint64_t{0xE7E7E7E701}, std::uint64_t{0xE7E7E7E702}, kDefault}) {
    for (auto r : {DataRate::rate_2m, DataRate::rate_1m, DataRate::rate_250k}) {
      CHECK(swept(plan, a, r) == range(0, 125));
    }
  }
  int on_cr2 = 0;
  for (const auto& s : plan.sweeps) {
    CAPTURE(s.request.first);
    CHECK(s.request.arc == 1);
    CHECK(daemon::sweep_seconds(s.request) <= daemon::kMaxSweep_s + 1e-12);
    if (s.radio == 0) {
      ++on_cr2;
      CHECK(s.request.last <= 100);
      CHECK(s.request.rate != DataRate::rate_250k);
    }
  }
  // By hand, loads in seconds (0.202 for a 0-100 sweep at 2M/1M, 0.05 for 101-125, 0.756
  // for the four 250K ones): the CR2 takes cf1's 2M (tie: listed first), then the PA is
  // ahead until cf2's address: 2M and 1M of cf2's and of the default go to the CR2.
  CHECK(on_cr2 == 5);
}

TEST_CASE("plan: with only a 2.0, what it cannot reach is said, not swept") {
  const std::vector<ScanDrone> drones = {drone("cf1", 0, 0xE7E7E7E701, 110)};
  const std::vector<ScanDongle> dongles = {kCr2};
  const auto plan = daemon::plan_scan(config::ScanConfig{}, drones, dongles);
  CHECK(plan.not_scanned ==
        std::vector<std::string>{
            "250K: no running Crazyradio PA (a Crazyradio 2.0 does not send 250K)",
            "channels above 100: no running Crazyradio PA (a Crazyradio 2.0 reaches channel "
            "100)"});
  CHECK(swept(plan, 0xE7E7E7E701, DataRate::rate_2m) == range(0, 100));
  CHECK(swept(plan, 0xE7E7E7E701, DataRate::rate_250k).empty());
  // Its place could not be swept: not_scanned, even with no answers at all.
  const auto report = daemon::summarize_scan(drones, plan, {});
  REQUIRE(report.drones.size() == 1);
  CHECK(report.drones[0].verdict == ScanVerdict::not_scanned);
  CHECK(report.drones[0].detail == "110/2M could not be swept");
}

TEST_CASE("plan: a drone's own place is always swept, inside the range and rates or not") {
  config::ScanConfig c;
  c.first_channel = 0;
  c.last_channel = 10;
  c.rates = {DataRate::rate_2m};
  c.addresses = {};
  const std::vector<ScanDrone> drones = {drone("cf1", 0, 0xE7E7E7E701, 80),
                                         drone("cf2", 0, 0xE7E7E7E701, 5, DataRate::rate_1m)};
  const std::vector<ScanDongle> dongles = {kCr2};
  const auto plan = daemon::plan_scan(c, drones, dongles);
  std::set<int> want_2m = range(0, 10);
  want_2m.insert(80);
  CHECK(swept(plan, 0xE7E7E7E701, DataRate::rate_2m) == want_2m);
  CHECK(swept(plan, 0xE7E7E7E701, DataRate::rate_1m) == std::set<int>{5});
  CHECK(plan.sweeps.size() == 3);
}

TEST_CASE("plan: sweeps cut to max_sweep_s; the address range; no dongle running") {
  config::ScanConfig c;
  c.rates = {DataRate::rate_2m};
  c.addresses = {};
  c.address_range = std::make_pair(std::uint64_t{0xE7E7E7E710}, std::uint64_t{0xE7E7E7E712});
  const std::vector<ScanDongle> dongles = {kCr2};
  // 0.05 s at 2 ms a channel (ARC 1): 25 channels a sweep.
  const auto plan = daemon::plan_scan(c, {}, dongles, 0.05);
  REQUIRE(plan.sweeps.size() == 3 * 5);
  CHECK(plan.sweeps[0].request.first == 0);
  CHECK(plan.sweeps[0].request.last == 24);
  CHECK(plan.sweeps[4].request.first == 100);
  CHECK(plan.sweeps[4].request.last == 100);
  CHECK(plan.sweeps[5].request.address == 0xE7E7E7E711);
  CHECK(plan.sweeps[14].request.address == 0xE7E7E7E712);

  const ScanDongle closed{0, false, true, 100, false};
  const ScanDongle udp{1, true, false, 100, false};
  const std::vector<ScanDongle> none = {closed, udp};
  const auto empty = daemon::plan_scan(c, {}, none);
  CHECK(empty.sweeps.empty());
  CHECK(empty.not_scanned == std::vector<std::string>{"every channel: no dongle running"});
}

TEST_CASE("summary: found, elsewhere, silent, a failed sweep, and a stranger") {
  const std::vector<ScanDrone> drones = {
      drone("cf1", 0, 0xE7E7E7E701, 80), drone("cf2", 1, 0xE7E7E7E702, 80),
      drone("cf3", 0, 0xE7E7E7E703, 80), drone("cf4", 1, 0xE7E7E7E704, 90, DataRate::rate_1m)};
  const auto answer = [](int radio, std::uint64_t address, DataRate rate, std::vector<int> chs,
                         std::string error = "") {
    daemon::ScanSweepOutcome o;
    o.radio = radio;
    o.result.request = {rate, address, 0, 100, 1};
    o.result.channels = std::move(chs);
    o.result.error = std::move(error);
    return o;
  };
  const std::vector<daemon::ScanSweepOutcome> outcomes = {
      answer(0, 0xE7E7E7E701, DataRate::rate_2m, {80, 81}),  // and a neighbour channel
      answer(1, 0xE7E7E7E702, DataRate::rate_2m, {60}),
      answer(0, 0xE7E7E7E703, DataRate::rate_2m, {}),
      answer(1, 0xE7E7E7E704, DataRate::rate_1m, {90}, "usb error: pipe"),
      answer(0, kDefault, DataRate::rate_2m, {80}),
  };
  const auto report = daemon::summarize_scan(drones, daemon::ScanPlan{}, outcomes);
  REQUIRE(report.drones.size() == 4);
  CHECK(report.drones[0].verdict == ScanVerdict::found);
  CHECK(report.drones[0].detail == "answers at 80/2M");
  CHECK(report.drones[0].elsewhere ==
        std::vector<ScanPlace>{{81, DataRate::rate_2m, 0xE7E7E7E701}});
  CHECK(report.drones[1].verdict == ScanVerdict::elsewhere);
  CHECK(report.drones[1].detail ==
        "no answer at 80/2M, but its address answers at radio://1/60/2M/E7E7E7E702: its URI or "
        "its radio settings are wrong");
  CHECK(report.drones[2].verdict == ScanVerdict::silent);
  // The failed sweep's answers count for nothing: not swept.
  CHECK(report.drones[3].verdict == ScanVerdict::not_scanned);
  REQUIRE(report.errors.size() == 1);
  CHECK(report.errors[0] == "radio 1: sweep of E7E7E7E704 at 1M, channels 0-100: usb error: pipe");
  REQUIRE(report.unconfigured.size() == 1);
  CHECK(report.unconfigured[0].first == 0);
  CHECK(report.unconfigured[0].second == ScanPlace{80, DataRate::rate_2m, kDefault});
  CHECK_FALSE(report.all_found());
  CHECK(daemon::place_uri(0, report.unconfigured[0].second) == "radio://0/80/2M/E7E7E7E7E7");
  CHECK(daemon::to_string(ScanVerdict::not_scanned) == "not_scanned");
}

TEST_CASE("a drone whose link is up: found by it, its channel and the next ones not swept") {
  // A probe it heard would take its safelink bits and its waiting downlink packet.
  auto live = drone("cf1", 0, 0xE7E7E7E701, 80);
  live.link_up = true;
  const std::vector<ScanDrone> drones = {live, drone("cf2", 0, 0xE7E7E7E702, 80)};
  config::ScanConfig c;
  c.rates = {DataRate::rate_2m};
  c.addresses = {};
  const std::vector<ScanDongle> dongles = {kPa};
  const auto plan = daemon::plan_scan(c, drones, dongles);
  std::set<int> want = range(0, 125);
  want.erase(79);
  want.erase(80);
  want.erase(81);
  CHECK(swept(plan, 0xE7E7E7E701, DataRate::rate_2m) == want);
  CHECK(swept(plan, 0xE7E7E7E702, DataRate::rate_2m) == range(0, 125));
  // 0-78, 82-100, 101-125 for cf1's address; 0-100, 101-125 for cf2's.
  CHECK(plan.sweeps.size() == 5);
  const auto report = daemon::summarize_scan(drones, plan, {});
  CHECK(report.drones[0].verdict == ScanVerdict::found);
  CHECK(report.drones[0].detail == "its link answers at 80/2M (its place is not swept)");
  // Nothing answered for cf2, and its place was planned but no sweep came back.
  CHECK(report.drones[1].verdict == ScanVerdict::not_scanned);
}

TEST_CASE("summary: two drones on one address, each at its own place") {
  // A place that is another configured drone's is not "elsewhere" for the first.
  const std::vector<ScanDrone> drones = {drone("a", 0, 0xE7E7E7E701, 20),
                                         drone("b", 0, 0xE7E7E7E701, 40)};
  daemon::ScanSweepOutcome o;
  o.result.request = {DataRate::rate_2m, 0xE7E7E7E701, 0, 100, 1};
  o.result.channels = {20, 40};
  const std::vector<daemon::ScanSweepOutcome> outcomes = {o};
  const auto report = daemon::summarize_scan(drones, daemon::ScanPlan{}, outcomes);
  CHECK(report.all_found());
  CHECK(report.drones[0].elsewhere.empty());
  CHECK(report.drones[1].elsewhere.empty());
}

}  // namespace
