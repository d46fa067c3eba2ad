#pragma once
// The datagrams between a software-in-the-loop Crazyflie firmware (CrazySim's cf2, run as
// a separate process) and the physics that drives it, byte by byte. Facts from the
// firmware's sitl-release branch (6a4d2d00): src/hal/src/socketlink.c (one CRTP packet per
// UDP datagram, header byte first; the 0xF3 handshake), src/hal/src/sensors_sitl.c (the
// sensor packets on CRTP port 9, CRTP_PORT_SETPOINT_SIM; SENSORS_G_PER_LSB_CFG 32/65536 g,
// SENSORS_DEG_PER_LSB_CFG 4000/65536 deg/s; the one-byte "gyro bias found" reply) and
// src/modules/src/power_distribution_sitl.c (the four motor PWMs, at most one packet a ms).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <string_view>

namespace flockd::sim::sitl {

// Both sides send this one byte until the other answers it (socketlinkInit); a ground
// station on CrazySim's relay sends 0xF4 to disconnect.
inline constexpr std::uint8_t kHandshake = 0xF3;
inline constexpr std::uint8_t kDisconnect = 0xF4;

// The port of the sensor and motor packets, and the header CrazySim's physics sends with
// (port 9, link bits 0b11, channel 0).
inline constexpr std::uint8_t kSimPort = 9;
inline constexpr std::uint8_t kSensorHeader = 0x9C;

inline constexpr double kAccGPerLsb = 32.0 / 65536.0;       // +-16 g over int16
inline constexpr double kGyroDegPerLsb = 4000.0 / 65536.0;  // +-2000 deg/s over int16

// sensors_sitl.c's switch on the first data byte.
enum class SensorKind : std::uint8_t { gyro_acc = 0, magnetometer = 1, barometer = 2 };
std::string_view to_string(SensorKind k);

inline constexpr std::size_t kImuDatagramSize = 14;   // header, kind, 6 x int16
inline constexpr std::size_t kBaroDatagramSize = 14;  // header, kind, 3 x float32

// The IMU as the firmware reads it: accelerometer (g) and gyro (deg/s) along the body
// axes, each rounded to its LSB and saturated at the int16 range.
std::array<std::uint8_t, kImuDatagramSize> encode_imu(const Eigen::Vector3d& acc_g,
                                                      const Eigen::Vector3d& gyro_deg_s);

// baro_t: pressure (mbar), temperature (deg C), altitude above sea level (m), float32 LE.
struct Barometer {
  float pressure_mbar = 1013.25f;
  float temperature_c = 25.0f;
  float altitude_m = 0.0f;
};
std::array<std::uint8_t, kBaroDatagramSize> encode_barometer(const Barometer& b);
// The standard atmosphere's pressure at an altitude (the LPS25H reads pressure; the
// firmware converts it back with the same formula).
double pressure_mbar_at(double altitude_m);

// What the firmware sent.
struct FirmwareDatagram {
  enum class Kind {
    motors,      // port 9, channel 0, 8 bytes: M1..M4 uint16 LE
    bias_found,  // port 9, one data byte: the gyro bias is found (calibrated)
    sim_other,   // another port 9 packet: not for the station, not understood
    station,     // any other CRTP packet: for the ground station
    invalid,     // empty, or longer than a CRTP packet (32 bytes)
  };
  Kind kind = Kind::invalid;
  std::array<std::uint16_t, 4> pwm{};
};
std::string_view to_string(FirmwareDatagram::Kind k);
FirmwareDatagram classify_firmware_datagram(std::span<const std::uint8_t> datagram);

}  // namespace flockd::sim::sitl
