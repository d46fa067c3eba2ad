// TrajectoryUpload on the real stack: simulated Crazyflies (their memory subsystem, as
// crtp_mem.c answers), mock Crazyradios, the RadioScheduler on a SimulatedClock. The test
// plays the daemon: every 10 ms it drains the link's results into the upload and ticks it.
// What is checked is the drone's memory afterwards, and what the air carried.

#include <doctest/doctest.h>

#include <functional>

#include "crtp/mem_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/trajectory_upload.hpp"
#include "test_helpers.hpp"
#include "test_link_support.hpp"
#include "trajectory/trajectory_compiler.hpp"

namespace flockd::crtp::test {
namespace {

constexpr std::uint64_t kCf1 = 0xE7E7E7E701;
constexpr std::uint64_t kCf2 = 0xE7E7E7E702;
constexpr std::uint64_t kCf3 = 0xE7E7E7E703;
constexpr std::uint64_t kCf4 = 0xE7E7E7E704;

std::vector<std::uint8_t> pattern(std::size_t n, std::uint8_t seed = 7) {
  std::vector<std::uint8_t> b(n);
  std::uint32_t x = seed;
  for (auto& v : b) {
    x = x * 1103515245u + 12345u;
    v = static_cast<std::uint8_t>(x >> 16);
  }
  return b;
}

struct Rig {
  SimSwarm s;
  RadioScheduler& radio = s.add_dongle(kCr2, "CR2A");
  std::function<void(Nanos)> each_tick;

  // Steps 10 ms at a time, feeding the upload, until it is done or failed or `limit`.
  bool run(TrajectoryUpload& up, const std::shared_ptr<CrazyflieLink>& link, Nanos limit) {
    const Nanos end = s.clock.now() + limit;
    while (s.clock.now() < end) {
      s.run_for(10ms);
      const Nanos now = s.clock.now();
      for (const auto& r : link->take_results()) up.on_result(r, now);
      up.tick(now);
      if (each_tick) each_tick(now);
      if (up.done() || up.failed()) return true;
    }
    return false;
  }
};

// The port-4 packet's header: port 4 in bits 7..4 (link bits and channel below).
bool on_port4(const std::vector<std::uint8_t>& b) {
  return !b.empty() && b[0] != 0xFF && (b[0] >> 4) == 4;
}

// Air the upload took on the dongle: the USB exchanges (the mock's timing model) that
// carried one of its packets up or one of its replies down.
double upload_air_s(const SimSwarm& s, std::string_view link) {
  double air = 0.0;
  for (const auto& r : s.records_of(link)) {
    if (on_port4(r.tx) || on_port4(r.rx)) air += r.dt;
  }
  return air;
}

// One drone, cf1, connected.
struct OneDrone : Rig {
  SimulatedCrazyflie& cf = s.add_drone("cf1", kCf1);
  std::shared_ptr<CrazyflieLink> link = s.add_link(radio, "cf1", kCf1);
  OneDrone() { s.connect(); }
};

bool memory_holds(const SimulatedCrazyflie& cf, std::uint32_t at,
                  const std::vector<std::uint8_t>& bytes) {
  const auto m = cf.trajectory_memory();
  return std::equal(bytes.begin(), bytes.end(), m.begin() + at);
}

}  // namespace

TEST_SUITE("trajectory upload") {
  TEST_CASE("1000 bytes at 96: located, written, read back; the drone's memory holds them") {
    OneDrone rig;
    auto& cf = rig.cf;
    auto& link = rig.link;
    TrajectoryUpload up(link, {});
    const auto bytes = pattern(1000);
    up.start(96, bytes, rig.s.clock.now());
    REQUIRE(rig.run(up, link, 5s));
    REQUIRE_MESSAGE(up.done(), up.error());
    CHECK(up.memory_id() == 1);  // the EEPROM is 0 (sim/memory_subsystem.hpp)
    CHECK(memory_holds(cf, 96, bytes));
    const auto& p = up.progress();
    CHECK(p.written_bytes == 1000);
    CHECK(p.verified_bytes == 1000);
    // count, info 0, info 1; 40 writes of 25; 42 reads of 24 (the last 16).
    CHECK(p.requests == 3 + 40 + 42);
    CHECK(p.attempts == p.requests);  // a clean link: one attempt each
    CHECK(p.rewritten_ranges == 0);
    CHECK(cf.snapshot().counters.trajectory_writes == 40);

    // A second upload skips locating.
    const auto more = pattern(50, 9);
    up.start(2000, more, rig.s.clock.now());
    REQUIRE(rig.run(up, link, 2s));
    REQUIRE(up.done());
    CHECK(up.progress().requests == 2 + 3);
    CHECK(memory_holds(cf, 2000, more));
  }

  TEST_CASE("past the memory's end: refused before anything is written") {
    OneDrone rig;
    auto& cf = rig.cf;
    auto& link = rig.link;
    TrajectoryUpload up(link, {});
    up.start(4000, pattern(100), rig.s.clock.now());
    REQUIRE(rig.run(up, link, 2s));
    CHECK(up.failed());
    CHECK(up.error() ==
          "the upload ends at byte 4100, past the 4096 bytes of the trajectory memory");
    CHECK(cf.snapshot().counters.trajectory_writes == 0);
  }

  TEST_CASE("30 % loss both ways: retried by the link, still exact") {
    OneDrone rig;
    auto& cf = rig.cf;
    auto& link = rig.link;
    cf.set_packet_loss(0.3, 0.3);
    TrajectoryUpload up(link, {});
    const auto bytes = pattern(500, 3);
    up.start(0, bytes, rig.s.clock.now());
    REQUIRE(rig.run(up, link, 20s));
    REQUIRE_MESSAGE(up.done(), up.error());
    CHECK(memory_holds(cf, 0, bytes));
  }

  TEST_CASE("a drone that stops answering: failed, saying what went unanswered") {
    OneDrone rig;
    auto& cf = rig.cf;
    auto& link = rig.link;
    TrajectoryUpload up(link, {});
    up.start(0, pattern(500), rig.s.clock.now());
    (void)rig.run(up, link, 100ms);
    REQUIRE(up.state() == UploadState::writing);
    cf.set_dead(true);
    REQUIRE(rig.run(up, link, 10s));
    CHECK(up.failed());
    CHECK(up.error().find("memory write at address") == 0);
  }

  TEST_CASE("bytes changed behind the upload's back read back different and are rewritten") {
    OneDrone rig;
    auto& cf = rig.cf;
    auto& link = rig.link;
    TrajectoryUpload up(link, {});
    const auto bytes = pattern(300, 5);
    bool spoiled = false;
    rig.each_tick = [&](Nanos) {
      // Once the first 100 bytes are written, someone else writes over bytes 0..3.
      if (!spoiled && up.progress().written_bytes >= 100) {
        spoiled = true;
        const Bytes junk = crtp::test::bytes({0xDE, 0xAD, 0xBE, 0xEF});
        link->request(
            encode_mem_write_request({1, 0, *SmallBytes<kMemMaxWrite>::from(junk)}).value(),
            ExpectedReply::on(Port::mem, kMemWriteChannel));
      }
    };
    up.start(0, bytes, rig.s.clock.now());
    REQUIRE(rig.run(up, link, 5s));
    REQUIRE_MESSAGE(up.done(), up.error());
    CHECK(spoiled);
    CHECK(up.progress().rewritten_ranges == 1);
    CHECK(memory_holds(cf, 0, bytes));
  }

  TEST_CASE("10 s of a 1 m circle at 1 m/s, compiled: uploaded in at most 20 ms of air") {
    OneDrone rig;
    auto& cf = rig.cf;
    auto& link = rig.link;
    const trajectory::ReferenceFunction circle = [](double t) {
      trajectory::ReferencePoint p;
      p.position = {std::cos(t), std::sin(t), 1.0};
      p.velocity = {-std::sin(t), std::cos(t), 0.0};
      p.acceleration = {-std::cos(t), -std::sin(t), 0.0};
      return p;
    };
    const auto compiled = trajectory::compile_trajectory(circle, 0.0, 10.0, {});
    REQUIRE(compiled);
    TrajectoryUpload up(link, {});
    up.start(0, compiled->bytes, rig.s.clock.now());
    REQUIRE(rig.run(up, link, 2s));
    REQUIRE_MESSAGE(up.done(), up.error());
    CHECK(memory_holds(cf, 0, compiled->bytes));
    const double air = upload_air_s(rig.s, "cf1");
    MESSAGE(compiled->bytes.size(), " bytes, ", up.progress().requests, " requests, ", air * 1000.0,
            " ms of air (locating included)");
    CHECK(air <= 0.020);
  }

  TEST_CASE("air bound: three drones streaming at 100 Hz keep their rate while a fourth uploads") {
    Rig rig;
    std::vector<std::shared_ptr<CrazyflieLink>> streaming;
    for (std::uint64_t a : {kCf1, kCf2, kCf3}) {
      rig.s.add_drone("cf" + std::to_string(a & 0xF), a);
      streaming.push_back(rig.s.add_link(rig.radio, "cf" + std::to_string(a & 0xF), a));
    }
    auto& cf4 = rig.s.add_drone("cf4", kCf4);
    auto link = rig.s.add_link(rig.radio, "cf4", kCf4);
    rig.s.connect();
    rig.each_tick = [&](Nanos now) {
      PositionSetpoint sp;
      sp.position = {0.0f, 0.0f, 0.5f};
      for (auto& l : streaming) l->post_setpoint(encode_position_setpoint(sp).value(), now);
    };
    TrajectoryUpload up(link, {});
    const auto bytes = pattern(4096, 11);  // the whole memory: 164 writes, 171 reads
    up.start(0, bytes, rig.s.clock.now());
    double worst = 1e9;
    const Nanos end = rig.s.clock.now() + 10s;
    // Measured each 100 ms over the last second's window, while the upload runs.
    while (!up.done() && !up.failed() && rig.s.clock.now() < end) {
      (void)rig.run(up, link, 100ms);
      if (rig.s.clock.now() - up.progress().started >= 1s) {
        for (auto& l : streaming) worst = std::min(worst, l->stats().window.setpoint_rate);
      }
    }
    REQUIRE_MESSAGE(up.done(), up.error());
    CHECK(memory_holds(cf4, 0, bytes));
    MESSAGE("upload of 4096 bytes: ", to_seconds(*up.progress().finished - up.progress().started),
            " s, ", up.progress().attempts, " attempts; slowest streaming drone ", worst,
            " setpoints/s");
    CHECK(worst >= 90.0);
  }
}

}  // namespace flockd::crtp::test
