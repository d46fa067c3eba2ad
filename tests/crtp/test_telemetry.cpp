// TelemetrySession on the real stack: simulated Crazyflies on a RadioMedium, mock
// Crazyradios, the RadioScheduler stepped on a SimulatedClock, CrazyflieLinks. The test
// plays the daemon: every 10 ms it drains each link's results and downlink into its
// session and ticks it.

#include <doctest/doctest.h>

#include <cmath>
#include <functional>
#include <stdexcept>

#include "crtp/param_log_codec.hpp"
#include "crtp/telemetry.hpp"
#include "test_helpers.hpp"
#include "test_link_support.hpp"

namespace flockd::crtp::test {
namespace {

constexpr std::uint64_t kCf1 = 0xE7E7E7E701;
constexpr std::uint64_t kCf2 = 0xE7E7E7E702;
constexpr std::uint64_t kCf3 = 0xE7E7E7E703;
constexpr std::size_t kSimLogVariables = 15;  // the simulated firmware's log TOC

SimulatedCrazyflie& add_drone(SimSwarm& s, std::string name, std::uint64_t address,
                              Eigen::Vector3d position = Eigen::Vector3d::Zero()) {
  SimulatedCrazyflieConfig c;
  c.name = std::move(name);
  c.address = address;
  c.channel = 80;
  c.seed = address;
  c.initial_position = position;
  return s.medium.add(c);
}

// The daemon's side: one session per link, fed every tick.
struct Station {
  explicit Station(SimSwarm& swarm) : s(swarm) {}

  SimSwarm& s;
  std::vector<std::pair<std::shared_ptr<CrazyflieLink>, TelemetrySession*>> drones;
  std::uint64_t other_results = 0;
  std::uint64_t other_downlink = 0;
  std::size_t max_link_requests = 0;     // requests waiting on any link, largest seen
  std::size_t max_session_requests = 0;  // requests a session tracks, largest seen
  std::function<void(Nanos)> each_tick;  // e.g. setpoints

  void add(std::shared_ptr<CrazyflieLink> link, TelemetrySession& session) {
    drones.emplace_back(std::move(link), &session);
  }

  void step(Nanos dt = 10ms) {
    s.run_for(dt);
    const Nanos now = s.clock.now();
    for (auto& [link, session] : drones) {
      for (const auto& r : link->take_results()) {
        if (!session->on_result(r, now)) ++other_results;
      }
      for (const auto& p : link->take_downlink()) {
        if (!session->on_downlink(p)) ++other_downlink;
      }
      session->tick(now);
      max_link_requests = std::max(max_link_requests, link->requests_pending());
      max_session_requests = std::max(max_session_requests, session->requests_in_flight());
    }
    if (each_tick) each_tick(now);
  }

  // Steps until `done` (checked after each step) or `limit` of simulated time has passed.
  bool run_until(const std::function<bool()>& done, Nanos limit) {
    const Nanos end = s.clock.now() + limit;
    while (s.clock.now() < end) {
      step();
      if (done()) return true;
    }
    return false;
  }
  void run_for(Nanos d) {
    run_until([] { return false; }, d);
  }
};

bool is_running(const TelemetrySession& t) {
  return t.state() == TelemetryState::running;
}

// Running, with a sample received after `t`.
bool sampled_after(const TelemetrySession& tel, Nanos t) {
  const auto l = tel.latest();
  return tel.state() == TelemetryState::running && l && l->received > t;
}

TEST_SUITE("telemetry") {
  TEST_CASE("telemetry: config checks, the firmware period, state names") {
    CHECK(validate(TelemetryConfig{}).empty());
    TelemetryConfig c;
    c.variables.clear();
    CHECK(validate(c) == "no log variables");
    c.variables = {"stateEstimate"};
    CHECK(validate(c) == "log variable \"stateEstimate\" is not group.name");
    c.variables = {"stateEstimate.x", "stateEstimate.x"};
    CHECK(validate(c) == "log variable stateEstimate.x is listed twice");
    c.variables = std::vector<std::string>(27, "a.b");
    CHECK(validate(c).find("27 log variables") == 0);
    c = TelemetryConfig{};
    c.period = Nanos(0);
    CHECK(validate(c) == "log period must be positive");
    c = TelemetryConfig{};
    c.toc_window = 0;
    CHECK(validate(c) == "toc_window must be at least 1");

    CHECK(log_period_10ms(1ms) == 1);
    CHECK(log_period_10ms(10ms) == 1);
    CHECK(log_period_10ms(14ms) == 1);
    CHECK(log_period_10ms(15ms) == 2);
    CHECK(log_period_10ms(20ms) == 2);
    CHECK(log_period_10ms(25ms) == 3);
    CHECK(log_period_10ms(1s) == 100);
    CHECK(log_period_10ms(2550ms) == 255);
    CHECK(log_period_10ms(std::chrono::hours(1)) == 255);
    CHECK(log_period_10ms(Nanos::max()) == 255);

    CHECK(to_string(TelemetryState::idle) == "idle");
    CHECK(to_string(TelemetryState::reading_toc) == "reading_toc");
    CHECK(to_string(TelemetryState::creating_block) == "creating_block");
    CHECK(to_string(TelemetryState::starting) == "starting");
    CHECK(to_string(TelemetryState::running) == "running");
    CHECK(to_string(TelemetryState::failed) == "failed");

    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    auto link = s.add_link(radio, "cf1", kCf1);
    TocCache cache;
    TelemetryConfig bad;
    bad.variables = {"x"};
    CHECK_THROWS_AS(TelemetrySession(link, bad, cache), std::invalid_argument);
    CHECK_THROWS_AS(TelemetrySession(nullptr, TelemetryConfig{}, cache), std::invalid_argument);
    TelemetrySession idle(link, TelemetryConfig{}, cache);
    CHECK(idle.state() == TelemetryState::idle);
    CHECK(!idle.latest());
    CHECK(!idle.toc_crc());
    idle.tick(s.clock.now());  // not started: nothing happens
    CHECK(idle.requests_in_flight() == 0);
    CHECK(link->requests_pending() == 0);
  }

  TEST_CASE("telemetry: running at the configured rate with the drone's own position") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    const Eigen::Vector3d home(1.0, -2.0, 0.0);
    auto& cf = add_drone(s, "cf1", kCf1, home);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetrySession tel(link, TelemetryConfig{}, cache);
    Station st(s);
    st.add(link, tel);
    std::vector<TelemetryState> seen{tel.state()};
    tel.start(s.clock.now());
    REQUIRE(st.run_until(
        [&] {
          if (seen.back() != tel.state()) seen.push_back(tel.state());
          return is_running(tel);
        },
        2s));
    CHECK(seen == std::vector<TelemetryState>{TelemetryState::idle, TelemetryState::reading_toc,
                                              TelemetryState::creating_block,
                                              TelemetryState::starting, TelemetryState::running});
    CHECK(s.clock.now() < 500ms);  // a few round trips
    REQUIRE(tel.toc_crc().has_value());
    CHECK(cf.snapshot().log_blocks_running == 1);

    // 50 Hz (20 ms) for 2 s.
    const auto before = tel.stats().samples;
    st.run_for(2s);
    const auto n = tel.stats().samples - before;
    CHECK(n >= 95);
    CHECK(n <= 105);

    const auto sample = tel.latest();
    REQUIRE(sample.has_value());
    const auto snap = cf.snapshot();
    CHECK(s.clock.now() - sample->received <= 40ms);
    // Firmware time: ms since boot, at most a period and the radio behind.
    const auto uptime_ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(snap.uptime).count();
    CHECK(static_cast<std::int64_t>(sample->drone_ms) <= uptime_ms);
    CHECK(static_cast<std::int64_t>(sample->drone_ms) >= uptime_ms - 40);
    // On the floor where it was put, within the estimate's noise (2 mm).
    CHECK((sample->position - home).norm() < 0.01);
    CHECK((sample->position - snap.vehicle.position).norm() < 0.01);
    CHECK(std::abs(sample->position.z()) < 0.01);
    // The filter's velocity, which wanders with the accelerometer's noise between the
    // position measurements: millimetres per second.
    CHECK(sample->velocity.norm() < 0.03);
    REQUIRE(sample->values.size() == 6);
    CHECK(sample->values[0] == sample->position.x());
    CHECK(sample->values[5] == sample->velocity.z());

    const auto stats = tel.stats();
    CHECK(stats.malformed == 0);
    CHECK(stats.restarts == 0);
    CHECK(stats.failures == 0);
    CHECK(stats.retries == 0);
    CHECK(stats.starts == 1);
    // The six stateEstimate variables are ids 0..5: fetched, plus at most the window.
    CHECK(stats.toc_items_fetched >= 6);
    CHECK(stats.toc_items_fetched <= 6 + TelemetryConfig{}.toc_window);
    CHECK(tel.last_error().empty());
    CHECK(st.other_results == 0);
    CHECK(st.max_session_requests <= 1 + TelemetryConfig{}.toc_window);

    // What went on air: reset, create v2 with the six (float, id) entries, start in 10 ms.
    std::vector<LogControlRequest> control;
    for (const auto& p : cf.received()) {
      auto pk = decode_packet(p.bytes.span());
      if (!pk || pk->port() != Port::log || pk->channel() != kLogControlChannel) continue;
      auto req = decode_log_control_request(*pk);
      REQUIRE(req.has_value());
      control.push_back(*req);
    }
    REQUIRE(control.size() == 3);
    CHECK(control[0].command == LogControlCommand::reset);
    CHECK(control[1].command == LogControlCommand::create_block);
    CHECK(control[1].block_id == 1);
    REQUIRE(control[1].entries.size() == 6);
    for (std::uint16_t i = 0; i < 6; ++i) {
      CHECK(control[1].entries[i].var_id == i);
      CHECK(control[1].entries[i].fetch_as == LogType::float32);
    }
    CHECK(control[2].command == LogControlCommand::start_block);
    CHECK(control[2].period_ms == 20);
  }

  TEST_CASE("telemetry: hovering, the samples follow the flight") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    const Eigen::Vector3d home(0.5, 0.5, 0.0);
    auto& cf = add_drone(s, "cf1", kCf1, home);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetryConfig cfg;
    cfg.period = 25ms;  // rounded: 30 ms
    TelemetrySession tel(link, cfg, cache);
    Station st(s);
    st.add(link, tel);
    st.each_tick = [&](Nanos now) {
      PositionSetpoint sp;
      sp.position = {0.5f, 0.5f, 0.6f};
      link->post_setpoint(encode_position_setpoint(sp).value(), now);
    };
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(tel); }, 2s));
    const auto before = tel.stats().samples;
    st.run_for(3s);
    const auto n = tel.stats().samples - before;
    CHECK(n >= 95);  // 3 s at 30 ms
    CHECK(n <= 105);
    const auto sample = tel.latest();
    REQUIRE(sample.has_value());
    const auto snap = cf.snapshot();
    CHECK(snap.supervisor_state == SupervisorState::flying);
    CHECK(std::abs(snap.vehicle.position.z() - 0.6) < 0.05);
    // Up to a period and the radio old, while hovering.
    CHECK((sample->position - snap.vehicle.position).norm() < 0.03);
    CHECK((sample->velocity - snap.vehicle.velocity).norm() < 0.1);
  }

  TEST_CASE("telemetry: log types decoded field by field") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    add_drone(s, "cf1", kCf1);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetryConfig cfg;
    cfg.variables = {"pm.vbat", "pm.state", "supervisor.info", "radio.rssi", "radio.isConnected"};
    TelemetrySession tel(link, cfg, cache);
    Station st(s);
    st.add(link, tel);
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(tel) && tel.stats().samples > 3; }, 3s));
    const auto sample = tel.latest();
    REQUIRE(sample.has_value());
    REQUIRE(sample->values.size() == 5);
    CHECK(sample->values[0] == doctest::Approx(4.15).epsilon(0.01));  // float
    CHECK(sample->values[1] == 0.0);                                  // int8: battery
    CHECK(sample->values[3] == 40.0);                                 // uint8: -rssi
    CHECK(sample->values[4] == 1.0);                                  // uint8: connected
    CHECK(std::isnan(sample->position.x()));                          // not among the variables
    CHECK(std::isnan(sample->velocity.z()));
    // The whole TOC up to radio.isConnected (id 11) was needed.
    CHECK(tel.stats().toc_items_fetched >= 12);
  }

  TEST_CASE("telemetry: more than 9 variables: create, then append") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    const Eigen::Vector3d home(-1.0, 2.0, 0.0);
    auto& cf = add_drone(s, "cf1", kCf1, home);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetryConfig cfg;
    // 1 + 1 + 2 + 2 + 1 + 2 + 4 x 4 = 25 bytes in 10 entries.
    cfg.variables = {"radio.rssi",      "radio.isConnected", "radio.numRxBc",   "radio.numRxUc",
                     "pm.state",        "supervisor.info",   "stateEstimate.x", "stateEstimate.y",
                     "stateEstimate.z", "stateEstimate.vx"};
    TelemetrySession tel(link, cfg, cache);
    Station st(s);
    st.add(link, tel);
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(tel) && tel.stats().samples > 0; }, 3s));
    const auto sample = tel.latest();
    REQUIRE(sample.has_value());
    CHECK(sample->values[0] == 40.0);
    CHECK((sample->position - home).norm() < 0.01);
    CHECK(std::isnan(sample->velocity.y()));
    int creates = 0, appends = 0;
    for (const auto& p : cf.received()) {
      auto pk = decode_packet(p.bytes.span());
      if (!pk || pk->port() != Port::log || pk->channel() != kLogControlChannel) continue;
      auto req = decode_log_control_request(*pk);
      REQUIRE(req.has_value());
      if (req->command == LogControlCommand::create_block) {
        ++creates;
        CHECK(req->entries.size() == 9);
      }
      if (req->command == LogControlCommand::append_block) {
        ++appends;
        CHECK(req->entries.size() == 1);
      }
    }
    CHECK(creates == 1);
    CHECK(appends == 1);
  }

  TEST_CASE("telemetry: the TOC cache spares a second drone with the same firmware") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    add_drone(s, "cf1", kCf1);
    add_drone(s, "cf2", kCf2, Eigen::Vector3d(1.0, 0.0, 0.0));
    auto l1 = s.add_link(radio, "cf1", kCf1);
    auto l2 = s.add_link(radio, "cf2", kCf2);
    s.connect();

    TocCache cache;
    TelemetrySession t1(l1, TelemetryConfig{}, cache);
    TelemetrySession t2(l2, TelemetryConfig{}, cache);
    Station st(s);
    st.add(l1, t1);
    st.add(l2, t2);
    t1.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(t1); }, 2s));
    CHECK(t1.stats().toc_items_fetched >= 6);
    REQUIRE(t1.toc_crc().has_value());
    CHECK(cache.size() == 1);
    CHECK(cache.known_items(*t1.toc_crc()) == t1.stats().toc_items_fetched);
    CHECK(!cache.complete(*t1.toc_crc()));  // fetched only until the names were found
    const auto x = cache.find(*t1.toc_crc(), "stateEstimate.x");
    REQUIRE(x.has_value());
    CHECK(x->id == 0);
    CHECK(x->group == "stateEstimate");
    CHECK(!cache.find(*t1.toc_crc(), "pm.vbat"));

    t2.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(t2) && t2.stats().samples > 0; }, 2s));
    CHECK(t2.stats().toc_items_fetched == 0);
    CHECK(t2.toc_crc() == t1.toc_crc());
    CHECK(t2.latest()->position.x() == doctest::Approx(1.0).epsilon(0.01).scale(0));
    CHECK(st.other_results == 0);
  }

  TEST_CASE("telemetry: drones started together fetch each TOC item once") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    const std::vector<std::uint64_t> addresses{kCf1, kCf2, kCf3};
    std::vector<std::shared_ptr<CrazyflieLink>> links;
    for (std::size_t i = 0; i < addresses.size(); ++i) {
      add_drone(s, "cf" + std::to_string(i + 1), addresses[i]);
      links.push_back(s.add_link(radio, "cf" + std::to_string(i + 1), addresses[i]));
    }
    s.connect();

    TocCache cache;
    TelemetryConfig cfg;
    cfg.variables = {"stateEstimate.x", "pm.vbat"};  // ids 0 and 7
    std::vector<std::unique_ptr<TelemetrySession>> sessions;
    Station st(s);
    for (auto& l : links) {
      sessions.push_back(std::make_unique<TelemetrySession>(l, cfg, cache));
      st.add(l, *sessions.back());
    }
    for (auto& t : sessions) t->start(s.clock.now());
    REQUIRE(st.run_until(
        [&] {
          return std::all_of(sessions.begin(), sessions.end(),
                             [](const auto& t) { return is_running(*t); });
        },
        3s));
    std::uint64_t fetched = 0;
    for (auto& t : sessions) fetched += t->stats().toc_items_fetched;
    REQUIRE(sessions[0]->toc_crc().has_value());
    CHECK(fetched == cache.known_items(*sessions[0]->toc_crc()));  // no id asked twice
    CHECK(fetched >= 8);
    CHECK(fetched < 3 * 8);
  }

  TEST_CASE("telemetry: a variable the drone lacks: failed, naming it") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    add_drone(s, "cf1", kCf1);
    add_drone(s, "cf2", kCf2);
    auto l1 = s.add_link(radio, "cf1", kCf1);
    auto l2 = s.add_link(radio, "cf2", kCf2);
    s.connect();

    TocCache cache;
    TelemetryConfig cfg;
    cfg.variables = {"stateEstimate.x", "stateEstimate.qw"};
    TelemetrySession t1(l1, cfg, cache);
    TelemetrySession t2(l2, cfg, cache);
    Station st(s);
    st.add(l1, t1);
    st.add(l2, t2);
    t1.start(s.clock.now());
    REQUIRE(st.run_until([&] { return t1.state() == TelemetryState::failed; }, 3s));
    CHECK(t1.last_error().find("no log variable stateEstimate.qw") != std::string::npos);
    CHECK(t1.last_error().find("stateEstimate.x") == std::string::npos);
    CHECK(t1.stats().toc_items_fetched == kSimLogVariables);  // all of it, to be sure
    REQUIRE(t1.toc_crc().has_value());
    CHECK(cache.complete(*t1.toc_crc()));
    REQUIRE(t1.next_retry().has_value());
    CHECK(*t1.next_retry() - s.clock.now() > 9s);  // slowly

    // The same firmware on another drone: failed at once, from the cache.
    t2.start(s.clock.now());
    REQUIRE(st.run_until([&] { return t2.state() == TelemetryState::failed; }, 1s));
    CHECK(t2.stats().toc_items_fetched == 0);
    CHECK(t2.last_error() == t1.last_error());

    // It keeps retrying, slowly, and never runs.
    const Nanos t0 = s.clock.now();
    bool ran = false;
    st.run_until(
        [&] {
          ran = ran || is_running(t1);
          return false;
        },
        25s);
    CHECK(!ran);
    CHECK(t1.state() == TelemetryState::failed);
    CHECK(t1.stats().retries == 2);   // every 10 s
    CHECK(t1.stats().failures == 3);  // the first and one per retry
    CHECK(s.clock.now() - t0 >= 25s);
    CHECK(l1->requests_pending() == 0);
  }

  TEST_CASE("telemetry: variables that do not fit one block: failed") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    add_drone(s, "cf1", kCf1);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();
    TocCache cache;
    TelemetryConfig cfg;
    cfg.variables.push_back("stateEstimate.yaw");  // 7 floats
    TelemetrySession tel(link, cfg, cache);
    Station st(s);
    st.add(link, tel);
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return tel.state() == TelemetryState::failed; }, 3s));
    CHECK(tel.last_error() == "the log variables take 28 bytes, a log block holds at most 26");
  }

  TEST_CASE("telemetry: a rebooted drone: samples stop, the session starts over by itself") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    const Eigen::Vector3d home(0.3, 0.4, 0.0);
    auto& cf = add_drone(s, "cf1", kCf1, home);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetrySession tel(link, TelemetryConfig{}, cache);
    Station st(s);
    st.add(link, tel);
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(tel); }, 2s));
    st.run_for(500ms);
    const auto fetched = tel.stats().toc_items_fetched;

    const Nanos t_reboot = s.clock.now();
    cf.reboot();  // silent for 1.5 s, then a fresh firmware without log blocks
    bool left_running = false;
    REQUIRE(st.run_until(
        [&] {
          left_running = left_running || !is_running(tel);
          return left_running && sampled_after(tel, t_reboot + 1500ms);
        },
        6s));
    const auto stats = tel.stats();
    CHECK(stats.restarts == 1);
    CHECK(stats.starts == 1);                   // nobody called start() again
    CHECK(stats.toc_items_fetched == fetched);  // the TOC came from the cache
    CHECK(tel.last_error().find("no log data for") == 0);
    const auto snap = cf.snapshot();
    CHECK(snap.boots == 2);
    CHECK(snap.log_blocks_running == 1);
    // A fresh estimator starts at the origin: the sample says what the drone estimates.
    CHECK((tel.latest()->position - snap.estimate).norm() < 0.01);
    // Back at the rate.
    const auto before = tel.stats().samples;
    st.run_for(1s);
    CHECK(tel.stats().samples - before >= 45);
    CHECK(st.other_results == 0);
  }

  TEST_CASE("telemetry: the owner starts again when the link is back from LOST") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    auto& cf = add_drone(s, "cf1", kCf1);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetryConfig cfg;
    cfg.sample_timeout = 5s;  // so that the owner's start() comes first
    TelemetrySession tel(link, cfg, cache);
    Station st(s);
    st.add(link, tel);
    int restarts_by_owner = 0;
    st.each_tick = [&](Nanos now) {
      for (const auto& e : radio.take_link_events()) {
        if (e.from == LinkHealth::lost && e.to == LinkHealth::ok) {
          tel.start(now);
          ++restarts_by_owner;
        }
      }
    };
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(tel); }, 2s));
    const Nanos t_reboot = s.clock.now();
    cf.reboot();
    REQUIRE(st.run_until([&] { return sampled_after(tel, t_reboot + 1500ms); }, 4s));
    CHECK(restarts_by_owner == 1);
    CHECK(tel.stats().starts == 2);
    CHECK(tel.stats().restarts == 0);
    CHECK(s.clock.now() - t_reboot < 2500ms);
  }

  TEST_CASE("telemetry: a dead drone blocks nothing and is retried, slowly") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    add_drone(s, "cf1", kCf1);
    auto& dead = add_drone(s, "cf2", kCf2);
    auto l1 = s.add_link(radio, "cf1", kCf1);
    auto l2 = s.add_link(radio, "cf2", kCf2);
    s.connect();
    dead.set_dead(true);

    TocCache cache;
    TelemetrySession t1(l1, TelemetryConfig{}, cache);
    TelemetrySession t2(l2, TelemetryConfig{}, cache);
    Station st(s);
    st.add(l1, t1);
    st.add(l2, t2);
    t1.start(s.clock.now());
    t2.start(s.clock.now());

    std::vector<TelemetryState> seen{t2.state()};
    const auto watch = [&] {
      if (seen.back() != t2.state()) seen.push_back(t2.state());
      return false;
    };
    // Three fast retries (1 s of request attempts, 1 s pause each), then failed.
    REQUIRE(st.run_until(
        [&] {
          watch();
          return t2.state() == TelemetryState::failed;
        },
        9s));
    CHECK(t2.stats().failures == 4);
    CHECK(t2.stats().retries == 3);
    CHECK(t2.last_error().find("log TOC info: no reply in 1.0") == 0);
    CHECK(std::count(seen.begin(), seen.end(), TelemetryState::reading_toc) == 4);
    CHECK(std::count(seen.begin(), seen.end(), TelemetryState::running) == 0);
    CHECK(is_running(t1));

    // Meanwhile and after: the live drone at its rate; bounded requests everywhere.
    const auto before = t1.stats().samples;
    st.run_until(watch, 20s);
    CHECK(t1.stats().samples - before >= 950);  // 50 Hz for 20 s
    CHECK(t1.stats().failures == 0);
    CHECK(t2.state() == TelemetryState::failed);
    CHECK(t2.stats().retries == 4);  // one slow retry (10 s apart, each failing after 1 s)
    CHECK(t2.stats().failures == 5);
    CHECK(st.max_link_requests <= 1 + TelemetryConfig{}.toc_window);
    CHECK(st.max_session_requests <= 1 + TelemetryConfig{}.toc_window);
    CHECK(!t2.latest());
    CHECK(st.other_results == 0);

    // Alive again: running at the next slow retry.
    dead.set_dead(false);
    REQUIRE(st.run_until([&] { return is_running(t2) && t2.stats().samples > 0; }, 12s));
    CHECK(t2.stats().toc_items_fetched == 0);  // t1 had cached it
  }

  TEST_CASE("telemetry: malformed log data is counted, not taken") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    add_drone(s, "cf1", kCf1);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetrySession tel(link, TelemetryConfig{}, cache);
    // Not started: log data of its block is the session's, but ignored.
    const auto data = [](std::vector<std::uint8_t> payload) {
      return DownlinkPacket{1s, CrtpPacket::make(Port::log, kLogDataChannel, payload).value()};
    };
    std::vector<std::uint8_t> zeros(28, 0);
    zeros[0] = 1;
    CHECK(tel.on_downlink(data(zeros)));
    CHECK(tel.stats().ignored == 1);
    CHECK(!tel.latest());

    Station st(s);
    st.add(link, tel);
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(tel) && tel.stats().samples > 0; }, 2s));
    const auto good = *tel.latest();

    // Block 1 with every payload length but the right one (4 + 6 x 4 = 28 bytes).
    std::uint64_t injected = 0;
    std::uint8_t fill = 0x5A;
    for (std::size_t n = 1; n <= kMaxPayload; ++n) {
      if (n == 28) continue;
      std::vector<std::uint8_t> payload(n, fill++);
      payload[0] = 1;
      CHECK(tel.on_downlink(data(payload)));
      ++injected;
    }
    CHECK(tel.stats().malformed == injected);
    CHECK(tel.latest()->received == good.received);
    CHECK(tel.latest()->position == good.position);

    // Not the session's: other blocks, other channels, other ports, empty log data.
    CHECK(!tel.on_downlink(data({2, 0, 0, 0})));
    CHECK(!tel.on_downlink(data({})));
    CHECK(!tel.on_downlink(DownlinkPacket{
        1s, CrtpPacket::make(Port::log, kLogControlChannel, bytes({1, 0, 0})).value()}));
    CHECK(!tel.on_downlink(
        DownlinkPacket{1s, CrtpPacket::make(Port::console, 0, bytes({1})).value()}));
    CHECK(tel.stats().malformed == injected);

    // A right-sized packet of garbage decodes (floats, maybe NaN): taken as a sample.
    std::vector<std::uint8_t> right(28, 0xFF);
    right[0] = 1;
    CHECK(tel.on_downlink(data(right)));
    CHECK(tel.latest()->drone_ms == 0xFFFFFF);

    // The real stream goes on.
    const auto before = tel.stats().samples;
    st.run_for(1s);
    CHECK(tel.stats().samples - before >= 45);
    CHECK(is_running(tel));
    CHECK(tel.stats().malformed == injected);
  }

  TEST_CASE("telemetry: stop deletes the block; results never handed over are given up") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "CR2A");
    auto& cf = add_drone(s, "cf1", kCf1);
    auto link = s.add_link(radio, "cf1", kCf1);
    s.connect();

    TocCache cache;
    TelemetrySession tel(link, TelemetryConfig{}, cache);
    Station st(s);
    st.add(link, tel);
    tel.start(s.clock.now());
    REQUIRE(st.run_until([&] { return is_running(tel); }, 2s));
    tel.stop();
    CHECK(tel.state() == TelemetryState::idle);
    CHECK(!tel.active());
    CHECK(tel.requests_in_flight() == 1);  // the delete
    st.run_for(200ms);
    CHECK(cf.snapshot().log_blocks_running == 0);
    CHECK(tel.requests_in_flight() == 0);
    CHECK(st.other_results == 0);  // the delete's result was the session's
    const auto samples = tel.stats().samples;
    st.run_for(500ms);
    CHECK(tel.stats().samples == samples);
    CHECK(tel.state() == TelemetryState::idle);

    // An owner that drops the results: the session does not wait for them forever.
    tel.start(s.clock.now());
    const Nanos t0 = s.clock.now();
    for (int i = 0; i < 300 && tel.state() == TelemetryState::reading_toc; ++i) {
      s.run_for(10ms);
      link->take_results();  // lost
      for (const auto& p : link->take_downlink()) tel.on_downlink(p);
      tel.tick(s.clock.now());
    }
    CHECK(tel.state() == TelemetryState::idle);
    CHECK(tel.last_error() == "log TOC info: no result from the link");
    CHECK(s.clock.now() - t0 <= 2300ms);  // 200 ms x (5 + 1) + 1 s
    CHECK(tel.requests_in_flight() == 0);
    REQUIRE(tel.next_retry().has_value());
    // Fed again, it recovers at the retry.
    REQUIRE(st.run_until([&] { return is_running(tel); }, 3s));
  }
}

}  // namespace
}  // namespace flockd::crtp::test
