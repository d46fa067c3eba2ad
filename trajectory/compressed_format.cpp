#include "trajectory/compressed_format.hpp"

#include <fmt/format.h>

#include "base/le_append.hpp"
#include "crtp/wire.hpp"
#include "trajectory/poly4d_format.hpp"

namespace flockd::trajectory {

std::string_view to_string(CompressedCurve c) {
  switch (c) {
    case CompressedCurve::constant:
      return "constant";
    case CompressedCurve::linear:
      return "linear";
    case CompressedCurve::cubic:
      return "cubic";
    case CompressedCurve::septic:
      return "septic";
  }
  return "?";
}

std::size_t stored_points(CompressedCurve c) {
  switch (c) {
    case CompressedCurve::constant:
      return 0;
    case CompressedCurve::linear:
      return 1;
    case CompressedCurve::cubic:
      return 3;
    case CompressedCurve::septic:
      return 7;
  }
  return 0;
}

std::size_t compressed_piece_size(const CompressedPiece& p) {
  std::size_t n = 3;
  for (const auto& a : p.axes) n += 2 * stored_points(a.curve);
  return n;
}

std::size_t compressed_size(const CompressedTrajectory& t) {
  std::size_t n = kCompressedStartSize + kCompressedEndSize;
  for (const auto& p : t.pieces) n += compressed_piece_size(p);
  return n;
}

Result<std::vector<std::uint8_t>> encode_compressed(const CompressedTrajectory& t) {
  static constexpr std::array<std::string_view, 4> kAxis{"x", "y", "z", "yaw"};
  for (std::size_t i = 0; i < t.pieces.size(); ++i) {
    const auto& p = t.pieces[i];
    if (p.duration_ms == 0) {
      return unexpected(fmt::format("compressed: piece {} has duration 0 (the end marker)", i));
    }
    for (std::size_t a = 0; a < 4; ++a) {
      const auto want = stored_points(p.axes[a].curve);
      if (p.axes[a].points.size() != want) {
        return unexpected(
            fmt::format("compressed: piece {} {}: a {} curve stores {} points, got {}", i, kAxis[a],
                        to_string(p.axes[a].curve), want, p.axes[a].points.size()));
      }
    }
  }
  const std::size_t size = compressed_size(t);
  if (size > kTrajectoryMemorySize) {
    return unexpected(fmt::format("compressed: {} bytes, more than the {} of trajectory memory",
                                  size, kTrajectoryMemorySize));
  }
  std::vector<std::uint8_t> out;
  out.reserve(size);
  for (std::int16_t v : t.start) put_i16(out, v);
  for (const auto& p : t.pieces) {
    std::uint8_t header = 0;
    for (std::size_t a = 0; a < 4; ++a) {
      header = static_cast<std::uint8_t>(header |
                                         (static_cast<std::uint8_t>(p.axes[a].curve) << (2 * a)));
    }
    put_u8(out, header);
    put_u16(out, p.duration_ms);
    for (const auto& a : p.axes) {
      for (std::int16_t v : a.points) put_i16(out, v);
    }
  }
  put_u8(out, 0);  // the end: constant curves (no points read), duration 0
  put_u16(out, 0);
  return out;
}

Result<CompressedTrajectory> decode_compressed(std::span<const std::uint8_t> bytes) {
  crtp::wire::PayloadReader r(bytes);
  CompressedTrajectory t;
  for (auto& v : t.start) v = r.i16();
  if (!r.ok()) {
    return unexpected(fmt::format("compressed: {} bytes, fewer than the start's 8", bytes.size()));
  }
  while (true) {
    const std::size_t at = bytes.size() - r.remaining();
    const std::uint8_t header = r.u8();
    CompressedPiece p;
    p.duration_ms = r.u16();
    if (!r.ok()) {
      return unexpected(fmt::format(
          "compressed: the pieces run past the end ({} bytes) at byte {} without an end marker",
          bytes.size(), at));
    }
    if (p.duration_ms == 0) return t;
    for (std::size_t a = 0; a < 4; ++a) {
      p.axes[a].curve = static_cast<CompressedCurve>((header >> (2 * a)) & 0x03);
      p.axes[a].points.resize(stored_points(p.axes[a].curve));
    }
    for (auto& a : p.axes) {
      for (auto& v : a.points) v = r.i16();
    }
    if (!r.ok()) {
      return unexpected(fmt::format("compressed: piece {} at byte {} runs past the end ({} bytes)",
                                    t.pieces.size(), at, bytes.size()));
    }
    t.pieces.push_back(std::move(p));
  }
}

}  // namespace flockd::trajectory
