#pragma once
// The poly4d trajectory format: what the high-level commander reads from its trajectory
// memory for a trajectory defined with type poly4d. Each piece is the firmware's
// struct poly4d (src/modules/interface/pptraj.h), which start_trajectory takes straight
// from the memory by a pointer cast (crtp_commander_high_level.c, start_trajectory):
//
//   offset   0: x coefficients p[0][0..7], float32 LE each, ascending powers of t
//   offset  32: y coefficients p[1][0..7]
//   offset  64: z coefficients p[2][0..7]
//   offset  96: yaw coefficients p[3][0..7] (radians)
//   offset 128: duration, float32 (s)
//
// 132 bytes a piece, no padding (33 floats). t runs from 0 at the start of each piece, so
// a piece's constant terms are where it starts. Positions in metres, in the world frame
// the drone's estimator uses.
//
// Firmware limits: 4096 bytes of trajectory memory (31 pieces), 10 trajectory ids
// (NUM_TRAJECTORY_DEFINITIONS), up to 255 pieces per definition (n_pieces is a u8). The
// firmware checks none of them at start: the pieces must lie inside the memory and at a
// 4-byte aligned offset (the Cortex-M4 faults on an unaligned float load), which
// check_poly4d_definition() enforces here.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "base/result.hpp"
#include "crtp/mem_codec.hpp"

namespace flockd::trajectory {

inline constexpr std::size_t kPolyCoefficients = 8;  // PP_SIZE: degree 7
inline constexpr std::size_t kPoly4dPieceSize = 132;
using crtp::kTrajectoryMemorySize;                 // TRAJECTORY_MEMORY_SIZE, 4096
inline constexpr std::size_t kTrajectoryIds = 10;  // NUM_TRAJECTORY_DEFINITIONS
inline constexpr std::size_t kMaxPoly4dPieces = kTrajectoryMemorySize / kPoly4dPieceSize;

// One piece: x, y, z (m) and yaw (rad) as polynomials of the time since the piece began.
struct Poly4dPiece {
  std::array<std::array<float, kPolyCoefficients>, 4> coeffs{};  // [axis][power]
  float duration = 0.0f;                                         // s
  bool operator==(const Poly4dPiece&) const = default;
};

// The pieces' bytes, in order, 132 each.
std::vector<std::uint8_t> encode_poly4d(std::span<const Poly4dPiece> pieces);

// n pieces read from `bytes` (at least 132 n of them). Errors: too few bytes.
Result<std::vector<Poly4dPiece>> decode_poly4d(std::span<const std::uint8_t> bytes,
                                               std::size_t n_pieces);

// What start_trajectory would read for a poly4d definition lies in the memory, at an
// aligned offset, with at least one piece. Errors name the first rule broken.
Status check_poly4d_definition(std::uint32_t offset, std::size_t n_pieces);

}  // namespace flockd::trajectory
