// libFuzzer harness for crtp::parse_uri. Besides not crashing, an accepted URI's canonical
// form must parse back to the same value and be a fixed point of to_string().

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "crtp/uri.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto uri = flockd::crtp::parse_uri(text);
  if (!uri) return 0;
  const std::string canonical = uri->to_string();
  auto again = flockd::crtp::parse_uri(canonical);
  if (!again || !(*again == *uri) || again->to_string() != canonical) __builtin_trap();
  return 0;
}
