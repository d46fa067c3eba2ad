// The config loader on arbitrary bytes: it must answer with a config or diagnostics, never
// crash, hang or read out of bounds (ASan, UBSan with -fno-sanitize-recover: any report
// ends the run), and every refusal must say where: a diagnostic with a file, a line and a
// column, and a reason.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "config/config_loader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto loaded = flockd::config::load_config_from_string(text, "fuzz.yaml");
  if (loaded) {
    // A config that loads prints as YAML that loads again.
    auto again = flockd::config::load_config_from_string(flockd::config::print_config(*loaded),
                                                         "printed.yaml");
    if (!again) __builtin_trap();
  } else {
    if (loaded.error().empty()) __builtin_trap();
    for (const auto& d : loaded.error()) {
      if (d.file.empty() || d.line < 1 || d.column < 1 || d.reason.empty()) __builtin_trap();
      (void)d.to_string();
    }
  }
  return 0;
}
