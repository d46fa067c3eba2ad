#pragma once
// Little-endian field writers and readers shared by the codecs. Every multi-byte field is
// assembled with explicit shifts; floats go through std::bit_cast, never a struct copy.
// Readers never read out of bounds: a short read sets a failure flag and yields zero.

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "base/result.hpp"
#include "crtp/packet.hpp"

namespace flockd::crtp::wire {

class PayloadWriter {
 public:
  void u8(std::uint8_t v) { put(v); }
  void u16(std::uint16_t v) {
    put(static_cast<std::uint8_t>(v & 0xFF));
    put(static_cast<std::uint8_t>(v >> 8));
  }
  void u24(std::uint32_t v) {
    put(static_cast<std::uint8_t>(v & 0xFF));
    put(static_cast<std::uint8_t>((v >> 8) & 0xFF));
    put(static_cast<std::uint8_t>((v >> 16) & 0xFF));
  }
  void u32(std::uint32_t v) {
    u16(static_cast<std::uint16_t>(v & 0xFFFF));
    u16(static_cast<std::uint16_t>(v >> 16));
  }
  void u64(std::uint64_t v) {
    u32(static_cast<std::uint32_t>(v & 0xFFFFFFFFu));
    u32(static_cast<std::uint32_t>(v >> 32));
  }
  void i8(std::int8_t v) { u8(static_cast<std::uint8_t>(v)); }
  void i16(std::int16_t v) { u16(static_cast<std::uint16_t>(v)); }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
  void i64(std::int64_t v) { u64(static_cast<std::uint64_t>(v)); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  void boolean(bool v) { u8(v ? 1 : 0); }
  void bytes(std::span<const std::uint8_t> b) {
    for (std::uint8_t x : b) put(x);
  }
  // The characters followed by a NUL terminator.
  void cstr(std::string_view s) {
    for (char c : s) put(static_cast<std::uint8_t>(c));
    put(0);
  }

  bool ok() const { return !overflow_; }
  std::size_t size() const { return size_; }
  std::span<const std::uint8_t> view() const { return {buf_.data(), size_}; }

 private:
  void put(std::uint8_t v) {
    if (size_ >= buf_.size()) {
      overflow_ = true;
      return;
    }
    buf_[size_++] = v;
  }
  std::array<std::uint8_t, kMaxPayload> buf_{};
  std::size_t size_ = 0;
  bool overflow_ = false;
};

class PayloadReader {
 public:
  explicit PayloadReader(std::span<const std::uint8_t> b) : b_(b) {}

  std::uint8_t u8() { return take(); }
  std::uint16_t u16() {
    const std::uint16_t lo = take();
    const std::uint16_t hi = take();
    return static_cast<std::uint16_t>(lo | (hi << 8));
  }
  std::uint32_t u24() {
    const std::uint32_t b0 = take();
    const std::uint32_t b1 = take();
    const std::uint32_t b2 = take();
    return b0 | (b1 << 8) | (b2 << 16);
  }
  std::uint32_t u32() {
    const std::uint32_t lo = u16();
    const std::uint32_t hi = u16();
    return lo | (hi << 16);
  }
  std::uint64_t u64() {
    const std::uint64_t lo = u32();
    const std::uint64_t hi = u32();
    return lo | (hi << 32);
  }
  std::int8_t i8() { return static_cast<std::int8_t>(u8()); }
  std::int16_t i16() { return static_cast<std::int16_t>(u16()); }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  std::int64_t i64() { return static_cast<std::int64_t>(u64()); }
  float f32() { return std::bit_cast<float>(u32()); }
  double f64() { return std::bit_cast<double>(u64()); }
  bool boolean() { return u8() != 0; }  // like the firmware's C bool: any non-zero is true

  // The next n bytes; empty (and failed) if fewer remain.
  std::span<const std::uint8_t> bytes(std::size_t n) {
    if (n > remaining()) {
      failed_ = true;
      pos_ = b_.size();
      return {};
    }
    auto s = b_.subspan(pos_, n);
    pos_ += n;
    return s;
  }
  // Characters up to the next NUL, which is consumed; nullopt (and failed) if none.
  std::optional<std::string> cstr() {
    for (std::size_t i = pos_; i < b_.size(); ++i) {
      if (b_[i] == 0) {
        std::string s(reinterpret_cast<const char*>(b_.data() + pos_), i - pos_);
        pos_ = i + 1;
        return s;
      }
    }
    failed_ = true;
    pos_ = b_.size();
    return std::nullopt;
  }
  std::span<const std::uint8_t> rest() { return bytes(remaining()); }

  std::size_t remaining() const { return b_.size() - pos_; }
  bool ok() const { return !failed_; }

 private:
  std::uint8_t take() {
    if (pos_ >= b_.size()) {
      failed_ = true;
      return 0;
    }
    return b_[pos_++];
  }
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
  bool failed_ = false;
};

// For encoders whose payload is bounded by construction; a failure here is a bug in the
// encoder (aborts), never a consequence of input values.
CrtpPacket fixed_packet(Port port, std::uint8_t channel, const PayloadWriter& w);

// For encoders with variable-length payloads: error "<what>: payload exceeds 30 bytes".
Result<CrtpPacket> checked_packet(Port port, std::uint8_t channel, const PayloadWriter& w,
                                  std::string_view what);

// Messages name "<what> <detail>" (detail optional) and are only built on failure, so the
// success path allocates nothing.
// "<what>: expected port P channel C, got port p channel c"
Status expect_address(const CrtpPacket& p, Port port, std::uint8_t channel, std::string_view what,
                      std::string_view detail = {});
// "<what>: N payload bytes, expected M"
Status expect_size(const CrtpPacket& p, std::size_t size, std::string_view what,
                   std::string_view detail = {});
Status expect_size_range(const CrtpPacket& p, std::size_t min, std::size_t max,
                         std::string_view what, std::string_view detail = {});

// "<what>: <field> is not finite" (NaN/inf must never reach a Crazyflie).
Status expect_finite(float v, std::string_view what, std::string_view field);

std::string hex_byte(std::uint8_t v);  // "0x1F"

}  // namespace flockd::crtp::wire
