// Formation engine benchmarks: references per tick and reshape planning.
//   References/N   one tick: sample sigma_VC(t) once, then P_i = sigma_VC * G_i with
//                  feed-forward for N drones. Counters: ns_per_drone, allocs_per_tick.
//   Reshape/N      plan_transition from N slots to N-1 with a keep-out, the VC flying.

#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "formation/assignment.hpp"
#include "formation/formation_shape.hpp"
#include "formation/references.hpp"
#include "formation/transition.hpp"
#include "formation/vc_trajectory.hpp"
#include "tests/support/alloc_counter.hpp"

namespace {

using namespace flockd::formation;

VcTrajectory curved_trajectory() {
  TrajectorySpec spec;
  spec.start = Vec3(0, 0, 1);
  spec.limits.max_speed = 1.0;
  spec.segments = {ArcSegment{5.0, 2.0 * kPi, 1.0}};
  return VcTrajectory::build(spec).value();
}

// Slots for n drones at least 0.5 m apart: a grid of 1 m spacing.
std::vector<Slot> grid_slots(std::size_t n) {
  ShapeSpec spec;
  spec.kind = ShapeKind::grid;
  spec.spacing = 1.0;
  return FormationShape(spec, {0.5, std::nullopt}).slots(n).value();
}

void References(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const VcTrajectory traj = curved_trajectory();
  std::vector<SlotState> slots;
  for (const auto& s : grid_slots(n)) slots.push_back(SlotState::at_rest(s));
  std::vector<Reference> out(n);
  double t = 0.0;
  const long allocs_before = flockd::testing::heap_allocations();
  for (auto _ : state) {
    const VcState vc = traj.sample(t);
    compute_references(vc, slots, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    t += 0.01;
    if (t > traj.duration()) t = 0.0;
  }
  const long allocs = flockd::testing::heap_allocations() - allocs_before;
  state.counters["allocs_per_tick"] =
      benchmark::Counter(static_cast<double>(allocs) / static_cast<double>(state.iterations()));
  // Seconds per drone (rate of drone-updates, inverted); shown in ns by the reporter.
  state.counters["per_drone"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * static_cast<double>(n),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.SetItemsProcessed(static_cast<long>(state.iterations()) * static_cast<long>(n));
}
BENCHMARK(References)->Arg(12)->Arg(100)->Arg(1000);

void VcSample(benchmark::State& state) {
  const VcTrajectory traj = curved_trajectory();
  double t = 0.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(traj.sample(t));
    t += 0.0137;
    if (t > traj.duration()) t = 0.0;
  }
}
BENCHMARK(VcSample);

void Assignment(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto slots = grid_slots(n);
  std::vector<Vec3> from, to;
  for (std::size_t i = 0; i < n; ++i) {
    // Drones scattered around their slots, shifted so the obvious answer is not the identity.
    const Vec3 jitter(0.3 * std::sin(1.7 * static_cast<double>(i)),
                      0.3 * std::cos(2.3 * static_cast<double>(i)), 0.0);
    from.push_back(slots[(i * 7) % n].offset + jitter);
    to.push_back(slots[i].offset);
  }
  const auto cost = squared_distance_costs(from, to);
  for (auto _ : state) benchmark::DoNotOptimize(assign_min_cost(cost));
}
BENCHMARK(Assignment)->Arg(12)->Arg(100)->Unit(benchmark::kMicrosecond);

void Reshape(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const VcTrajectory traj = curved_trajectory();
  // The paper's case for small N (a polygon of 2 m sides losing one drone); a 1 m grid for
  // large N, as a lab would fly 100 drones.
  ShapeSpec spec;
  spec.kind = n <= 12 ? ShapeKind::polygon : ShapeKind::grid;
  spec.side = 2.0;
  spec.spacing = 1.0;
  const FormationShape shape(spec, {0.5, std::nullopt});
  const auto from = shape.slots(n).value();
  const auto to = shape.slots(n - 1).value();
  const double t0 = 5.0;
  TransitionRequest req;
  for (std::size_t i = 1; i < n; ++i) req.from.push_back(SlotState::at_rest(from[i]));
  req.to = to;
  req.d_min = 0.5;
  req.t_start = t0;
  req.vc_at = [&traj](double t) { return traj.sample(t); };
  req.keep_outs.push_back({traj.sample(t0).pose() * from[0].offset, 0.5, t0 + 2.0});
  double duration = 0.0;
  for (auto _ : state) {
    auto plan = plan_transition(req, TransitionLimits{});
    if (!plan) {
      state.SkipWithError(plan.error().c_str());
      break;
    }
    duration = plan->duration();
    benchmark::DoNotOptimize(duration);
  }
  state.counters["planned_s"] = duration;
}
BENCHMARK(Reshape)->Arg(4)->Arg(12)->Arg(100)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
