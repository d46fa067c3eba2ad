// libFuzzer: the Qualisys RT decoders (mocap/qtm_codec.hpp) must take any bytes, as a TCP
// stream (packets one after another, any of them partial) and as one datagram: a packet, a
// wait for more, or an error, never a crash, a hang or a read out of bounds. A data frame
// that decodes encodes back to one with the same bodies; a 6D XML that decodes names the
// same bodies after its own encoder wrote them.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "mocap/qtm_codec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace flockd::mocap;
  std::span<const std::uint8_t> rest(data, size);
  while (!rest.empty()) {
    const auto p = decode_qtm_packet(rest);
    if (!p || !p->has_value()) return 0;
    const QtmPacket packet = **p;
    if (packet.size < kQtmHeaderBytes || packet.size > rest.size()) std::abort();
    rest = rest.subspan(packet.size);
    switch (packet.type) {
      case QtmPacketType::xml: {
        const auto text = decode_qtm_text(packet.payload);
        if (!text) break;
        const auto names = decode_qtm_6d_names(*text);
        if (!names) break;
        const auto again = decode_qtm_6d_names(encode_qtm_6d_parameters(*names));
        if (!again || *again != *names) std::abort();
        break;
      }
      case QtmPacketType::data: {
        const auto frame = decode_qtm_data(packet.payload);
        if (!frame || (!frame->has_6d && !frame->has_markers)) break;
        const bool residual = (!frame->bodies.empty() && frame->bodies[0].residual.has_value()) ||
                              (!frame->markers.empty() && frame->markers[0].residual.has_value());
        const auto again = decode_qtm_data(encode_qtm_data(*frame, residual));
        if (!again || again->bodies.size() != frame->bodies.size() ||
            again->markers.size() != frame->markers.size() || again->has_6d != frame->has_6d ||
            again->has_markers != frame->has_markers) {
          std::abort();
        }
        const auto same = [](float x, float y) {
          return x == y || (std::isnan(x) && std::isnan(y));
        };
        for (std::size_t i = 0; i < frame->bodies.size(); ++i) {
          const auto& a = again->bodies[i];
          const auto& b = frame->bodies[i];
          for (std::size_t k = 0; k < 3; ++k) {
            if (!same(a.position_mm[k], b.position_mm[k])) std::abort();
          }
          for (std::size_t k = 0; k < 9; ++k) {
            if (!same(a.rotation[k], b.rotation[k])) std::abort();
          }
        }
        for (std::size_t i = 0; i < frame->markers.size(); ++i) {
          const auto& a = again->markers[i];
          const auto& b = frame->markers[i];
          if (a.id != b.id) std::abort();
          for (std::size_t k = 0; k < 3; ++k) {
            if (!same(a.position_mm[k], b.position_mm[k])) std::abort();
          }
        }
        break;
      }
      default:
        (void)decode_qtm_text(packet.payload);
        break;
    }
  }
  return 0;
}
