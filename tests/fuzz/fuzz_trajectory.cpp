// The trajectory memory formats: any bytes decode as a compressed trajectory or are refused
// with a reason; what decodes encodes back to the same bytes (the end marker's header aside);
// and the simulated firmware plays any memory image without reading outside it.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "sim/onboard_trajectory.hpp"
#include "trajectory/compressed_format.hpp"
#include "trajectory/poly4d_format.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace flockd;
  const std::span<const std::uint8_t> bytes(data, size);
  if (auto t = trajectory::decode_compressed(bytes)) {
    auto again = trajectory::encode_compressed(*t);
    const std::size_t n = trajectory::compressed_size(*t);
    if (n <= trajectory::kTrajectoryMemorySize) {
      if (!again || again->size() != n || n > size) std::abort();
      // Everything but the end marker's header byte (the encoder writes 0 there).
      if (!std::equal(again->begin(), again->end() - 3, bytes.begin())) std::abort();
      if ((*again)[n - 2] != bytes[n - 2] || (*again)[n - 1] != bytes[n - 1]) std::abort();
    }
  } else if (t.error().empty()) {
    std::abort();
  }
  const std::size_t pieces = size / trajectory::kPoly4dPieceSize;
  if (auto p = trajectory::decode_poly4d(bytes, pieces)) {
    const auto again = trajectory::encode_poly4d(*p);
    if (!std::equal(again.begin(), again.end(), bytes.begin())) std::abort();
  }
  // The simulated firmware on the bytes as its memory: compressed from offset 0 and the
  // poly4d pieces, at a few times. Reads outside the memory must come out invalid.
  sim::TrajectoryMemory m{};
  std::copy_n(data, std::min(size, m.size()), m.begin());
  sim::FwCompressed c;
  c.load(m, 0);
  sim::FwPiecewise tr;
  tr.n_pieces = static_cast<std::uint8_t>(std::min<std::size_t>(pieces, 255));
  for (float t : {0.0f, 0.5f, 3.0f, 1.0f, 100.0f}) {
    (void)c.eval(m, t);
    (void)sim::piecewise_eval(m, tr, t);
    (void)sim::piecewise_eval_reversed(m, tr, t);
  }
  return 0;
}
