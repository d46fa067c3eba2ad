// The pose input's cost per datagram (docs/performance.md, "Motion capture"): a frame of 12
// and of 49 bodies decoded and taken into the pose table (plain input), decoded (NatNet 4.1),
// and the malformed datagrams a
// broken or hostile sender can flood the port with, which are read on the station's loop
// thread: at 10 000 a second, what they cost is that thread's time taken from the tick.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "mocap/natnet_codec.hpp"
#include "mocap/plain_codec.hpp"
#include "mocap/pose_table.hpp"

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

}  // namespace

BENCHMARK_MAIN();
