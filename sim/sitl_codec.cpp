#include "sim/sitl_codec.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

namespace flockd::sim::sitl {

namespace {

void put_i16(std::uint8_t* out, double value_in_lsb) {
  const double r = std::isfinite(value_in_lsb) ? std::round(value_in_lsb) : 0.0;
  const auto v = static_cast<std::int16_t>(std::clamp(r, -32768.0, 32767.0));
  const auto u = static_cast<std::uint16_t>(v);
  out[0] = static_cast<std::uint8_t>(u & 0xFF);
  out[1] = static_cast<std::uint8_t>(u >> 8);
}

void put_f32(std::uint8_t* out, float f) {
  const auto u = std::bit_cast<std::uint32_t>(f);
  for (int i = 0; i < 4; ++i) out[i] = static_cast<std::uint8_t>(u >> (8 * i));
}

}  // namespace

std::string_view to_string(SensorKind k) {
  switch (k) {
    case SensorKind::gyro_acc:
      return "gyro_acc";
    case SensorKind::magnetometer:
      return "magnetometer";
    case SensorKind::barometer:
      return "barometer";
  }
  return "?";
}

std::array<std::uint8_t, kImuDatagramSize> encode_imu(const Eigen::Vector3d& acc_g,
                                                      const Eigen::Vector3d& gyro_deg_s) {
  std::array<std::uint8_t, kImuDatagramSize> d{};
  d[0] = kSensorHeader;
  d[1] = static_cast<std::uint8_t>(SensorKind::gyro_acc);
  // Axis3i16 accelerometer x, y, z then Axis3i16 gyro x, y, z.
  for (int i = 0; i < 3; ++i) put_i16(&d[2 + 2 * i], acc_g[i] / kAccGPerLsb);
  for (int i = 0; i < 3; ++i) put_i16(&d[8 + 2 * i], gyro_deg_s[i] / kGyroDegPerLsb);
  return d;
}

std::array<std::uint8_t, kBaroDatagramSize> encode_barometer(const Barometer& b) {
  std::array<std::uint8_t, kBaroDatagramSize> d{};
  d[0] = kSensorHeader;
  d[1] = static_cast<std::uint8_t>(SensorKind::barometer);
  put_f32(&d[2], b.pressure_mbar);
  put_f32(&d[6], b.temperature_c);
  put_f32(&d[10], b.altitude_m);
  return d;
}

double pressure_mbar_at(double altitude_m) {
  // ISA troposphere: p = p0 (1 - 2.25577e-5 h)^5.25588.
  return 1013.25 * std::pow(1.0 - 2.25577e-5 * altitude_m, 5.25588);
}

std::string_view to_string(FirmwareDatagram::Kind k) {
  using K = FirmwareDatagram::Kind;
  switch (k) {
    case K::motors:
      return "motors";
    case K::bias_found:
      return "bias_found";
    case K::sim_other:
      return "sim_other";
    case K::station:
      return "station";
    case K::invalid:
      return "invalid";
  }
  return "?";
}

FirmwareDatagram classify_firmware_datagram(std::span<const std::uint8_t> d) {
  FirmwareDatagram out;
  if (d.empty() || d.size() > 32) return out;
  const std::uint8_t port = static_cast<std::uint8_t>(d[0] >> 4);
  const std::uint8_t channel = static_cast<std::uint8_t>(d[0] & 0x03);
  if (port != kSimPort) {
    out.kind = FirmwareDatagram::Kind::station;
    return out;
  }
  if (channel == 0 && d.size() == 9) {
    out.kind = FirmwareDatagram::Kind::motors;
    for (std::size_t i = 0; i < 4; ++i) {
      out.pwm[i] = static_cast<std::uint16_t>(d[1 + 2 * i] | (d[2 + 2 * i] << 8));
    }
    return out;
  }
  out.kind = d.size() == 2 && d[1] != 0 ? FirmwareDatagram::Kind::bias_found
                                        : FirmwareDatagram::Kind::sim_other;
  return out;
}

}  // namespace flockd::sim::sitl
