// libFuzzer harness: the input is one radio payload as received (CRTP header byte + up to
// 30 payload bytes, or an nRF51 null-packet command). It goes to decode_packet, then to
// every decoder listening on the header's port, and to the raw-byte decoders (safelink
// ack, empty ack, quaternion, half float, parameter values). Decoders must return error
// values, never crash or hit UB. The header byte is part of the input, so the fuzzer
// reaches every port/channel; that foreign ports are rejected is a unit test.

#include <cstddef>
#include <cstdint>
#include <span>

#include "all_decoders.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  (void)flockd::crtp::test::run_raw_decoders(std::span<const std::uint8_t>(data, size));
  return 0;
}
