// Formation engine benchmarks: references per tick and reshape planning.
//   References/N   one tick: sample sigma_VC(t) once, then P_i = sigma_VC * G_i with
//                  feed-forward for N drones. Counters: ns_per_drone, allocs_per_tick.
//   Reshape/N      plan_transition from N slots to N-1 with a keep-out, the VC flying.
//   Brace/N        what the mission does in the tick when a member's link goes DEGRADED with
//                  a drone close behind it: make_way_slots for the N-1 others, then the
//                  direct step there (keep_assignment), N drones in a grid 0.8 m apart at
//                  1.5 m/s, the front row's middle drone faltering.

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

void Brace(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  ShapeSpec spec;
  spec.kind = ShapeKind::grid;
  spec.spacing = 0.8;
  const auto slots = FormationShape(spec, {0.5, std::nullopt}).slots(n).value();
  // The front row's middle drone: the largest x, then the smallest |y|.
  std::size_t lead = 0;
  for (std::size_t i = 1; i < n; ++i) {
    const Vec3& a = slots[i].offset;
    const Vec3& b = slots[lead].offset;
    if (a.x() > b.x() + 1e-9 ||
        (std::abs(a.x() - b.x()) < 1e-9 && std::abs(a.y()) < std::abs(b.y())))
      lead = i;
  }
  const double t0 = 10.0;
  const auto vc_at = [](double t) {
    VcState v;
    v.position = {1.5 * t, 0.0, 1.2};
    v.velocity = {1.5, 0.0, 0.0};
    return v;
  };
  KeepOut drift;  // as Mission::drift_keep_out makes it, heard last 0.1 s ago
  drift.t0 = t0 - 0.1;
  drift.center = vc_at(drift.t0).pose() * slots[lead].offset;
  drift.velocity = {1.5, 0.0, 0.0};
  drift.radius = 0.6;
  drift.growth = 0.15;
  drift.fall_at = drift.t0 + 2.0;
  drift.until = drift.down_at() + 1.0;
  TransitionRequest others;
  others.t_start = t0;
  others.d_min = 0.5;
  others.vc_at = vc_at;
  others.keep_outs = {drift};
  for (std::size_t i = 0; i < n; ++i) {
    if (i != lead) others.from.push_back(SlotState::at_rest(slots[i]));
  }
  TransitionLimits lim;
  lim.max_relative_speed = 3.0;
  lim.max_relative_accel = 4.8;
  lim.max_duration = 6.0;
  std::size_t moved = 0;
  for (auto _ : state) {
    const auto away = make_way_slots(others);
    if (!away) {
      state.SkipWithError("nobody in the way");
      break;
    }
    TransitionRequest req;
    req.t_start = t0;
    req.d_min = 0.55;
    req.keep_assignment = true;
    std::size_t j = 0;
    for (std::size_t i = 0; i < n; ++i) {
      req.from.push_back(SlotState::at_rest(slots[i]));
      req.to.push_back(i == lead ? slots[i] : (*away)[j++]);
    }
    auto plan = plan_transition(req, lim);
    if (!plan) {
      state.SkipWithError(plan.error().c_str());
      break;
    }
    moved = 0;
    for (std::size_t i = 0; i < n; ++i)
      moved += (plan->targets()[i].offset - slots[i].offset).norm() > 1e-9 ? 1 : 0;
    benchmark::DoNotOptimize(plan->duration());
  }
  state.counters["moved"] = static_cast<double>(moved);
}
BENCHMARK(Brace)->Arg(12)->Arg(50)->Arg(100)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
