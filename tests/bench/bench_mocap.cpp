// The pose input's cost per datagram (docs/performance.md, "Motion capture"): a frame of 12
// and of 49 bodies decoded and taken into the pose table (plain input), decoded (NatNet 4.1,
// Qualisys 6D), single-marker tracking of 12 and 49 drones, and the malformed datagrams a
// broken or hostile sender can flood the port with, which are read on the station's loop
// thread: at 10 000 a second, what they cost is that thread's time taken from the tick.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "daemon/marker_tracker.hpp"
#include "mocap/natnet_codec.hpp"
#include "mocap/plain_codec.hpp"
#include "mocap/pose_table.hpp"
#include "mocap/qtm_codec.hpp"

namespace {

using namespace flockd::mocap;

PoseFrame frame_of(int n) {
  PoseFrame f;
  f.latency_us = 5000;
  for (int i = 0; i < n; ++i) {
    f.bodies.push_back({"cf" + std::to_string(i + 1), true, Eigen::Vector3d(0.1 * i, -0.2 * i, 1.0),
                        Eigen::Quaterniond::Identity()});
  }
  return f;
}

std::vector<std::string> names_of(int n) {
  std::vector<std::string> v;
  for (int i = 0; i < n; ++i) v.push_back("cf" + std::to_string(i + 1));
  return v;
}

// Decode and ingest, as the source and the station do for each datagram.
void BM_Frame(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto bytes = encode_plain(frame_of(n)).value();
  PoseTable table(names_of(n), PoseTableConfig{});
  std::int64_t t = 0;
  for (auto _ : state) {
    // The same datagram, received 10 ms later each time: a newer exposure, always taken.
    auto decoded = decode_plain(std::span<const std::uint8_t>(bytes.data(), bytes.size()));
    t += 10'000'000;
    benchmark::DoNotOptimize(table.ingest(*decoded, flockd::Nanos(t)));
  }
}
BENCHMARK(BM_Frame)->Arg(12)->Arg(49);

void BM_DecodeOnly(benchmark::State& state) {
  const auto bytes = encode_plain(frame_of(static_cast<int>(state.range(0)))).value();
  for (auto _ : state) {
    auto decoded = decode_plain(std::span<const std::uint8_t>(bytes.data(), bytes.size()));
    benchmark::DoNotOptimize(decoded);
  }
}
BENCHMARK(BM_DecodeOnly)->Arg(12)->Arg(49);

// What a flood costs: the kinds of junk a port sees.
void BM_Malformed(benchmark::State& state) {
  std::vector<std::vector<std::uint8_t>> junk;
  junk.push_back({'n', 'o', 'p', 'e'});                                          // truncated
  junk.push_back({'{', '"', 'b', 'o', 'd', 'i', 'e', 's', '"', ':', '3', '}'});  // bad json
  auto bad_version = encode_plain(frame_of(12)).value();
  bad_version[4] = 2;
  junk.push_back(bad_version);
  auto truncated = encode_plain(frame_of(12)).value();
  truncated.pop_back();  // reads every body, then finds the last one short
  junk.push_back(truncated);
  const auto& d = junk[static_cast<std::size_t>(state.range(0))];
  for (auto _ : state) {
    auto decoded = decode_plain(std::span<const std::uint8_t>(d.data(), d.size()));
    benchmark::DoNotOptimize(decoded);
  }
}
BENCHMARK(BM_Malformed)->DenseRange(0, 3);

// NatNet (4.1): a frame of n rigid bodies decoded, as the NatNet source reads each one, and
// the same frame one byte short (read to its end, then refused).
flockd::mocap::NatNetFrame natnet_frame_of(int n) {
  NatNetFrame f;
  f.frame_number = 7;
  for (int i = 0; i < n; ++i) {
    NatNetRigidBody b;
    b.id = i + 1;
    b.position = {0.1f * static_cast<float>(i), -0.2f * static_cast<float>(i), 1.0f};
    b.tracked = true;
    f.bodies.push_back(b);
  }
  return f;
}

void BM_NatNetFrame(benchmark::State& state) {
  const auto bytes = encode_frame(natnet_frame_of(static_cast<int>(state.range(0))), {4, 1});
  for (auto _ : state) {
    auto p = decode_natnet_packet(std::span<const std::uint8_t>(bytes.data(), bytes.size()));
    auto decoded = decode_frame(p.value().payload, {4, 1});
    benchmark::DoNotOptimize(decoded);
  }
}
BENCHMARK(BM_NatNetFrame)->Arg(12)->Arg(49);

void BM_NatNetTruncated(benchmark::State& state) {
  auto bytes = encode_frame(natnet_frame_of(12), {4, 1});
  const std::span<const std::uint8_t> payload(bytes.data() + 4, bytes.size() - 5);
  for (auto _ : state) {
    auto decoded = decode_frame(payload, {4, 1});
    benchmark::DoNotOptimize(decoded);
  }
}
BENCHMARK(BM_NatNetTruncated);

void BM_QtmFrame(benchmark::State& state) {
  QtmFrame f;
  f.has_6d = true;
  for (int i = 0; i < state.range(0); ++i) {
    QtmBody b;
    b.position_mm = {100.0f * static_cast<float>(i), -200.0f, 1000.0f};
    b.residual = 0.5f;
    f.bodies.push_back(b);
  }
  const auto bytes = encode_qtm_packet(QtmPacketType::data, encode_qtm_data(f, true));
  for (auto _ : state) {
    auto p = decode_qtm_packet(std::span<const std::uint8_t>(bytes.data(), bytes.size()));
    auto decoded = decode_qtm_data((*p.value()).payload);
    benchmark::DoNotOptimize(decoded);
  }
}
BENCHMARK(BM_QtmFrame)->Arg(12)->Arg(49);

// One frame of n shuffled markers named: the prediction, the gated cost matrix and the
// optimal assignment (n x 2n), on the loop thread at the mocap's rate.
void BM_MarkerTracker(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> pads;
  for (int i = 0; i < n; ++i) {
    names.push_back("cf" + std::to_string(i + 1));
    pads.emplace_back(0.5 * (i % 7), 0.5 * (i / 7), 1.0);
  }
  flockd::daemon::MarkerTracker tracker(names, pads, {});
  PoseFrame f;
  int k = 0;
  for (auto _ : state) {
    f.markers.clear();
    const double dx = 0.005 * (k % 100);  // 0.5 m/s along x
    for (int i = n - 1; i >= 0; --i)
      f.markers.push_back(pads[static_cast<std::size_t>(i)] + Eigen::Vector3d(dx, 0, 0));
    tracker.name(f, flockd::Nanos(std::chrono::milliseconds(10 * k)));
    benchmark::DoNotOptimize(f.bodies.data());
    ++k;
    if (k % 100 == 0) {
      state.PauseTiming();
      tracker = flockd::daemon::MarkerTracker(names, pads, {});
      k = 0;
      state.ResumeTiming();
    }
  }
}
BENCHMARK(BM_MarkerTracker)->Arg(12)->Arg(49);

}  // namespace

BENCHMARK_MAIN();
