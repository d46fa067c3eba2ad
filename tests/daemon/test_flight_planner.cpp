#include <doctest/doctest.h>

#include <sstream>
#include <string>

#include "config/config_loader.hpp"
#include "daemon/flight_planner.hpp"

using namespace flockd;

namespace {

config::FlightConfig demo() {
  auto cfg = config::load_config(FLOCKD_SOURCE_DIR "/config/examples/demo.yaml");
  REQUIRE_MESSAGE(cfg.has_value(), config::to_string(cfg.error()));
  return *cfg;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

}  // namespace

TEST_SUITE("flight_planner") {
  TEST_CASE("the demo plan is feasible and keeps d_min") {
    const auto cfg = demo();
    auto flight = daemon::plan_flight(cfg);
    REQUIRE_MESSAGE(flight.has_value(), (flight ? "" : flight.error()));
    CHECK(flight->report.feasible);
    CHECK(flight->report.min_separation >= cfg.formation.limits.d_min);
    CHECK(flight->plan.duration() > flight->plan.trajectory().duration());
    CHECK(flight->report.peak_speed.size() == cfg.drones.size());
  }

  TEST_CASE("the CSV has one row per drone per tick with the documented header") {
    const auto cfg = demo();
    auto flight = daemon::plan_flight(cfg);
    REQUIRE(flight.has_value());
    std::stringstream csv;
    const auto rows = daemon::write_csv(csv, cfg, flight->plan);
    std::string line;
    std::getline(csv, line);
    CHECK(line == "t,drone,x,y,z,yaw,vx,vy,vz,ax,ay,az");
    const double dt = 1.0 / cfg.stream.rate_hz;
    const auto ticks = static_cast<std::size_t>(std::ceil(flight->plan.duration() / dt - 1e-9)) + 1;
    CHECK(rows == ticks * cfg.drones.size());

    std::size_t count = 0;
    double last_t = -1.0;
    while (std::getline(csv, line)) {
      const auto f = split(line);
      REQUIRE(f.size() == 12);
      const double t = std::stod(f[0]);
      CHECK(t >= last_t);
      last_t = t;
      const std::size_t drone = count % cfg.drones.size();
      CHECK(f[1] == cfg.drones[drone].name);
      if (count < cfg.drones.size()) {
        // First tick: on the ground at the initial positions.
        CHECK(std::stod(f[2]) == doctest::Approx(cfg.drones[drone].initial_position.x()));
        CHECK(std::stod(f[3]) == doctest::Approx(cfg.drones[drone].initial_position.y()));
        CHECK(std::stod(f[4]) == doctest::Approx(cfg.drones[drone].initial_position.z()));
      }
      ++count;
    }
    CHECK(count == rows);
    CHECK(last_t == doctest::Approx(flight->plan.duration()));
  }

  TEST_CASE("at the start of the flight every drone is at sigma_VC(0) * G_i") {
    const auto cfg = demo();
    auto flight = daemon::plan_flight(cfg);
    REQUIRE(flight.has_value());
    const auto& plan = flight->plan;
    std::vector<formation::Reference> refs(plan.drones());
    plan.sample(plan.t_fly(), refs);
    const auto vc = plan.trajectory().sample(0.0).pose();
    for (std::size_t i = 0; i < refs.size(); ++i) {
      const formation::Vec3 expected = vc * plan.slots()[i].offset;
      CHECK((refs[i].position - expected).norm() < 1e-6);
    }
  }

  // Was a bug: "infeasible: drones 0 and 1 come 0.000 m apart": the dry run landed the two
  // layers straight down, stacked drones on one spot.
  TEST_CASE("paper-12's plan is feasible: every drone lands on its own pad, never below d_min") {
    auto cfg = config::load_config(FLOCKD_SOURCE_DIR "/config/examples/paper-12.yaml");
    REQUIRE_MESSAGE(cfg.has_value(), config::to_string(cfg.error()));
    auto flight = daemon::plan_flight(*cfg);
    REQUIRE_MESSAGE(flight.has_value(), (flight ? "" : flight.error()));
    CAPTURE(flight->report.reason);
    CHECK(flight->report.feasible);
    CHECK(flight->report.min_separation >= cfg->formation.limits.d_min);
    const auto& plan = flight->plan;
    std::vector<formation::Reference> refs(plan.drones());
    plan.sample(plan.duration(), refs);
    for (std::size_t i = 0; i < refs.size(); ++i) {
      CAPTURE(cfg->drones[i].name);
      CHECK((refs[i].position - cfg->drones[i].initial_position).norm() < 1e-9);
    }
    std::stringstream out;
    daemon::print_summary(out, *cfg, *flight);
    CHECK(out.str().find("feasible: yes") != std::string::npos);
    CHECK(out.str().find("(home: to the pads in ") != std::string::npos);
  }

  TEST_CASE("a plan that cannot be made says why") {
    auto cfg = demo();
    cfg.mission.transition.max_duration = 0.5;  // assembly cannot fit
    auto flight = daemon::plan_flight(cfg);
    REQUIRE_FALSE(flight.has_value());
    CHECK(flight.error().find("assembly") != std::string::npos);
  }

  TEST_CASE("the dry run lands as configured: in place, or on the pads") {
    auto cfg = demo();
    cfg.mission.landing = formation::LandingMode::in_place;
    auto flight = daemon::plan_flight(cfg);
    REQUIRE(flight.has_value());
    CHECK(flight->plan.landings().front().mode() == formation::LandingMode::in_place);
    cfg.mission.landing = formation::LandingMode::pads;
    for (std::size_t i = 0; i < cfg.drones.size(); ++i) {
      cfg.drones[i].landing_pad = formation::Vec3(1.0, 3.0 + static_cast<double>(i), 0.0);
    }
    flight = daemon::plan_flight(cfg);
    REQUIRE_MESSAGE(flight.has_value(), (flight ? "" : flight.error()));
    CHECK(flight->report.feasible);
    std::vector<formation::Reference> refs(flight->plan.drones());
    flight->plan.sample(flight->plan.duration(), refs);
    for (std::size_t i = 0; i < refs.size(); ++i) {
      CHECK((refs[i].position - *cfg.drones[i].landing_pad).norm() < 1e-9);
    }
  }
}
