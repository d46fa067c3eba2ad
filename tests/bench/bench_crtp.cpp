// CRTP benchmarks: codecs, and the radio scheduler on the mock's timing model.
//   EncodeFullState / DecodeFullState   one full-state setpoint (29 bytes).
//   Scheduler/<model>/<drones>/<dead>    10 simulated seconds of a saturated dongle
//       (model 0 = Crazyradio PA 99.55, legacy mode; 1 = Crazyradio 2.0 5.4, inline mode),
//       every drone polled in every free slot and sent a fresh setpoint every 10 ms, real
//       driver and RadioScheduler over the mock on a SimulatedClock. Counters:
//         efficiency      achieved exchanges/s over the model's limit: 1 / (bulk OUT + IN),
//                         plus one control transfer per exchange in legacy mode with more
//                         than one drone (the address switch). Floor 0.95 (healthy runs).
//         exchanges_s     achieved unicast exchanges per simulated second.
//         sp_rate_mean    acked setpoints per second per live drone; sp_rate_min the lowest.
//         spread          sp_rate_min / sp_rate_mean. Floor 0.90 with one dead drone.
//         kept            (dead runs) live drones' mean rate over the healthy run's mean.
//         dead_air        (dead runs) fraction of the air time spent probing the dead one.
// Wall time per iteration is the cost of simulating it (drones, dongle, scheduler).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <map>
#include <memory>
#include <numeric>
#include <vector>

#include "base/clock.hpp"
#include "crtp/mock_crazyradio.hpp"
#include "crtp/radio_medium.hpp"
#include "crtp/radio_scheduler.hpp"
#include "crtp/setpoint_codec.hpp"

namespace {

using namespace flockd;
using namespace flockd::crtp;
using namespace std::chrono_literals;

FullStateSetpoint sample_full_state() {
  FullStateSetpoint sp;
  sp.position = {1.25f, -0.5f, 1.0f};
  sp.velocity = {0.3f, 0.1f, 0.0f};
  sp.acceleration = {0.05f, 0.0f, -0.02f};
  sp.attitude = {0.0f, 0.0f, 0.3826834f, 0.9238795f};
  sp.angular_rate = {0.0f, 0.0f, 0.2f};
  return sp;
}

void EncodeFullState(benchmark::State& state) {
  FullStateSetpoint sp = sample_full_state();
  for (auto _ : state) {
    auto p = encode_full_state_setpoint(sp);
    benchmark::DoNotOptimize(p);
    sp.position.x += 1e-6f;
  }
}
BENCHMARK(EncodeFullState);

void DecodeFullState(benchmark::State& state) {
  const CrtpPacket p = encode_full_state_setpoint(sample_full_state()).value();
  for (auto _ : state) {
    auto sp = decode_generic_setpoint(p);
    benchmark::DoNotOptimize(sp);
  }
}
BENCHMARK(DecodeFullState);

struct RunResult {
  double exchanges_per_s = 0;
  std::vector<double> live_rates;  // acked setpoints per second
  double dead_air = 0;
};

constexpr Nanos kRun = 10s;

RunResult run_dongle(std::uint16_t bcd, int drones, bool one_dead) {
  SimulatedClock clock;
  RadioMedium medium(clock);
  MockUsbBackend backend;
  backend.add(std::make_shared<MockCrazyradio>(bcd, "BENCH", &medium, clock));
  RadioSchedulerConfig config;
  config.serial = "BENCH";
  RadioScheduler radio(backend, clock, config);
  std::vector<std::shared_ptr<CrazyflieLink>> links;
  for (int i = 0; i < drones; ++i) {
    SimulatedCrazyflieConfig c;
    c.name = "cf" + std::to_string(i);
    c.address = 0xE7E7E7E700 + static_cast<std::uint64_t>(i);
    c.seed = c.address;
    medium.add(c);
    LinkConfig l;
    l.name = c.name;
    l.target.address = c.address;
    l.poll_period = Nanos(0);  // saturate: every free slot is used
    links.push_back(radio.add_link(l).value());
  }
  const int dead = one_dead ? drones / 2 : -1;
  radio.run_for(100ms);  // open and handshakes
  if (dead >= 0) medium.at(static_cast<std::size_t>(dead)).set_dead(true);
  radio.run_for(100ms);  // the dead one is rationed from its third miss

  const Nanos t0 = clock.now();
  const auto s0 = radio.stats();
  std::vector<std::uint64_t> acked0;
  for (auto& l : links) acked0.push_back(l->stats().counters.setpoints_acked);
  PositionSetpoint sp;
  for (Nanos t = t0; t < t0 + kRun; t += 10ms) {
    radio.run_until(t);
    sp.position.x += 0.001f;
    const CrtpPacket p = encode_position_setpoint(sp).value();
    for (auto& l : links) l->post_setpoint(p);
  }
  radio.run_until(t0 + kRun);
  const double seconds = to_seconds(clock.now() - t0);
  const auto s1 = radio.stats();

  RunResult r;
  r.exchanges_per_s = static_cast<double>(s1.exchanges - s0.exchanges) / seconds;
  r.dead_air = to_seconds(s1.probe_airtime - s0.probe_airtime) / seconds;
  for (int i = 0; i < drones; ++i) {
    if (i == dead) continue;
    const auto acked = links[static_cast<std::size_t>(i)]->stats().counters.setpoints_acked;
    r.live_rates.push_back(static_cast<double>(acked - acked0[static_cast<std::size_t>(i)]) /
                           seconds);
  }
  return r;
}

double model_limit(std::uint16_t bcd, int drones) {
  const MockRadioTiming t = default_mock_timing(bcd);
  Nanos per = t.bulk_out + t.bulk_in;
  const bool legacy = mock_radio_features(bcd).inline_max_mode == 0;
  if (legacy && drones > 1) per += t.control_transfer;  // SET_RADIO_ADDRESS per exchange
  return 1.0 / to_seconds(per);
}

double mean(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

void Scheduler(benchmark::State& state) {
  const std::uint16_t bcd = state.range(0) == 0 ? 0x9955 : 0x0504;
  const int drones = static_cast<int>(state.range(1));
  const bool dead = state.range(2) != 0;
  static std::map<std::pair<std::uint16_t, int>, double> healthy_mean;

  RunResult r;
  for (auto _ : state) {
    r = run_dongle(bcd, drones, dead);
    benchmark::DoNotOptimize(r.exchanges_per_s);
  }
  const double limit = model_limit(bcd, drones);
  const double m = mean(r.live_rates);
  const double lo =
      r.live_rates.empty() ? 0.0 : *std::min_element(r.live_rates.begin(), r.live_rates.end());
  state.counters["efficiency"] = r.exchanges_per_s / limit;
  state.counters["exchanges_s"] = r.exchanges_per_s;
  state.counters["limit_s"] = limit;
  state.counters["sp_rate_mean"] = m;
  state.counters["sp_rate_min"] = lo;
  state.counters["spread"] = m > 0 ? lo / m : 0.0;
  const auto key = std::make_pair(bcd, drones);
  if (!dead) {
    healthy_mean[key] = m;
    if (r.exchanges_per_s / limit < 0.95) state.SkipWithError("efficiency below the 0.95 floor");
  } else {
    if (!healthy_mean.count(key))
      healthy_mean[key] = mean(run_dongle(bcd, drones, false).live_rates);
    state.counters["kept"] = m / healthy_mean[key];
    state.counters["dead_air"] = r.dead_air;
    if (lo < 0.9 * m) state.SkipWithError("a live drone below 90 % of the mean rate");
  }
}
BENCHMARK(Scheduler)
    ->ArgNames({"model", "drones", "dead"})
    ->ArgsProduct({{0, 1}, {1, 3, 10, 20}, {0}})
    ->ArgsProduct({{0, 1}, {3, 10, 20}, {1}})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
