#pragma once
// Little-endian bytes for the mocap wire formats (the plain input, NatNet): a reader that
// the caller checks with left() before each read (reads past the end are a bug). The
// appenders are base/le_append.hpp's. Pure, no allocation.

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "base/le_append.hpp"

namespace flockd::mocap {

class LeReader {
 public:
  explicit LeReader(std::span<const std::uint8_t> d) : d_(d) {}
  std::size_t left() const { return d_.size() - at_; }
  std::size_t at() const { return at_; }
  std::uint8_t u8() { return d_[at_++]; }
  std::uint16_t u16() {
    const auto v = static_cast<std::uint16_t>(d_[at_] | (d_[at_ + 1] << 8));
    at_ += 2;
    return v;
  }
  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | d_[at_ + static_cast<std::size_t>(i)];
    at_ += 4;
    return v;
  }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  std::uint64_t u64() {
    const std::uint64_t lo = u32();
    return lo | (static_cast<std::uint64_t>(u32()) << 32);
  }
  float f32() { return std::bit_cast<float>(u32()); }
  double f64() { return std::bit_cast<double>(u64()); }
  std::string bytes(std::size_t n) {
    std::string s(reinterpret_cast<const char*>(d_.data() + at_), n);
    at_ += n;
    return s;
  }
  void skip(std::size_t n) { at_ += n; }
  // A NUL-terminated string of at most `max` bytes before its NUL; nullopt (nothing read)
  // when no NUL comes in time or before the end.
  std::optional<std::string> cstring(std::size_t max) {
    const std::size_t limit = std::min(left(), max + 1);
    const auto* start = d_.data() + at_;
    const void* nul = std::memchr(start, 0, limit);
    if (nul == nullptr) return std::nullopt;
    const auto n = static_cast<std::size_t>(static_cast<const std::uint8_t*>(nul) - start);
    std::string s(reinterpret_cast<const char*>(start), n);
    at_ += n + 1;
    return s;
  }

 private:
  std::span<const std::uint8_t> d_;
  std::size_t at_ = 0;
};

}  // namespace flockd::mocap
