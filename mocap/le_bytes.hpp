#pragma once
// Little-endian bytes for the mocap wire formats (the plain input, NatNet): a reader that
// the caller checks with left() before each read (reads past the end are a bug), and
// appenders. Pure, no allocation but what the caller's vector does.

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <vector>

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

inline void put_u8(std::vector<std::uint8_t>& out, std::uint8_t v) {
  out.push_back(v);
}
inline void put_u16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v & 0xFF));
  out.push_back(static_cast<std::uint8_t>(v >> 8));
}
inline void put_u32(std::vector<std::uint8_t>& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF));
}
inline void put_i32(std::vector<std::uint8_t>& out, std::int32_t v) {
  put_u32(out, static_cast<std::uint32_t>(v));
}
inline void put_u64(std::vector<std::uint8_t>& out, std::uint64_t v) {
  put_u32(out, static_cast<std::uint32_t>(v & 0xFFFFFFFFu));
  put_u32(out, static_cast<std::uint32_t>(v >> 32));
}
inline void put_f32(std::vector<std::uint8_t>& out, double v) {
  put_u32(out, std::bit_cast<std::uint32_t>(static_cast<float>(v)));
}
inline void put_f64(std::vector<std::uint8_t>& out, double v) {
  put_u64(out, std::bit_cast<std::uint64_t>(v));
}
inline void put_cstring(std::vector<std::uint8_t>& out, const std::string& s) {
  out.insert(out.end(), s.begin(), s.end());
  out.push_back(0);
}

}  // namespace flockd::mocap
