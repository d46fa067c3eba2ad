#pragma once
// The compressed trajectory format (type poly4d_compressed): pieces as Bezier curves with
// integer control points, each piece starting where the last ended. Read by the firmware's
// src/modules/src/pptraj_compressed.c (piecewise_compressed_load, parse_header_of_current_
// piece, calculate_polynomial_coefficients, polybezier in pptraj.c), firmware 2026.08:
//
//   start:  x, y, z int16 LE (mm), yaw int16 LE (1/10 degree)          8 bytes
//   piece:  header u8: bits 0-1 the x curve, 2-3 y, 4-5 z, 6-7 yaw
//           duration u16 LE (ms)
//           x control points, then y, z, yaw: int16 LE each, as many as the curve stores
//   end:    a piece of duration 0 (this encoder writes 00 00 00)
//
// A curve of Bezier degree n stores n control points: the first of its n + 1 is the end of
// the previous piece (or the start). Stored counts by curve: constant 0, linear 1, cubic
// Bezier 3, degree-7 Bezier 7. So a piece is 3 + 2 (x + y + z + yaw points) bytes: 59 at
// most, 45 with a constant yaw.
//
// The firmware ignores a definition's n_pieces for this type and walks the pieces until one
// of duration 0: without it the walk runs past the upload. It plays the format only forward
// and at timescale 1 (start_trajectory answers ENOEXEC otherwise).
//
// Yaw: firmware before 2026.08 (commit 7ce8c762, "Fixed yaw stored angle scale") reads a
// stored yaw v as 10 v radians, not v / 10 degrees. A stored yaw of 0 means 0 on every
// version; flockd's compiler writes other yaws only when told the firmware is 2026.08 or
// later (CompileOptions::compressed_yaw, from the drone's firmware tag), else in poly4d.

#include <array>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "base/result.hpp"

namespace flockd::trajectory {

inline constexpr double kCompressedDistanceScale = 1000.0;  // stored units per metre
inline constexpr double kCompressedAngleScale = 1800.0 / 3.14159265358979323846;  // per rad
inline constexpr std::size_t kCompressedStartSize = 8;
inline constexpr std::size_t kCompressedEndSize = 3;

// piecewise_traj_storage_type: PPTRAJ_STORAGE_CONSTANT, _LINEAR, _BEZIER, _FULL.
enum class CompressedCurve : std::uint8_t { constant = 0, linear = 1, cubic = 2, septic = 3 };
std::string_view to_string(CompressedCurve c);
// The control points a curve stores (its Bezier degree): 0, 1, 3, 7.
std::size_t stored_points(CompressedCurve c);

struct CompressedAxis {
  CompressedCurve curve = CompressedCurve::constant;
  std::vector<std::int16_t> points;  // stored_points(curve) of them
  bool operator==(const CompressedAxis&) const = default;
};

struct CompressedPiece {
  std::uint16_t duration_ms = 0;       // > 0
  std::array<CompressedAxis, 4> axes;  // x, y, z (mm), yaw (1/10 degree)
  bool operator==(const CompressedPiece&) const = default;
};

struct CompressedTrajectory {
  std::array<std::int16_t, 4> start{};  // x, y, z (mm), yaw (1/10 degree)
  std::vector<CompressedPiece> pieces;
  bool operator==(const CompressedTrajectory&) const = default;
};

// The bytes a trajectory takes, its end marker included.
std::size_t compressed_size(const CompressedTrajectory& t);
std::size_t compressed_piece_size(const CompressedPiece& p);

// Errors: a piece of duration 0 (the firmware would end there), an axis whose point count
// is not its curve's, a trajectory larger than the trajectory memory.
Result<std::vector<std::uint8_t>> encode_compressed(const CompressedTrajectory& t);

// The trajectory the firmware would walk from bytes[0]. Errors: a walk that runs past the
// end of `bytes` before a piece of duration 0.
Result<CompressedTrajectory> decode_compressed(std::span<const std::uint8_t> bytes);

}  // namespace flockd::trajectory
