// The real Crazyflie firmware (CrazySim's cf2) behind flockd's physics. Needs the binary:
// FLOCKD_SITL_CF2 (scripts/sitl-firmware builds it; the test command sets it). Real time.

#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>
#include <thread>

#include "crtp/high_level_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "sim/sitl_codec.hpp"
#include "sim/sitl_firmware.hpp"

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

TEST_CASE("sitl: the firmware calibrates, takes off and lands on high-level commands") {
  if (cf2_binary().empty()) {
    MESSAGE("FLOCKD_SITL_CF2 not set: skipped (scripts/sitl-firmware builds cf2)");
    return;
  }
  SitlFirmware fw(sitl_config(), SimDynamicsParams{}, Eigen::Vector3d(0.5, -0.25, 0.0), 0.0);
  REQUIRE(fw.wait_until_running(6s));
  std::this_thread::sleep_for(500ms);  // the Kalman filter settles on the poses
  crtp::HlTakeoff t;
  t.height_m = 0.5f;
  t.duration_s = 1.5f;
  send(fw, *crtp::encode_hl_takeoff(t));
  std::this_thread::sleep_for(3s);
  const auto up = fw.vehicle();
  MESSAGE("after take-off: ", up.position.transpose());
  CHECK(up.position.z() == doctest::Approx(0.5).epsilon(0.1));
  CHECK(up.position.x() == doctest::Approx(0.5).epsilon(0.1));
  CHECK(up.position.y() == doctest::Approx(-0.25).epsilon(0.2));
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
  // 30 deg/s to 150 deg and held: the airframe follows. With the poses' quaternion fused
  // (pose_attitude) this firmware's estimate diverges there (SitlFirmwareConfig).
  if (cf2_binary().empty()) {
    MESSAGE("FLOCKD_SITL_CF2 not set: skipped (scripts/sitl-firmware builds cf2)");
    return;
  }
  SitlFirmware fw(sitl_config(), SimDynamicsParams{}, Eigen::Vector3d(0.0, 0.0, 0.0), 0.0);
  REQUIRE(fw.wait_until_running(6s));
  std::this_thread::sleep_for(500ms);
  const auto start = std::chrono::steady_clock::now();
  auto next = start;
  double min_z_after_climb = 10.0;
  for (int i = 0; i < 900; ++i) {
    const double t = std::chrono::duration<double>(next - start).count();
    crtp::PositionSetpoint sp;
    sp.position = {0.0f, 0.0f, 0.5f};
    sp.yaw_deg = static_cast<float>(std::clamp((t - 2.0) * 30.0, 0.0, 150.0));
    send(fw, *crtp::encode_position_setpoint(sp));
    next += 10ms;
    std::this_thread::sleep_until(next);
    if (t > 2.0) min_z_after_climb = std::min(min_z_after_climb, fw.vehicle().position.z());
  }
  const auto s = fw.vehicle();
  MESSAGE("after the ramp: yaw ", s.yaw, " rad, position ", s.position.transpose(),
          ", lowest after the climb ", min_z_after_climb, " m");
  CHECK(s.yaw == doctest::Approx(150.0 * 3.14159265358979 / 180.0).epsilon(0.03));
  CHECK(s.position.z() == doctest::Approx(0.5).epsilon(0.15));
  CHECK(min_z_after_climb > 0.4);
  CHECK(std::hypot(s.position.x(), s.position.y()) < 0.1);
}
