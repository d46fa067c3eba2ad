// CRTP benchmarks: codecs, and what the drones get from the radio scheduler.
//   EncodeFullState / DecodeFullState   one full-state setpoint (29 bytes).
//   DroneSide/<scheduler>/loss_pct:<L>/dead:<D>
//       12 simulated Crazyflies on one mock Crazyradio 2.0 (5.4, inline mode), on a
//       simulated clock (deterministic): 1 s to connect, then 10 s measured. The ground
//       computes a full-state setpoint for every drone every 10 ms (100 Hz) and posts it;
//       every drone runs the telemetry log block the daemon creates (six floats every 20 ms,
//       down on the acks), and the e-stop watchdog broadcasts go out every 250 ms (both
//       encodings, twice each, as the daemon sends them with health.estop_watchdog). Every
//       drone loses L % of the packets sent to it and L % of its acks (each radio attempt:
//       the simulated Crazyflie's uplink/downlink loss). With dead:1 one drone hears nothing
//       (the others are measured).
//       <scheduler>: `round_robin`, a plain baseline written below (the links in turn, one
//       exchange each, on the same Crazyradio driver and mock, without safelink);
//       `round_robin_safelink`, the same with safelink as crazyflie-link-cpp's radio thread
//       runs it (the peers' pass); `flockd`, the RadioScheduler and CrazyflieLinks the
//       daemon runs; `flockd_no_echo`, the same without the links' latency echoes (not the
//       daemon: it tells what they cost).
//       Measured in the simulated Crazyflies, not at the ground:
//         age_p50_ms, age_p99_ms, age_max_ms
//                   age of the setpoint the firmware flies on, sampled at every firmware
//                   tick (2 ms) of every live drone: the tick's time minus the time the
//                   ground computed that setpoint's value. The value carries its own tick
//                   number (x = k mm), and the firmware's record of the packets it took
//                   says when each came, so the drone side knows which one it flies.
//         rate_min, rate_median
//                   new setpoints the firmware accepted per second (a value taken twice
//                   counts once), lowest and median over the live drones.
//       and at the ground: telemetry_min (distinct log samples received per second, lowest
//       live drone) and exchanges_s (unicast exchanges the dongle carried per second).
//       flockd also reports both baselines' figures of the same scenario (rr_*,
//       rr_safelink_*), the ratios (rr_p99_ratio, rr_rate_min_ratio, ...) and beats_rr,
//       beats_rr_safelink; the program exits 1, naming the scenarios, unless in every
//       scenario run flockd's lowest rate is above each baseline's and its p99 age is not
//       above it. Not "below": the ages are whole firmware ticks (2 ms), and at 10 % loss no
//       order of twelve exchanges gets under 18 ms (docs/performance.md), so there all sit
//       on the floor.
// Wall time per iteration is the cost of simulating it (drones, dongle, scheduler).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "base/clock.hpp"
#include "crtp/crazyradio.hpp"
#include "crtp/link.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/radio_scheduler.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "crtp/uri.hpp"
#include "sim/mock_crazyradio.hpp"
#include "sim/radio_medium.hpp"
#include "sim/simulated_crazyflie.hpp"

namespace {

using namespace flockd;
using namespace flockd::crtp;
using namespace flockd::sim;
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

// ---- The drone side ---------------------------------------------------------------------

constexpr int kDrones = 12;
constexpr std::uint16_t kCrazyradio2 = 0x0504;  // 5.4: inline mode
constexpr int kChannel = 80;
constexpr Nanos kTick = 10ms;  // the daemon's stream: 100 Hz
constexpr Nanos kWarmUp = 1s;  // safelink handshakes, first setpoints
constexpr Nanos kMeasured = 10s;
constexpr Nanos kFirmwareTick = 2ms;      // SimulatedCrazyflieConfig::firmware_tick
constexpr Nanos kWatchdogPeriod = 250ms;  // the daemon's e-stop watchdog broadcasts
constexpr std::uint8_t kLogBlock = 1;

std::uint64_t address_of(int i) {
  return 0xE7E7E7E701ull + static_cast<std::uint64_t>(i);
}

// The tick number k rides in the value (x = k mm): the drone side reads which setpoint it
// flies. The ground computed setpoint k at tick k's deadline.
CrtpPacket setpoint_for(int drone, std::int64_t k) {
  FullStateSetpoint sp;
  sp.position = {static_cast<float>(k) / 1000.0f, 0.5f * static_cast<float>(drone), 1.0f};
  return encode_full_state_setpoint(sp).value();
}

std::optional<std::int64_t> tick_of(const SimReceivedPacket& r) {
  auto p = decode_packet(r.bytes.span());
  if (!p || p->port() != Port::setpoint_generic || p->channel() != kSetpointChannel) {
    return std::nullopt;
  }
  auto sp = decode_generic_setpoint(*p);
  if (!sp) return std::nullopt;
  const auto* fs = std::get_if<FullStateSetpoint>(&*sp);
  if (!fs) return std::nullopt;
  return std::llround(static_cast<double>(fs->position.x) * 1000.0);
}

// The air, the dongle and the drones, identical for both schedulers.
struct World {
  SimulatedClock clock;
  RadioMedium medium{clock};
  MockUsbBackend backend;
  std::vector<SimulatedCrazyflie*> drones;
  // Per drone: (firmware reception time, setpoint tick) of every setpoint it accepted.
  std::vector<std::vector<std::pair<Nanos, std::int64_t>>> accepted;

  World(double loss, bool one_dead) : accepted(kDrones) {
    MockCrazyradioConfig dongle;
    dongle.bcd_device = kCrazyradio2;
    dongle.serial = "BENCH";
    backend.add(std::make_shared<MockCrazyradio>(dongle, &medium, clock));
    for (int i = 0; i < kDrones; ++i) {
      SimulatedCrazyflieConfig c;
      c.name = "cf" + std::to_string(i + 1);
      c.address = address_of(i);
      c.channel = kChannel;
      c.seed = c.address;
      c.initial_position = {0.0, 0.5 * i, 0.0};
      SimulatedCrazyflie& cf = medium.add(c);
      // The block the daemon's TelemetrySession sets up (stateEstimate x, y, z, vx, vy, vz,
      // every 20 ms), put straight into the firmware so both schedulers carry the same
      // downlink from the start.
      std::vector<LogBlockEntry> entries;
      for (std::uint16_t id = 0; id < 6; ++id)
        entries.push_back({id, LogType::float32, LogType::float32});
      for (const CrtpPacket& p :
           {encode_log_reset(), encode_log_create_block(kLogBlock, entries).value(),
            encode_log_start_block(kLogBlock, 2)}) {
        (void)cf.receive_broadcast(p.to_wire().span(), clock.now());
      }
      cf.clear_received();
      cf.set_packet_loss(loss, loss);
      drones.push_back(&cf);
    }
    if (one_dead) drones[kDrones / 2]->set_dead(true);
  }

  // Moves what the firmwares accepted since the last call into `accepted`.
  void collect() {
    for (int i = 0; i < kDrones; ++i) {
      for (const auto& r : drones[i]->received()) {
        if (r.broadcast) continue;
        if (auto k = tick_of(r)) accepted[static_cast<std::size_t>(i)].emplace_back(r.t, *k);
      }
      drones[i]->clear_received();
    }
  }
};

// The ground: posts setpoints and broadcasts, and runs the radio until a time.
class Ground {
 public:
  Ground() : telemetry(kDrones) {}
  virtual ~Ground() = default;
  // Per drone: (ground reception time, firmware timestamp) of every log sample received.
  std::vector<std::vector<std::pair<Nanos, std::uint32_t>>> telemetry;

  void on_downlink(int drone, const CrtpPacket& p, Nanos t) {
    if (p.port() != Port::log || p.channel() != kLogDataChannel) return;
    if (auto d = decode_log_data(p))
      telemetry[static_cast<std::size_t>(drone)].emplace_back(t, d->timestamp_ms);
  }
  virtual void post_setpoint(int drone, const CrtpPacket& p, Nanos created) = 0;
  virtual void broadcast(const CrtpPacket& p, int repeats) = 0;
  virtual void run_until(Nanos t) = 0;
  virtual void after_tick() {}
};

// flockd: one RadioScheduler for the dongle, a CrazyflieLink per drone from its URI, as the
// station builds them.
class FlockdGround final : public Ground {
 public:
  FlockdGround(World& w, bool echo) : radio_(w.backend, w.clock, config()) {
    for (int i = 0; i < kDrones; ++i) {
      char uri[64];
      std::snprintf(uri, sizeof uri, "radio://0/%d/2M/%010llX", kChannel,
                    static_cast<unsigned long long>(address_of(i)));
      auto lc = link_config_from_uri(parse_uri(uri).value(), "cf" + std::to_string(i + 1));
      if (!echo) lc.echo_period = Nanos(0);
      links_.push_back(radio_.add_link(lc).value());
    }
  }
  void post_setpoint(int drone, const CrtpPacket& p, Nanos created) override {
    links_[static_cast<std::size_t>(drone)]->post_setpoint(p, created);
  }
  void broadcast(const CrtpPacket& p, int repeats) override {
    BroadcastOptions bo;
    bo.repeats = repeats;
    radio_.broadcast(p, bo);
  }
  void run_until(Nanos t) override { radio_.run_until(t); }
  void after_tick() override {
    // The station drains every link each tick (telemetry, request results).
    for (std::size_t i = 0; i < links_.size(); ++i) {
      for (const auto& d : links_[i]->take_downlink())
        on_downlink(static_cast<int>(i), d.packet, d.t);
      (void)links_[i]->take_results();
    }
    (void)radio_.take_link_events();
    (void)radio_.take_dongle_events();
  }

 private:
  static RadioSchedulerConfig config() {
    RadioSchedulerConfig c;
    c.serial = "BENCH";
    return c;
  }
  RadioScheduler radio_;
  std::vector<std::shared_ptr<CrazyflieLink>> links_;
};

// The baselines: a plain round robin over the same Crazyradio driver and mock dongle. The
// links in turn, one exchange each, whatever it carries: the newest setpoint posted for that
// drone while it is not acked (an unacked one goes again in the link's next turn, unless a
// newer one replaced it), else a null packet (a poll, which brings the telemetry down).
// Broadcasts due go out before the next exchange. No mailbox priority, no stale-setpoint
// drop, no rationing of links that stop answering.
// Without safelink (`round_robin`) every packet the drone hears is taken. With it
// (`round_robin_safelink`, the pass crazyflie-link-cpp's radio thread makes over its
// connections, which Crazyswarm2's C++ backend flies on): the handshake first, the sequence
// bits on every packet, an unacked packet goes again as it was (same bits) in the link's next
// turn, and a downlink packet is taken once (its down bit).
class RoundRobinGround final : public Ground {
 public:
  RoundRobinGround(World& w, bool safelink)
      : clock_(w.clock), safelink_(safelink), links_(kDrones) {
    const auto found = w.backend.list(kCrazyradioVendorId, kCrazyradioProductId);
    radio_ = std::make_unique<Crazyradio>(w.backend.open(found.at(0)).value());
    bool ok = radio_->init().has_value();
    ok = ok && radio_->set_arc(3).has_value();
    ok = ok && radio_->set_power(3).has_value();
    if (!ok) throw std::runtime_error("round robin: the mock dongle did not initialise");
    for (int i = 0; i < kDrones; ++i) {
      RadioTarget t;
      t.channel = kChannel;
      t.address = address_of(i);
      targets_.push_back(t);
    }
    if (!safelink_) return;
    // As link-cpp: the enable packet until any ack (a dead drone never gives one).
    const WireBytes enable = safelink_probe_wire(true);
    for (std::size_t i = 0; i < targets_.size(); ++i) {
      for (int attempt = 0; attempt < 20; ++attempt) {
        auto r = radio_->send(targets_[i], enable.span());
        if (r && r->acked) break;
      }
    }
  }
  void post_setpoint(int drone, const CrtpPacket& p, Nanos) override {
    links_[static_cast<std::size_t>(drone)].pending = p.to_wire();
  }
  void broadcast(const CrtpPacket& p, int repeats) override {
    for (int k = 0; k < repeats; ++k) broadcasts_.push_back({clock_.now() + k * 1ms, p.to_wire()});
    std::stable_sort(broadcasts_.begin(), broadcasts_.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
  }
  void run_until(Nanos t) override {
    while (clock_.now() < t) {
      if (!broadcasts_.empty() && broadcasts_.front().first <= clock_.now()) {
        RadioTarget to;
        to.channel = kChannel;
        to.address = kBroadcastAddress;
        (void)radio_->broadcast(to, broadcasts_.front().second.span());
        broadcasts_.pop_front();
        continue;
      }
      const std::size_t i = cursor_;
      cursor_ = (cursor_ + 1) % targets_.size();
      Link& l = links_[i];
      WireBytes bytes;
      bool setpoint = false;
      if (l.retry) {
        bytes = *l.retry;  // exactly as it went: same bits
      } else {
        setpoint = l.pending.has_value();
        bytes = setpoint ? *l.pending : null_packet_wire();
        if (setpoint && safelink_) l.pending.reset();  // from now on it is the retry
        if (safelink_) bytes = with_link_bits(bytes, l.up, l.down);
      }
      auto r = radio_->send(targets_[i], bytes.span());
      if (!r || !r->acked) {
        if (safelink_) l.retry = bytes;
        continue;
      }
      if (!safelink_ && setpoint) l.pending.reset();
      l.retry.reset();
      if (safelink_) l.up ^= 1;
      if (r->payload.empty()) continue;
      if (safelink_) {
        if ((r->payload[0] & 0x04) != (l.down << 2)) continue;  // a downlink seen already
        l.down ^= 1;
      }
      if (is_null_header(r->payload[0])) continue;
      // decode_packet drops the link bits.
      if (auto p = decode_packet(r->payload.span()))
        on_downlink(static_cast<int>(i), *p, clock_.now());
    }
  }

 private:
  struct Link {
    std::optional<WireBytes> pending;  // the newest setpoint not yet sent
    std::optional<WireBytes> retry;    // safelink: what went unacked, to go again as it was
    std::uint8_t up = 0, down = 0;     // safelink's sequence bits (the host starts at 0, 0)
  };
  SimulatedClock& clock_;
  const bool safelink_;
  std::unique_ptr<Crazyradio> radio_;
  std::vector<RadioTarget> targets_;
  std::vector<Link> links_;
  std::deque<std::pair<Nanos, WireBytes>> broadcasts_;
  std::size_t cursor_ = 0;
};

struct DroneSideResult {
  double age_p50_ms = 0, age_p99_ms = 0, age_max_ms = 0;
  double rate_min = 0, rate_median = 0;
  double telemetry_min = 0;  // distinct log samples the ground received per second, lowest
  double exchanges_s = 0;    // unicast exchanges the dongle carried per second
  bool consistent = true;    // the firmwares' own setpoint counters agree with what was read
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const auto n = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n), v.end());
  return v[n];
}

enum class Scheduler { round_robin, round_robin_safelink, flockd, flockd_no_echo };

DroneSideResult run_drone_side(Scheduler s, double loss, bool one_dead) {
  World w(loss, one_dead);
  std::unique_ptr<Ground> ground;
  if (s == Scheduler::round_robin || s == Scheduler::round_robin_safelink) {
    ground = std::make_unique<RoundRobinGround>(w, s == Scheduler::round_robin_safelink);
  } else {
    ground = std::make_unique<FlockdGround>(w, s == Scheduler::flockd);
  }
  const int dead = one_dead ? kDrones / 2 : -1;
  const Nanos start = w.clock.now();
  const Nanos measure_from = start + kWarmUp;
  const Nanos end = measure_from + kMeasured;
  // At the start and the end of the measured window: the firmwares' own setpoint counters
  // and what had been read from them, taken at the same instants.
  std::vector<std::uint64_t> counted_before(kDrones, 0);
  std::vector<std::size_t> read_before(kDrones, 0);
  Nanos window_start{0};
  std::uint64_t mock_exchanges_before = 0;
  auto dongle = w.backend.find("BENCH");
  Nanos next_watchdog = start;
  for (std::int64_t k = 0;; ++k) {
    const Nanos deadline = start + kTick * k;
    ground->run_until(deadline);
    w.medium.advance_to(deadline);
    w.collect();
    if (deadline == measure_from) {
      window_start = w.clock.now();
      for (int i = 0; i < kDrones; ++i) {
        counted_before[i] = w.drones[i]->snapshot().counters.setpoints;
        read_before[i] = w.accepted[static_cast<std::size_t>(i)].size();
      }
      mock_exchanges_before = dongle->counters().acked + dongle->counters().not_acked;
    }
    if (deadline >= end) break;
    // The station's tick at its deadline: the e-stop watchdog when due, then the setpoints.
    if (deadline >= next_watchdog) {
      next_watchdog = deadline + kWatchdogPeriod;
      ground->broadcast(encode_emergency_stop_watchdog(12), 2);
      ground->broadcast(encode_emergency_stop_watchdog(11), 2);
    }
    for (int i = 0; i < kDrones; ++i) ground->post_setpoint(i, setpoint_for(i, k), deadline);
    ground->after_tick();
  }
  const double seconds = to_seconds(w.clock.now() - window_start);

  const Nanos window_end = w.clock.now();
  DroneSideResult r;
  std::vector<double> ages_ms;
  std::vector<double> rates;
  std::vector<double> telemetry_rates;
  for (int i = 0; i < kDrones; ++i) {
    if (i == dead) continue;
    const auto& acc = w.accepted[static_cast<std::size_t>(i)];
    // Each firmware tick flies the setpoint accepted last before it.
    std::size_t next = 0;
    std::optional<std::int64_t> flying;
    for (Nanos tau = measure_from; tau < end; tau += kFirmwareTick) {
      while (next < acc.size() && acc[next].first < tau) flying = acc[next++].second;
      if (!flying) continue;
      ages_ms.push_back(1e3 * to_seconds(tau - (start + kTick * *flying)));
    }
    const std::size_t read = acc.size() - read_before[i];
    // New values only: a setpoint the drone takes a second time (sent again after a lost
    // ack, without safelink's duplicate filter) delivers nothing new.
    std::size_t fresh = 0;
    for (std::size_t j = read_before[i]; j < acc.size(); ++j) {
      if (j == 0 || acc[j].second != acc[j - 1].second) ++fresh;
    }
    rates.push_back(static_cast<double>(fresh) / seconds);
    std::set<std::uint32_t> samples;
    for (const auto& [t, stamp] : ground->telemetry[static_cast<std::size_t>(i)]) {
      if (t >= window_start && t < window_end) samples.insert(stamp);
    }
    telemetry_rates.push_back(static_cast<double>(samples.size()) / seconds);
    if (w.drones[i]->snapshot().counters.setpoints - counted_before[i] != read) {
      r.consistent = false;
    }
  }
  r.age_p50_ms = percentile(ages_ms, 0.50);
  r.age_p99_ms = percentile(ages_ms, 0.99);
  r.age_max_ms = ages_ms.empty() ? 0.0 : *std::max_element(ages_ms.begin(), ages_ms.end());
  r.rate_min = rates.empty() ? 0.0 : *std::min_element(rates.begin(), rates.end());
  r.rate_median = percentile(rates, 0.5);
  r.telemetry_min = telemetry_rates.empty()
                        ? 0.0
                        : *std::min_element(telemetry_rates.begin(), telemetry_rates.end());
  const auto c = dongle->counters();
  r.exchanges_s = static_cast<double>(c.acked + c.not_acked - mock_exchanges_before) / seconds;
  return r;
}

void report(benchmark::State& state, const DroneSideResult& r, const std::string& prefix = "") {
  state.counters[prefix + "age_p50_ms"] = r.age_p50_ms;
  state.counters[prefix + "age_p99_ms"] = r.age_p99_ms;
  state.counters[prefix + "age_max_ms"] = r.age_max_ms;
  state.counters[prefix + "rate_min"] = r.rate_min;
  state.counters[prefix + "rate_median"] = r.rate_median;
  if (prefix.empty()) {
    state.counters["telemetry_min"] = r.telemetry_min;
    state.counters["exchanges_s"] = r.exchanges_s;
  }
}

// Scenarios where flockd did not beat the baseline; main() fails if there are any (the
// counters stay in the report, which SkipWithError would drop).
std::set<std::string>& failures() {
  static std::set<std::string> f;  // once per scenario, whatever the repetitions
  return f;
}

void DroneSide(benchmark::State& state, Scheduler s) {
  const double loss = static_cast<double>(state.range(0)) / 100.0;
  const bool dead = state.range(1) != 0;
  DroneSideResult r;
  for (auto _ : state) {
    r = run_drone_side(s, loss, dead);
    // Not DoNotOptimize(double&): with Google Benchmark 1.7.1 and g++ 12 it garbles doubles.
    benchmark::ClobberMemory();
  }
  report(state, r);
  if (!r.consistent) {
    state.SkipWithError("the firmwares' setpoint counters disagree with the setpoints read");
    return;
  }
  if (s != Scheduler::flockd) return;
  // The baselines of the same scenario (deterministic: computed once per scenario).
  static std::map<std::tuple<Scheduler, std::int64_t, std::int64_t>, DroneSideResult> baseline;
  for (const auto& [base, prefix] :
       {std::pair{Scheduler::round_robin, std::string("rr_")},
        std::pair{Scheduler::round_robin_safelink, std::string("rr_safelink_")}}) {
    const auto key = std::make_tuple(base, state.range(0), state.range(1));
    if (!baseline.count(key)) baseline[key] = run_drone_side(base, loss, dead);
    const DroneSideResult& b = baseline[key];
    report(state, b, prefix);
    state.counters[prefix + "p99_ratio"] = b.age_p99_ms > 0 ? r.age_p99_ms / b.age_p99_ms : 0.0;
    state.counters[prefix + "rate_min_ratio"] = b.rate_min > 0 ? r.rate_min / b.rate_min : 0.0;
    const bool beats = r.age_p99_ms <= b.age_p99_ms && r.rate_min > b.rate_min;
    state.counters["beats_" + prefix.substr(0, prefix.size() - 1)] = beats ? 1.0 : 0.0;
    if (!beats) {
      char line[256];
      std::snprintf(line, sizeof line,
                    "loss %lld %%, %s: age p99 %.1f ms (%s %.1f), lowest rate %.1f/s (%.1f)",
                    static_cast<long long>(state.range(0)), dead ? "one drone dead" : "all alive",
                    r.age_p99_ms,
                    base == Scheduler::round_robin ? "round robin" : "round robin with safelink",
                    b.age_p99_ms, r.rate_min, b.rate_min);
      failures().insert(line);
    }
  }
}

void drone_side_args(benchmark::internal::Benchmark* b) {
  b->ArgNames({"loss_pct", "dead"});
  for (int loss : {0, 10, 30}) b->Args({loss, 0});
  b->Args({0, 1});
  b->Iterations(1)->Unit(benchmark::kMillisecond);
}
BENCHMARK_CAPTURE(DroneSide, round_robin, Scheduler::round_robin)->Apply(drone_side_args);
BENCHMARK_CAPTURE(DroneSide, round_robin_safelink, Scheduler::round_robin_safelink)
    ->Apply(drone_side_args);
BENCHMARK_CAPTURE(DroneSide, flockd, Scheduler::flockd)->Apply(drone_side_args);
// Not the daemon: flockd's scheduler and links without their latency probes (echo every
// 100 ms per link), to tell what the probes cost from what the scheduling does.
BENCHMARK_CAPTURE(DroneSide, flockd_no_echo, Scheduler::flockd_no_echo)->Apply(drone_side_args);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (failures().empty()) return 0;
  std::fprintf(stderr,
               "FAILED: flockd does not beat a round-robin baseline (p99 setpoint age "
               "not above, lowest delivered rate above):\n");
  for (const auto& f : failures()) std::fprintf(stderr, "FAILED:   %s\n", f.c_str());
  return 1;
}
