// controller.c and stabilizer.c: stabilizer.controller 0 auto-select (PID), 1 PID,
// 2 Mellinger, 3 INDI, 4 Brescianini; 5 and up ignored; the parameter reads back the
// controller in use after the next stabilizer step.
#include <doctest/doctest.h>

#include "sim/controller/controller_select.hpp"
#include "tests/sim/controller/fixtures.hpp"

namespace {

using namespace flockd::sim;
using namespace flockd::sim::test;
using V3 = Eigen::Vector3f;
using doctest::Approx;

Control hover_step(Controller& c, StabilizerStep step = 10) {
  return c.update(position_setpoint(V3(0, 0, 1)), level_state(V3(0, 0, 1)), {}, step);
}

}  // namespace

TEST_CASE("select: starts with PID, the parameter reads 1") {
  Controller c;
  CHECK(c.type() == ControllerType::pid);
  CHECK(c.param() == 1);
  CHECK(c.modeled());
  // PID at hover: thrustBase 36000
  CHECK(hover_step(c).thrust == Approx(36000.0f));
}

TEST_CASE("select: a write takes effect at the next step") {
  Controller c;
  c.set_param(2);
  CHECK(c.param() == 2);
  CHECK(c.type() == ControllerType::pid);  // not yet
  // Mellinger at hover: 132000 * 0.027 * 9.81 = 34962.84
  CHECK(hover_step(c).thrust == Approx(34962.84f));
  CHECK(c.type() == ControllerType::mellinger);
  CHECK(c.param() == 2);
}

TEST_CASE("select: 0 auto-selects PID and reads back 1") {
  Controller c;
  c.set_param(2);
  hover_step(c);
  c.set_param(0);
  hover_step(c, 12);
  CHECK(c.type() == ControllerType::pid);
  CHECK(c.param() == 1);
}

TEST_CASE("select: out-of-range values change nothing and read back the controller in use") {
  Controller c;
  c.set_param(2);
  hover_step(c);
  for (const std::uint8_t v : {std::uint8_t{5}, std::uint8_t{6}, std::uint8_t{255}}) {
    c.set_param(v);
    CHECK(c.param() == v);
    hover_step(c, 12);
    CHECK(c.type() == ControllerType::mellinger);
    CHECK(c.param() == 2);
  }
}

TEST_CASE("select: INDI and Brescianini are selected as in the firmware, but not flown") {
  Controller c;
  c.set_param(3);
  const Control out = hover_step(c);
  CHECK(c.type() == ControllerType::indi);
  CHECK(c.param() == 3);
  CHECK_FALSE(c.modeled());
  CHECK(out.thrust == 0.0f);
  c.set_param(4);
  hover_step(c, 12);
  CHECK(c.type() == ControllerType::brescianini);
  CHECK_FALSE(c.modeled());
}

TEST_CASE("select: writing 0 while PID flies re-initializes its position loop") {
  Controller c;
  // z error 1 m at step 10: the z position integral is 1 * 0.01 = 0.01
  c.update(position_setpoint(V3(0, 0, 2)), level_state(V3(0, 0, 1)), {}, 10);
  CHECK(c.pid().position_pid(2).integral() == Approx(0.01f).scale(0));
  c.set_param(0);  // 0 != 1: controllerInit(0) runs
  c.update(position_setpoint(V3(0, 0, 2)), level_state(V3(0, 0, 1)), {}, 11);  // no loop runs
  CHECK(c.pid().position_pid(2).integral() == 0.0f);
  c.set_param(1);  // the same as in use: nothing runs
  c.update(position_setpoint(V3(0, 0, 2)), level_state(V3(0, 0, 1)), {}, 20);
  c.update(position_setpoint(V3(0, 0, 2)), level_state(V3(0, 0, 1)), {}, 21);
  CHECK(c.pid().position_pid(2).integral() == Approx(0.01f).scale(0));
}

TEST_CASE("select: each controller keeps its own state across a switch") {
  Controller c;
  c.set_param(2);
  c.update(position_setpoint(V3(0, 0, 2)), level_state(V3(0, 0, 1)), {}, 2);
  // Mellinger's z integral: 1 * 0.002
  CHECK(c.mellinger().position_integral().z() == Approx(0.002f).scale(0));
  c.set_param(1);
  hover_step(c, 12);
  CHECK(c.type() == ControllerType::pid);
  CHECK(c.mellinger().position_integral().z() == Approx(0.002f).scale(0));
  // back to Mellinger: its init clears the integrals
  c.set_param(2);
  hover_step(c, 13);
  CHECK(c.mellinger().position_integral().z() == 0.0f);
}

TEST_CASE("select: a Kconfig-forced controller replaces every valid selection") {
  ControllerConfig config;
  config.forced = ControllerType::mellinger;
  Controller c(config);
  CHECK(c.type() == ControllerType::mellinger);
  CHECK(c.param() == 2);
  c.set_param(1);
  hover_step(c);
  CHECK(c.type() == ControllerType::mellinger);
  CHECK(c.param() == 2);
}

TEST_CASE("select: names") {
  CHECK(to_string(ControllerType::auto_select) == "auto_select");
  CHECK(to_string(ControllerType::pid) == "pid");
  CHECK(to_string(ControllerType::mellinger) == "mellinger");
  CHECK(to_string(ControllerType::indi) == "indi");
  CHECK(to_string(ControllerType::brescianini) == "brescianini");
  CHECK(firmware_name(ControllerType::auto_select) == "None");
  CHECK(firmware_name(ControllerType::pid) == "PID");
  CHECK(firmware_name(ControllerType::mellinger) == "Mellinger");
  CHECK(to_string(StabMode::disable) == "disable");
  CHECK(to_string(StabMode::absolute) == "absolute");
  CHECK(to_string(StabMode::velocity) == "velocity");
}
