// The real Crazyflie firmware (CrazySim's cf2) behind flockd's physics. Needs the binary:
// FLOCKD_SITL_CF2 (scripts/sitl-firmware builds it; the test command sets it). Real time.

#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

#include "crtp/high_level_codec.hpp"
#include "crtp/mem_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "sim/sitl_codec.hpp"
#include "sim/sitl_firmware.hpp"
#include "sim_test_support.hpp"
#include "trajectory/trajectory_compiler.hpp"

using namespace flockd;
using namespace flockd::sim;
using namespace std::chrono_literals;

namespace {

std::string cf2_binary() {
  const char* p = std::getenv("FLOCKD_SITL_CF2");
  return p ? p : "";
}

SitlFirmwareConfig sitl_config() {
  SitlFirmwareConfig c;
  c.binary = cf2_binary();
  return c;
}

// The real firmware at `at`, calibrated and its filter settled; null (and a line saying so)
// without the binary.
std::unique_ptr<SitlFirmware> boot_firmware(const Eigen::Vector3d& at) {
  if (cf2_binary().empty()) {
    const char* why = std::getenv("FLOCKD_SITL_SKIP");
    MESSAGE(
        (why ? std::string(why)
             : std::string("FLOCKD_SITL_CF2 not set: skipped (scripts/sitl-firmware builds cf2)")));
    return nullptr;
  }
  auto fw = std::make_unique<SitlFirmware>(sitl_config(), SimDynamicsParams{}, at, 0.0);
  // It boots in a second or two; with ctest -j2 beside the SITL HIL line (five more cf2
  // processes on two cores) one boot took over 6 s: a generous bound, and why if it fails.
  const bool running = fw->wait_until_running(30s);
  const SitlStatus st = fw->status();
  REQUIRE_MESSAGE(running, "cf2 not running: " << to_string(st.state) << " " << st.error << " (pid "
                                               << st.pid << ")");
  std::this_thread::sleep_for(500ms);
  return fw;
}

void send(SitlFirmware& fw, const crtp::CrtpPacket& p) {
  fw.send(p.to_wire().span());
}

}  // namespace

TEST_CASE("sitl codec: the IMU packet's bytes, worked out by hand") {
  // 1 g on z: 2048 LSB = 0x0800; 0.5 g on x: 1024 = 0x0400; -1 g on y: -2048 = 0xF800.
  // Gyro 61.03515625 deg/s (1000 LSB = 0x03E8) on x, -0.06103515625 (-1 = 0xFFFF) on z.
  const auto d = sitl::encode_imu({0.5, -1.0, 1.0}, {61.03515625, 0.0, -0.06103515625});
  const std::array<std::uint8_t, 14> want{0x9C, 0x00, 0x00, 0x04, 0x00, 0xF8, 0x00,
                                          0x08, 0xE8, 0x03, 0x00, 0x00, 0xFF, 0xFF};
  CHECK(d == want);
  // Saturates instead of wrapping: 20 g is 40960 LSB, above int16.
  const auto s = sitl::encode_imu({20.0, -20.0, 0.0}, {0.0, 0.0, 0.0});
  CHECK(s[2] == 0xFF);
  CHECK(s[3] == 0x7F);
  CHECK(s[4] == 0x00);
  CHECK(s[5] == 0x80);
}

TEST_CASE("sitl codec: the motor packet and the bias reply") {
  const std::array<std::uint8_t, 9> motors{0x90, 0x10, 0x27, 0x00, 0x00, 0xFF, 0xFF, 0x01, 0x00};
  const auto m = sitl::classify_firmware_datagram(motors);
  CHECK(m.kind == sitl::FirmwareDatagram::Kind::motors);
  CHECK(m.pwm == std::array<std::uint16_t, 4>{10000, 0, 65535, 1});
  const std::array<std::uint8_t, 2> bias{0x90, 0x01};
  CHECK(sitl::classify_firmware_datagram(bias).kind == sitl::FirmwareDatagram::Kind::bias_found);
  const std::array<std::uint8_t, 3> log{0x52, 0x01, 0x02};
  CHECK(sitl::classify_firmware_datagram(log).kind == sitl::FirmwareDatagram::Kind::station);
  CHECK(sitl::classify_firmware_datagram({}).kind == sitl::FirmwareDatagram::Kind::invalid);
  // Standard atmosphere: 1013.25 mbar at sea level, 898.75 mbar at 1000 m (ISA table).
  CHECK(sitl::pressure_mbar_at(0.0) == doctest::Approx(1013.25));
  CHECK(sitl::pressure_mbar_at(1000.0) == doctest::Approx(898.75).epsilon(0.001));
}

TEST_CASE("sitl: a missing binary is the state failed, not a crash") {
  SitlFirmwareConfig c;
  c.binary = "/nonexistent/cf2";
  SitlFirmware fw(c, SimDynamicsParams{}, Eigen::Vector3d::Zero(), 0.0);
  const auto s = fw.status();
  CHECK(s.state == SitlState::failed);
  CHECK(s.error.find("/nonexistent/cf2") != std::string::npos);
  CHECK_FALSE(fw.wait_until_running(100ms));
}

namespace {

// A stand-in for cf2 that speaks only the handshake, then, by FAKE_CF2_MODE: "silent"
// (never calibrates: the watchdog's case), or "calibrate" (reports the gyro bias, sends
// one log packet for the station and one motor packet, then echoes link-port packets).
const char* const kFakeCf2 = R"(#!/usr/bin/env python3
import os, socket, sys, time
port = int(sys.argv[1])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.settimeout(0.05)
peer = ("127.0.0.1", port)
while True:
    s.sendto(b"\xf3", peer)
    try:
        d, _ = s.recvfrom(64)
        if d == b"\xf3":
            break
    except socket.timeout:
        pass
if os.environ.get("FAKE_CF2_MODE") == "calibrate":
    s.sendto(bytes([0x90, 0x01]), peer)
    s.sendto(bytes([0x52, 0x07, 0x08, 0x09]), peer)
    s.sendto(bytes([0x90, 0x10, 0x27, 0x20, 0x4E, 0x30, 0x75, 0x40, 0x9C]), peer)
    end = time.time() + 20
    while time.time() < end:
        try:
            d, _ = s.recvfrom(64)
        except socket.timeout:
            continue
        if d[0] >> 4 == 15:
            s.sendto(d, peer)
time.sleep(20)
)";

std::string write_fake_cf2() {
  const std::string path = std::string(FLOCKD_BINARY_DIR) + "/fake-cf2.py";
  std::FILE* f = std::fopen(path.c_str(), "w");
  REQUIRE(f != nullptr);
  std::fputs(kFakeCf2, f);
  std::fclose(f);
  ::chmod(path.c_str(), 0755);
  return path;
}

}  // namespace

TEST_CASE("sitl: an instance that never calibrates is restarted, then failed") {
  ::setenv("FAKE_CF2_MODE", "silent", 1);
  SitlFirmwareConfig c;
  c.binary = write_fake_cf2();
  c.calibration_timeout = 300ms;
  c.max_starts = 3;
  SitlFirmware fw(c, SimDynamicsParams{}, Eigen::Vector3d::Zero(), 0.0);
  CHECK_FALSE(fw.wait_until_running(8s));
  const auto s = fw.status();
  CHECK(s.state == SitlState::failed);
  CHECK(s.counters.starts == 3);
  CHECK(s.error.find("no gyro bias within 300 ms (3 starts)") != std::string::npos);
  CHECK(s.pid == -1);  // the last one was stopped
}

TEST_CASE(
    "sitl: the datagrams: motors into the body, the station's packets queued, "
    "others' ignored, the uplink passed on") {
  ::setenv("FAKE_CF2_MODE", "calibrate", 1);
  SitlFirmwareConfig c;
  c.binary = write_fake_cf2();
  SitlFirmware fw(c, SimDynamicsParams{}, Eigen::Vector3d::Zero(), 0.0);
  REQUIRE(fw.wait_until_running(8s));
  std::this_thread::sleep_for(100ms);
  // The motor packet: 10000, 20000, 30000, 40000.
  CHECK(fw.vehicle().motor_pwm == std::array<std::uint16_t, 4>{10000, 20000, 30000, 40000});
  auto log = fw.pop_downlink();
  REQUIRE(log.has_value());
  CHECK(log->size() == 4);
  CHECK((*log)[0] == 0x52);
  CHECK((*log)[3] == 0x09);

  // A stranger's datagrams to the port are counted and dropped.
  const int other = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  to.sin_port = htons(fw.status().port);
  const std::uint8_t spoof[] = {0x90, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
  for (int i = 0; i < 3; ++i) {
    ::sendto(other, spoof, sizeof spoof, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  }
  ::close(other);
  std::this_thread::sleep_for(100ms);
  CHECK(fw.status().counters.foreign_datagrams == 3);
  CHECK(fw.vehicle().motor_pwm == std::array<std::uint16_t, 4>{10000, 20000, 30000, 40000});

  // The station's packet reaches the firmware (the fake echoes it back as a reply).
  const std::uint8_t echo[] = {0xF0, 0x01, 0x02};
  fw.send(echo);
  std::optional<RadioBytes> back;
  for (int i = 0; i < 50 && !back; ++i) {
    std::this_thread::sleep_for(10ms);
    back = fw.pop_downlink();
  }
  REQUIRE(back.has_value());
  CHECK(back->size() == 3);
  CHECK((*back)[2] == 0x02);
  CHECK(fw.status().counters.uplink_sent == 1);
}

TEST_CASE("sitl: the firmware calibrates, takes off and lands on high-level commands") {
  auto booted = boot_firmware(Eigen::Vector3d(0.5, -0.25, 0.0));
  if (!booted) return;
  SitlFirmware& fw = *booted;
  crtp::HlTakeoff t;
  t.height_m = 0.5f;
  t.duration_s = 1.5f;
  send(fw, *crtp::encode_hl_takeoff(t));
  std::this_thread::sleep_for(3s);
  const auto up = fw.vehicle();
  MESSAGE("after take-off: ", up.position.transpose());
  CHECK(std::abs(up.position.z() - 0.5) < 0.1);
  CHECK(std::abs(up.position.x() - 0.5) < 0.05);
  CHECK(std::abs(up.position.y() + 0.25) < 0.05);
  crtp::HlLand l;
  l.height_m = 0.0f;
  l.duration_s = 1.5f;
  send(fw, *crtp::encode_hl_land(l));
  std::this_thread::sleep_for(3s);
  const auto down = fw.vehicle();
  MESSAGE("after landing: ", down.position.transpose());
  CHECK(down.position.z() < 0.05);
  const auto st = fw.status();
  CHECK(st.counters.foreign_datagrams == 0);
  CHECK(st.counters.motor_packets > 1000);
}

TEST_CASE("sitl: streamed position setpoints turn the airframe past 120 degrees of yaw") {
  // The PID (the firmware's default controller) on position setpoints, the yaw ramped at
  // 60 deg/s to 150 deg and held 1.5 s: the airframe follows. With the poses' quaternion fused
  // (pose_attitude) this firmware's estimate diverges there (SitlFirmwareConfig).
  auto booted = boot_firmware(Eigen::Vector3d(0.0, 0.0, 0.0));
  if (!booted) return;
  SitlFirmware& fw = *booted;
  const auto start = std::chrono::steady_clock::now();
  auto next = start;
  double min_z_after_climb = 10.0;
  for (int i = 0; i < 600; ++i) {
    const double t = std::chrono::duration<double>(next - start).count();
    crtp::PositionSetpoint sp;
    sp.position = {0.0f, 0.0f, 0.5f};
    sp.yaw_deg = static_cast<float>(std::clamp((t - 2.0) * 60.0, 0.0, 150.0));
    send(fw, *crtp::encode_position_setpoint(sp));
    next += 10ms;
    std::this_thread::sleep_until(next);
    if (t > 2.0) min_z_after_climb = std::min(min_z_after_climb, fw.vehicle().position.z());
  }
  const auto s = fw.vehicle();
  MESSAGE("after the ramp: yaw ", s.yaw, " rad, position ", s.position.transpose(),
          ", lowest after the climb ", min_z_after_climb, " m");
  // Positions only: the firmware's yaw comes from its gyro alone, integrated on its own
  // clock, which drifts from the physics' wall clock (3 to 6 degrees off alone, seen here).
  CHECK(std::abs(s.yaw - 150.0 * 3.14159265358979 / 180.0) < 0.2);
  CHECK(std::abs(s.position.z() - 0.5) < 0.075);
  CHECK(min_z_after_climb > 0.4);
  CHECK(std::hypot(s.position.x(), s.position.y()) < 0.1);
}

namespace {

// Streams a position setpoint at 100 Hz for `duration` on the wall clock.
void stream_position(SitlFirmware& fw, crtp::Vec3f at, std::chrono::milliseconds duration) {
  const auto end = std::chrono::steady_clock::now() + duration;
  auto next = std::chrono::steady_clock::now();
  while (next < end) {
    crtp::PositionSetpoint sp;
    sp.position = at;
    send(fw, *crtp::encode_position_setpoint(sp));
    next += 10ms;
    std::this_thread::sleep_until(next);
  }
}

bool motors_off(const SimVehicleState& s) {
  return std::all_of(s.motor_pwm.begin(), s.motor_pwm.end(),
                     [](std::uint16_t m) { return m == 0; });
}

}  // namespace

// The expectations of tests/sim/test_simulated_crazyflie.cpp's commander-priority cases
// (the modelled firmware), held against the real one.
TEST_CASE(
    "sitl: notify-setpoints-stop without a high-level command: the motors stop, it "
    "falls, and a take-off flies again") {
  auto booted = boot_firmware(Eigen::Vector3d::Zero());
  if (!booted) return;
  SitlFirmware& fw = *booted;
  stream_position(fw, {0.0f, 0.0f, 0.5f}, 3s);
  REQUIRE(fw.vehicle().position.z() > 0.4);
  send(fw, crtp::encode_notify_setpoints_stop());
  // The stopped planner's null setpoint at its next 100 Hz run, then the motor packet (1 ms):
  // within a few tens of ms the motors are off; it falls 0.5 m in sqrt(2 * 0.5 / g) = 0.32 s.
  std::this_thread::sleep_for(100ms);
  CHECK(motors_off(fw.vehicle()));
  std::this_thread::sleep_for(500ms);
  CHECK(fw.vehicle().on_ground);
  crtp::HlTakeoff t;
  t.height_m = 0.5f;
  t.duration_s = 1.0f;
  send(fw, *crtp::encode_hl_takeoff(t));
  std::this_thread::sleep_for(2s);
  CHECK(std::abs(fw.vehicle().position.z() - 0.5) < 0.1);
}

TEST_CASE("sitl: notify-setpoints-stop, then a high-level land takes over where it is") {
  auto booted = boot_firmware(Eigen::Vector3d::Zero());
  if (!booted) return;
  SitlFirmware& fw = *booted;
  stream_position(fw, {0.3f, 0.0f, 0.5f}, 3s);
  send(fw, crtp::encode_notify_setpoints_stop());
  crtp::HlLand l;
  l.height_m = 0.0f;
  l.use_current_yaw = true;
  l.duration_s = 2.0f;
  send(fw, *crtp::encode_hl_land(l));
  // The planner flies it down (no fall: a drop from 0.5 m hits the floor at 3.1 m/s) and it
  // lies on the floor where it was within 3 s. The stock PID follows the plan late (its
  // z integral, wound up by the take-off, holds it up for about a second) and then
  // catches up: 0.9 to 1.3 m/s at its fastest, measured.
  double fastest_descent = 0.0;
  double z_at_1s = 0.0;
  for (int i = 1; i <= 30; ++i) {
    std::this_thread::sleep_for(100ms);
    const auto s = fw.vehicle();
    fastest_descent = std::max(fastest_descent, -s.velocity.z());
    if (i == 10) z_at_1s = s.position.z();
  }
  const auto down = fw.vehicle();
  MESSAGE("land: z 1 s in ", z_at_1s, " m, fastest descent ", fastest_descent, " m/s, at 3 s ",
          down.position.transpose());
  CHECK(fastest_descent < 2.0);
  CHECK(down.position.z() < 0.05);
  CHECK(std::abs(down.position.x() - 0.3) < 0.1);
}

namespace {

// Sends `p` and waits (real time) for the firmware's reply on the same port and channel
// whose payload repeats the request's first `echo` bytes; one request at a time, as the
// firmware's receive queue holds five packets.
std::optional<crtp::CrtpPacket> request(SitlFirmware& fw, const crtp::CrtpPacket& p,
                                        std::size_t echo, std::chrono::milliseconds timeout = 1s) {
  send(fw, p);
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    while (auto d = fw.pop_downlink()) {
      auto r = crtp::decode_packet(d->span());
      if (!r || r->port() != p.port() || r->channel() != p.channel()) continue;
      const auto a = r->payload();
      const auto b = p.payload();
      if (a.size() >= echo &&
          std::equal(b.begin(), b.begin() + static_cast<long>(echo), a.begin())) {
        return *r;
      }
    }
    std::this_thread::sleep_for(2ms);
  }
  return std::nullopt;
}

// The same flight on the modelled firmware (simulated clock): take-off to 0.5 m, the
// trajectory uploaded into memory id 1 (the bare Crazyflie's, sim/memory_subsystem.hpp),
// defined, started; the worst distance to the reference over 5 s, sampled every 100 ms.
double modelled_worst(const std::vector<std::uint8_t>& bytes, std::uint8_t n_pieces,
                      const trajectory::ReferenceFunction& ref, Eigen::Vector3d* end) {
  test::World w;
  crtp::HlTakeoff t;
  t.height_m = 0.5f;
  t.duration_s = 1.5f;
  w.request(*crtp::encode_hl_takeoff(t), crtp::Port::setpoint_hl, crtp::kHighLevelChannel);
  w.fly_for(3s);
  for (std::size_t at = 0; at < bytes.size(); at += crtp::kMemMaxWrite) {
    const auto len = std::min(crtp::kMemMaxWrite, bytes.size() - at);
    w.request(crtp::encode_mem_write_request(
                  {1, static_cast<std::uint32_t>(at),
                   *crtp::SmallBytes<crtp::kMemMaxWrite>::from(std::span(bytes).subspan(at, len))})
                  .value(),
              crtp::Port::mem, crtp::kMemWriteChannel);
  }
  w.request(crtp::encode_hl_define_trajectory({1, crtp::TrajectoryType::poly4d, 0, n_pieces}),
            crtp::Port::setpoint_hl, crtp::kHighLevelChannel);
  crtp::HlStartTrajectory st;
  st.trajectory_id = 1;
  st.legacy_form = true;
  w.request(crtp::encode_hl_start_trajectory(st).value(), crtp::Port::setpoint_hl,
            crtp::kHighLevelChannel);
  const Nanos t0 = w.clock.now();
  double worst = 0.0;
  for (int i = 0; i < 50; ++i) {
    w.fly_for(100ms);
    const auto v = w.cf.snapshot().vehicle;
    worst = std::max(worst, (v.position - ref(to_seconds(w.clock.now() - t0)).position).norm());
  }
  *end = w.cf.snapshot().vehicle.position;
  return worst;
}

}  // namespace

TEST_CASE("sitl: a compiled poly4d trajectory uploaded through the memory port flies as planned") {
  auto booted = boot_firmware(Eigen::Vector3d::Zero());
  if (!booted) return;
  SitlFirmware& fw = *booted;
  // The trajectory memory, found by its type as flockd's upload finds it.
  const auto count = request(fw, crtp::encode_mem_count_request(), 1);
  REQUIRE(count);
  const auto n = crtp::decode_mem_count_reply(*count).value();
  std::optional<std::uint8_t> traj_id;
  for (std::uint8_t id = 0; id < n && !traj_id; ++id) {
    const auto info = request(fw, crtp::encode_mem_info_request(id), 2);
    REQUIRE(info);
    const auto r = crtp::decode_mem_info_reply(*info).value();
    REQUIRE(r.info);
    if (r.info->type == crtp::MemType::trajectory) {
      CHECK(r.info->size == 4096);
      traj_id = id;
    }
  }
  MESSAGE("the firmware has ", int(n), " memories; the trajectory memory is id ",
          traj_id ? int(*traj_id) : -1);
  REQUIRE(traj_id);

  // From the hover at (0, 0, 0.5): 1 m along x in 4 s, x = 0.5 (1 - cos(pi t / 4)).
  const trajectory::ReferenceFunction ref = [](double t) {
    constexpr double w = 3.14159265358979323846 / 4.0;
    trajectory::ReferencePoint p;
    t = std::clamp(t, 0.0, 4.0);
    p.position = {0.5 * (1.0 - std::cos(w * t)), 0.0, 0.5};
    p.velocity = {0.5 * w * std::sin(w * t), 0.0, 0.0};
    p.acceleration = {0.5 * w * w * std::cos(w * t), 0.0, 0.0};
    return p;
  };
  trajectory::CompileOptions o;
  o.format = trajectory::TrajectoryFormat::poly4d;
  const auto compiled = trajectory::compile_trajectory(ref, 0.0, 4.0, o);
  REQUIRE(compiled);
  const auto& bytes = compiled->bytes;
  for (std::size_t at = 0; at < bytes.size(); at += crtp::kMemMaxWrite) {
    const auto len = std::min(crtp::kMemMaxWrite, bytes.size() - at);
    const auto w = crtp::encode_mem_write_request(
        {*traj_id, static_cast<std::uint32_t>(at),
         *crtp::SmallBytes<crtp::kMemMaxWrite>::from(std::span(bytes).subspan(at, len))});
    const auto reply = request(fw, w.value(), 5);
    REQUIRE(reply);
    REQUIRE(crtp::decode_mem_write_reply(*reply).value().status == crtp::kMemStatusOk);
  }
  for (std::size_t at = 0; at < bytes.size(); at += crtp::kMemMaxRead) {
    const auto len = std::min(crtp::kMemMaxRead, bytes.size() - at);
    const auto reply =
        request(fw,
                crtp::encode_mem_read_request(
                    {*traj_id, static_cast<std::uint32_t>(at), static_cast<std::uint8_t>(len)})
                    .value(),
                5);
    REQUIRE(reply);
    const auto rd = crtp::decode_mem_read_reply(*reply).value();
    REQUIRE(rd.status == crtp::kMemStatusOk);
    CHECK(std::equal(rd.data.span().begin(), rd.data.span().end(),
                     bytes.begin() + static_cast<long>(at)));
  }

  crtp::HlTakeoff t;
  t.height_m = 0.5f;
  t.duration_s = 1.5f;
  send(fw, *crtp::encode_hl_takeoff(t));
  std::this_thread::sleep_for(3s);
  const auto define = request(
      fw,
      crtp::encode_hl_define_trajectory({1, crtp::TrajectoryType::poly4d, 0, compiled->n_pieces}),
      2);
  REQUIRE(define);
  CHECK(crtp::decode_hl_reply(*define).value().result == 0);
  // This firmware speaks protocol 7: start_trajectory_2 (13) is newer; the legacy form.
  crtp::HlStartTrajectory st;
  st.trajectory_id = 1;
  st.legacy_form = true;
  const auto start = std::chrono::steady_clock::now();
  const auto started = request(fw, crtp::encode_hl_start_trajectory(st).value(), 2);
  REQUIRE(started);
  CHECK(crtp::decode_hl_reply(*started).value().result == 0);
  double worst = 0.0;
  for (int i = 0; i < 50; ++i) {
    std::this_thread::sleep_for(100ms);
    const double tt =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const auto v = fw.vehicle();
    worst = std::max(worst, (v.position - ref(tt).position).norm());
  }
  const auto end = fw.vehicle();
  Eigen::Vector3d modelled_end;
  const double modelled = modelled_worst(bytes, compiled->n_pieces, ref, &modelled_end);
  MESSAGE("poly4d, ", int(compiled->n_pieces), " pieces: the real firmware flew it ", worst,
          " m off at worst, ended at ", end.position.transpose(), "; the modelled one ", modelled,
          " m, ended at ", modelled_end.transpose());
  CHECK(std::abs(end.position.x() - 1.0) < 0.1);
  CHECK(std::abs(end.position.z() - 0.5) < 0.1);
  CHECK(worst < 0.3);  // the stock PID lags a moving position (docs/controllers.md)
  CHECK(std::abs(modelled_end.x() - 1.0) < 0.1);
  // The tier's target: the model within 25 % of the firmware.
  CHECK(std::abs(modelled - worst) <= 0.25 * worst);
}
