// pid.c and filter.c worked by hand: pidUpdate's P, I (limit on the integral), D (on the
// measurement, through the 2-pole filter), FF, output limit; pidReset; pidSetError.
#include <doctest/doctest.h>

#include <stdexcept>

#include "sim/controller/pid_axis.hpp"

namespace {

using flockd::sim::LowPass2;
using flockd::sim::PidAxis;
using flockd::sim::PidConfig;
using flockd::sim::PidGains;

PidConfig config(PidGains g, float dt = 0.01f) {
  PidConfig c;
  c.gains = g;
  c.dt = dt;
  return c;
}

}  // namespace

TEST_CASE("pid axis: proportional term on desired - measured") {
  PidAxis pid(config({2.0f, 0.0f, 0.0f, 0.0f}));
  pid.set_desired(1.0f);
  // error 1 - 0.25 = 0.75; kp 2 -> 1.5
  CHECK(pid.update(0.25f) == doctest::Approx(1.5f));
  CHECK(pid.error() == doctest::Approx(0.75f));
  CHECK(pid.terms().p == doctest::Approx(1.5f));
}

TEST_CASE("pid axis: the integral accumulates error * dt; ki multiplies it") {
  PidAxis pid(config({0.0f, 0.5f, 0.0f, 0.0f}));
  pid.set_desired(1.0f);
  pid.update(0.0f);
  pid.update(0.0f);
  // three updates of error 1 at dt 0.01: integral 0.03; ki 0.5 -> 0.015
  CHECK(pid.update(0.0f) == doctest::Approx(0.015f).scale(0));
  CHECK(pid.integral() == doctest::Approx(0.03f).scale(0));
}

TEST_CASE("pid axis: the integral limit bounds the integral itself, not ki * integral") {
  PidConfig c = config({0.0f, 10.0f, 0.0f, 0.0f});
  c.integral_limit = 0.02f;
  PidAxis pid(c);
  pid.set_desired(1.0f);
  for (int i = 0; i < 2; ++i) pid.update(0.0f);
  // 0.01 + 0.01 + 0.01 = 0.03 -> clamped to 0.02; ki 10 -> 0.2 (not clamped to 0.02)
  CHECK(pid.update(0.0f) == doctest::Approx(0.2f));
  CHECK(pid.integral() == doctest::Approx(0.02f).scale(0));
  pid.set_desired(-1.0f);
  for (int i = 0; i < 10; ++i) pid.update(0.0f);
  // error -1 for 10 updates: 0.02 - 0.10 -> clamped to -0.02; ki 10 -> -0.2
  CHECK(pid.integral() == doctest::Approx(-0.02f).scale(0));
}

TEST_CASE("pid axis: integral limit 0 means no limit") {
  PidConfig c = config({0.0f, 1.0f, 0.0f, 0.0f}, 1.0f);
  c.integral_limit = 0.0f;
  PidAxis pid(c);
  pid.set_desired(6000.0f);
  // error 6000 * dt 1: integral 6000, past the default limit of 5000
  CHECK(pid.update(0.0f) == doctest::Approx(6000.0f));
}

TEST_CASE("pid axis: the default integral limit is 5000") {
  PidAxis pid(config({0.0f, 1.0f, 0.0f, 0.0f}, 1.0f));
  pid.set_desired(6000.0f);
  // 6000 * 1 -> clamped to DEFAULT_PID_INTEGRATION_LIMIT 5000
  CHECK(pid.update(0.0f) == doctest::Approx(5000.0f));
}

TEST_CASE("pid axis: the output limit clamps the sum both ways; 0 means none") {
  PidConfig c = config({10.0f, 0.0f, 0.0f, 0.0f});
  c.output_limit = 1.1f;
  PidAxis pid(c);
  pid.set_desired(1.0f);
  // 10 * 1 = 10 -> 1.1
  CHECK(pid.update(0.0f) == doctest::Approx(1.1f));
  pid.set_desired(-1.0f);
  // 10 * -1 = -10 -> -1.1
  CHECK(pid.update(0.0f) == doctest::Approx(-1.1f));
  pid.set_output_limit(0.0f);
  // no limit: -10
  CHECK(pid.update(0.0f) == doctest::Approx(-10.0f));
}

TEST_CASE("pid axis: derivative on the measurement, so a setpoint step does not kick it") {
  PidAxis pid(config({0.0f, 0.0f, 0.5f, 0.0f}));
  CHECK(pid.update(0.0f) == doctest::Approx(0.0f));  // measured 0, previous 0
  pid.set_desired(5.0f);
  CHECK(pid.update(0.0f) == doctest::Approx(0.0f));  // setpoint moved, measurement did not
  // -(0.1 - 0) / 0.01 = -10; kd 0.5 -> -5
  CHECK(pid.update(0.1f) == doctest::Approx(-5.0f));
  CHECK(pid.derivative() == doctest::Approx(-10.0f));
}

TEST_CASE("pid axis: reset clears error, integral and the previous measurement") {
  PidAxis pid(config({1.0f, 1.0f, 0.5f, 0.0f}));
  pid.set_desired(1.0f);
  pid.update(2.0f);
  pid.update(2.0f);
  pid.reset();
  CHECK(pid.integral() == 0.0f);
  CHECK(pid.error() == 0.0f);
  // After a reset the previous measurement is 0: measured 2 gives -(2 - 0) / 0.01 = -200,
  // kd 0.5 -> -100; P = 1 * (1 - 2) = -1; integral -1 * 0.01 -> I -0.01. Sum -101.01.
  CHECK(pid.update(2.0f) == doctest::Approx(-101.01f));
  CHECK(pid.config().gains.kp == 1.0f);  // the gains stay
}

TEST_CASE("pid axis: a set error is used when update_error is false") {
  PidAxis pid(config({6.0f, 0.0f, 0.0f, 0.0f}));
  pid.set_desired(100.0f);  // ignored for the error
  pid.set_error(-20.0f);
  // kp 6 * -20 = -120
  CHECK(pid.update(0.0f, false) == doctest::Approx(-120.0f));
}

TEST_CASE("pid axis: feed-forward is kff * desired") {
  PidAxis pid(config({0.0f, 0.0f, 0.0f, 0.5f}));
  pid.set_desired(3.0f);
  // 0.5 * 3 = 1.5, whatever the measurement
  CHECK(pid.update(10.0f) == doctest::Approx(1.5f));
}

TEST_CASE("low-pass: the 2-pole Butterworth at 100 Hz, cutoff 20 Hz") {
  // fr = 100 / 20 = 5; ohm = tan(pi / 5) = 0.7265425; c = 1 + 2 cos(pi/4) ohm + ohm^2
  // = 1 + 1.0274821 + 0.5278640 = 2.5553503; b0 = 0.5278640 / 2.5553503 = 0.2065721,
  // b1 = 0.4131442; a1 = 2 (0.5278640 - 1) / c = -0.3695274; a2 = (1 - 1.0274821
  // + 0.5278640) / c = 0.1958157.
  LowPass2 f(100.0f, 20.0f);
  // step of 1: w0 = 1, out = b0 = 0.2065721
  CHECK(f.apply(1.0f) == doctest::Approx(0.2065721f));
  // w0 = 1 - 1 * a1 = 1.3695274; out = 1.3695274 b0 + 1 b1 = 0.2829061 + 0.4131442
  CHECK(f.apply(1.0f) == doctest::Approx(0.6960503f));
  for (int i = 0; i < 100; ++i) f.apply(1.0f);
  // DC gain (b0 + b1 + b2) / (1 + a1 + a2) = 0.8262884 / 0.8262883 = 1
  CHECK(f.apply(1.0f) == doctest::Approx(1.0f));
}

TEST_CASE("pid axis: the filter acts on the derivative only") {
  PidConfig c = config({1.0f, 0.0f, 1.0f, 0.0f});
  c.derivative_filter = true;
  c.sample_rate_hz = 100.0f;
  c.cutoff_hz = 20.0f;
  PidAxis pid(c);
  // A ramp of 0.01 per update: raw derivative -(0.01) / 0.01 = -1 each time; filtered,
  // its first value is b0 * -1 = -0.2065721. P = 1 * (0 - 0.01) = -0.01, unfiltered.
  CHECK(pid.update(0.01f) == doctest::Approx(-0.2165721f));
  CHECK(pid.derivative() == doctest::Approx(-0.2065721f));
  // second: derivative -0.6960503 (as the step response above); P = -0.02
  CHECK(pid.update(0.02f) == doctest::Approx(-0.7160503f));
}

TEST_CASE("pid axis: invalid configurations are refused") {
  CHECK_THROWS_AS(PidAxis(config({1.0f, 0.0f, 0.0f, 0.0f}, 0.0f)), std::invalid_argument);
  PidConfig c = config({1.0f, 0.0f, 0.0f, 0.0f});
  c.derivative_filter = true;
  c.sample_rate_hz = 100.0f;
  c.cutoff_hz = 50.0f;  // Nyquist: tan(pi / 2) has no value
  CHECK_THROWS_AS(PidAxis{c}, std::invalid_argument);
  c.cutoff_hz = 0.0f;
  CHECK_THROWS_AS(PidAxis{c}, std::invalid_argument);
}
