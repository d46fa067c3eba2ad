#pragma once
// What the simulated firmware's modules share about handling a CRTP packet: whether the
// simulation models it, and the errno values the firmware answers with.

#include <cstdint>
#include <string_view>

namespace flockd::sim {

// unsupported: a packet the simulation does not model (ignored, and counted).
enum class Handling { handled, unsupported };
constexpr std::string_view to_string(Handling h) {
  return h == Handling::handled ? "handled" : "unsupported";
}

// errno values in the firmware's replies (newlib numbering).
namespace fw_errno {
inline constexpr std::uint8_t kEnoent = 2;
inline constexpr std::uint8_t kE2big = 7;
inline constexpr std::uint8_t kEnoexec = 8;
inline constexpr std::uint8_t kEnomem = 12;
inline constexpr std::uint8_t kEacces = 13;
inline constexpr std::uint8_t kEbusy = 16;
inline constexpr std::uint8_t kEexist = 17;
inline constexpr std::uint8_t kEinval = 22;
}  // namespace fw_errno

}  // namespace flockd::sim
