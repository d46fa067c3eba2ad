#include "trajectory/poly4d_format.hpp"

#include <fmt/format.h>

#include "base/le_append.hpp"
#include "crtp/wire.hpp"

namespace flockd::trajectory {

std::vector<std::uint8_t> encode_poly4d(std::span<const Poly4dPiece> pieces) {
  std::vector<std::uint8_t> out;
  out.reserve(pieces.size() * kPoly4dPieceSize);
  for (const auto& piece : pieces) {
    for (const auto& axis : piece.coeffs) {
      for (float c : axis) put_f32(out, c);
    }
    put_f32(out, piece.duration);
  }
  return out;
}

Result<std::vector<Poly4dPiece>> decode_poly4d(std::span<const std::uint8_t> bytes,
                                               std::size_t n_pieces) {
  if (bytes.size() / kPoly4dPieceSize < n_pieces) {
    return unexpected(fmt::format("poly4d: {} pieces need {} bytes, got {}", n_pieces,
                                  n_pieces * kPoly4dPieceSize, bytes.size()));
  }
  crtp::wire::PayloadReader r(bytes);
  std::vector<Poly4dPiece> pieces(n_pieces);
  for (auto& piece : pieces) {
    for (auto& axis : piece.coeffs) {
      for (float& c : axis) c = r.f32();
    }
    piece.duration = r.f32();
  }
  return pieces;
}

Status check_poly4d_definition(std::uint32_t offset, std::size_t n_pieces) {
  if (n_pieces == 0) return unexpected(std::string("poly4d: a trajectory needs a piece"));
  if (n_pieces > 255) {
    return unexpected(
        fmt::format("poly4d: {} pieces, more than a definition holds (255)", n_pieces));
  }
  if (offset % 4 != 0) {
    return unexpected(fmt::format("poly4d: offset {} is not 4-byte aligned", offset));
  }
  const std::uint64_t end = std::uint64_t{offset} + n_pieces * kPoly4dPieceSize;
  if (end > kTrajectoryMemorySize) {
    return unexpected(
        fmt::format("poly4d: {} pieces at offset {} end at byte {}, past the {} "
                    "bytes of trajectory memory",
                    n_pieces, offset, end, kTrajectoryMemorySize));
  }
  return {};
}

}  // namespace flockd::trajectory
