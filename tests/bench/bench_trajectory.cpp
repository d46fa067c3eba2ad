// Onboard trajectory benchmarks: what compiling a drone's flight costs the station (at go,
// two members a tick, docs/onboard.md).
//   CompileFlight/compressed   60 s of a Lissajous path (x = 2 sin(t/2), y = sin t,
//   CompileFlight/poly4d       z = 1 + 0.2 sin(0.3 t), up to 1.4 m/s), sampled every 10 ms
//                              as the station samples a member: one drone's compile.
//   The report's pieces and bytes are counters, so a change in the fit shows beside its time.

#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "trajectory/trajectory_compiler.hpp"

namespace {

using namespace flockd::trajectory;

std::vector<ReferencePoint> lissajous(double seconds, double step) {
  std::vector<ReferencePoint> s;
  for (double t = 0.0; t <= seconds + 1e-9; t += step) {
    ReferencePoint p;
    p.position = {2.0 * std::sin(t / 2), std::sin(t), 1.0 + 0.2 * std::sin(0.3 * t)};
    p.velocity = {std::cos(t / 2), std::cos(t), 0.06 * std::cos(0.3 * t)};
    p.acceleration = {-0.5 * std::sin(t / 2), -std::sin(t), -0.018 * std::sin(0.3 * t)};
    s.push_back(p);
  }
  return s;
}

void CompileFlight(benchmark::State& state) {
  const auto samples = lissajous(60.0, 0.01);
  CompileOptions o;
  o.format = state.range(0) == 0 ? TrajectoryFormat::compressed : TrajectoryFormat::poly4d;
  o.max_bytes = 1 << 20;  // the whole minute, to time the fit (the memory holds less)
  std::size_t pieces = 0, bytes = 0;
  for (auto _ : state) {
    auto c = compile_samples(samples, 0.01, o);
    if (!c) {
      state.SkipWithError(c.error().c_str());
      return;
    }
    pieces = c->report.pieces;
    bytes = c->report.bytes;
    benchmark::DoNotOptimize(c->bytes.data());
  }
  state.counters["pieces"] = static_cast<double>(pieces);
  state.counters["bytes"] = static_cast<double>(bytes);
  state.SetLabel(state.range(0) == 0 ? "compressed" : "poly4d");
}
BENCHMARK(CompileFlight)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
