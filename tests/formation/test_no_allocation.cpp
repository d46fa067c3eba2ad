// The per-tick paths allocate nothing: sampling sigma_VC, computing references, sampling a
// transition and a flight plan. Counted by tests/support/alloc_counter (operator new).
#include <doctest/doctest.h>

#include <vector>

#include "formation/flight_plan.hpp"
#include "formation/references.hpp"
#include "formation/transition.hpp"
#include "formation/vc_trajectory.hpp"
#include "tests/support/alloc_counter.hpp"

using namespace flockd::formation;

TEST_SUITE("no_allocation") {
  TEST_CASE("a tick's work allocates nothing") {
    TrajectorySpec spec;
    spec.start = Vec3(0, 0, 1);
    spec.segments = {ArcSegment{3.0, kPi, 0.5}};
    const auto traj = VcTrajectory::build(spec).value();
    ShapeSpec shape;
    shape.side = 2.0;
    const FormationShape fs(shape, {0.5, std::nullopt});
    const auto four = fs.slots(4).value();
    TransitionRequest req;
    for (std::size_t i = 0; i < 3; ++i) req.from.push_back(SlotState::at_rest(four[i]));
    req.to = fs.slots(3).value();
    req.t_start = 2.0;
    const auto transition = plan_transition(req, TransitionLimits{}).value();

    FlightPlanSpec fps;
    fps.initial_positions = {Vec3(0, -1, 0), Vec3(0, 0, 0), Vec3(0, 1, 0)};
    fps.shape = shape;
    fps.limits = {0.5, std::nullopt};
    fps.trajectory = spec;
    const auto plan = FlightPlan::build(fps).value();

    std::vector<SlotState> slots(3);
    std::vector<Reference> refs(3);
    const long before = flockd::testing::heap_allocations();
    for (int k = 0; k < 500; ++k) {
      const double t = 0.01 * k;
      const VcState vc = traj.sample(t);
      transition.sample_all(t, slots);
      compute_references(vc, slots, refs);
      plan.sample(t * 10.0, refs);
    }
    CHECK(flockd::testing::heap_allocations() - before == 0);
    // The counter itself works: a vector's growth is counted.
    const long probe = flockd::testing::heap_allocations();
    std::vector<int> grow(16);
    CHECK(flockd::testing::heap_allocations() - probe >= 1);
  }
}
