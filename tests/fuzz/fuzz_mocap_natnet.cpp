// libFuzzer: the NatNet decoders (mocap/natnet_codec.hpp) must take any datagram, in any
// NatNet version: a message or an error, never a crash, a hang or a read out of bounds; a
// frame that decodes encodes back to one with the same rigid bodies and markers. The first byte
// picks the version (3.0, 3.1, 4.0, 4.1, 4.2), the rest is the datagram.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "mocap/natnet_codec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace flockd::mocap;
  if (size < 1) return 0;
  constexpr NatNetVersion kVersions[] = {{3, 0}, {3, 1}, {4, 0}, {4, 1}, {4, 2}};
  const NatNetVersion v = kVersions[data[0] % 5];
  const auto packet = decode_natnet_packet(std::span<const std::uint8_t>(data + 1, size - 1));
  if (!packet) return 0;
  switch (static_cast<NatNetMessage>(packet->id)) {
    case NatNetMessage::server_info:
      (void)decode_server_info(packet->payload);
      return 0;
    case NatNetMessage::model_def:
      (void)decode_model_def(packet->payload, v);
      return 0;
    case NatNetMessage::frame:
      break;
    default:
      return 0;
  }
  const auto frame = decode_frame(packet->payload, v);
  if (!frame) return 0;
  const auto bytes = encode_frame(*frame, v);
  const auto again_packet = decode_natnet_packet(std::span<const std::uint8_t>(bytes));
  if (!again_packet) std::abort();
  const auto again = decode_frame(again_packet->payload, v);
  if (!again || again->bodies.size() != frame->bodies.size() ||
      again->other_markers.size() != frame->other_markers.size() ||
      again->labeled_markers.size() != frame->labeled_markers.size()) {
    std::abort();
  }
  // The same floats (a NaN as a NaN: a signalling one may come back quiet).
  const auto same = [](float x, float y) { return x == y || (std::isnan(x) && std::isnan(y)); };
  for (std::size_t i = 0; i < frame->other_markers.size(); ++i) {
    for (std::size_t k = 0; k < 3; ++k) {
      if (!same(again->other_markers[i][k], frame->other_markers[i][k])) std::abort();
    }
  }
  for (std::size_t i = 0; i < frame->labeled_markers.size(); ++i) {
    const auto& a = again->labeled_markers[i];
    const auto& b = frame->labeled_markers[i];
    bool equal = a.id == b.id && a.params == b.params && same(a.size, b.size) &&
                 same(a.residual, b.residual);
    for (std::size_t k = 0; k < 3; ++k) equal = equal && same(a.position[k], b.position[k]);
    if (!equal) std::abort();
  }
  for (std::size_t i = 0; i < frame->bodies.size(); ++i) {
    const auto& a = again->bodies[i];
    const auto& b = frame->bodies[i];
    bool equal = a.id == b.id && a.tracked == b.tracked;
    for (std::size_t k = 0; k < 3; ++k) equal = equal && same(a.position[k], b.position[k]);
    for (std::size_t k = 0; k < 4; ++k) equal = equal && same(a.quaternion[k], b.quaternion[k]);
    if (!equal) {
      std::abort();
    }
  }
  return 0;
}
