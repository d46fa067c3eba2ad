#include "sim/controller/pid_axis.hpp"

#include <cmath>
#include <stdexcept>

#include "sim/controller/firmware_types.hpp"

namespace flockd::sim {

LowPass2::LowPass2(float sample_rate_hz, float cutoff_hz) {
  // Butterworth (Q = 1/sqrt(2), hence the cos(pi/4)) prewarped at the cutoff.
  const float ohm = std::tan(pi_f / (sample_rate_hz / cutoff_hz));
  const float root2_ohm = 2.0f * std::cos(pi_f / 4.0f) * ohm;
  const float c = 1.0f + root2_ohm + ohm * ohm;
  b0_ = ohm * ohm / c;
  b1_ = 2.0f * b0_;
  b2_ = b0_;
  a1_ = 2.0f * (ohm * ohm - 1.0f) / c;
  a2_ = (1.0f - root2_ohm + ohm * ohm) / c;
}

float LowPass2::apply(float sample) {
  float w0 = sample - delay1_ * a1_ - delay2_ * a2_;
  if (!std::isfinite(w0)) w0 = sample;  // one bad sample must not poison the delay line
  const float out = w0 * b0_ + delay1_ * b1_ + delay2_ * b2_;
  delay2_ = delay1_;
  delay1_ = w0;
  return out;
}

PidAxis::PidAxis(const PidConfig& config, float desired) : config_(config), desired_(desired) {
  if (!(config.dt > 0.0f)) throw std::invalid_argument("pid axis: dt must be > 0");
  if (config.derivative_filter) {
    if (!(config.cutoff_hz > 0.0f && config.cutoff_hz < config.sample_rate_hz / 2.0f)) {
      throw std::invalid_argument("pid axis: filter cutoff must be in (0, sample rate / 2)");
    }
    filter_ = LowPass2(config.sample_rate_hz, config.cutoff_hz);
  }
}

float PidAxis::update(float measured, bool update_error) {
  const PidGains& g = config_.gains;
  if (update_error) error_ = desired_ - measured;

  terms_.p = g.kp * error_;

  const float raw_derivative = -(measured - previous_measured_) / config_.dt;
  derivative_ = config_.derivative_filter ? filter_.apply(raw_derivative) : raw_derivative;
  if (std::isnan(derivative_)) derivative_ = 0.0f;
  terms_.d = g.kd * derivative_;

  integral_ += error_ * config_.dt;
  if (config_.integral_limit != 0.0f) {
    integral_ = constrain(integral_, -config_.integral_limit, config_.integral_limit);
  }
  terms_.i = g.ki * integral_;

  terms_.ff = g.kff * desired_;

  float output = terms_.p + terms_.d + terms_.i + terms_.ff;
  if (config_.output_limit != 0.0f) {
    output = constrain(output, -config_.output_limit, config_.output_limit);
  }
  previous_measured_ = measured;
  return output;
}

void PidAxis::reset() {
  error_ = 0.0f;
  previous_measured_ = 0.0f;
  integral_ = 0.0f;
  derivative_ = 0.0f;
}

}  // namespace flockd::sim
