#pragma once
// One PID axis as the Crazyflie firmware computes it, with its derivative low-pass filter.
//
// Models crazyflie-firmware 6a4d2d00 (CrazySim sitl-release, April 2024):
//   src/utils/src/pid.c     pidInit, pidUpdate, pidReset, pidSetError, pidSetDesired,
//                           pidSetIntegralLimit, filterReset
//   src/utils/src/filter.c  lpf2pInit, lpf2pSetCutoffFreq, lpf2pApply (2-pole Butterworth)
//
// What pidUpdate does, in order: error = desired - measured (unless the caller set it);
// P = kp * error; D = kd * -(measured - previous measured) / dt, through the filter when
// enabled, 0 if NaN (derivative on the measurement, so a setpoint step does not kick it,
// but the first update after a reset does: the previous measurement is then 0);
// integral += error * dt, clamped to +-integral_limit (the integral itself, not ki times
// it; 0 means no limit); I = ki * integral; FF = kff * desired; output = P + D + I + FF
// clamped to +-output_limit (0 means none).
//
// Simplified: the Kconfig option CONTROLLER_PID_FILTER_ALL (filter the whole output, off
// by default and in SITL) is not modeled.

namespace flockd::sim {

// lpf2pData: second-order Butterworth low-pass, bilinear transform.
class LowPass2 {
 public:
  LowPass2() = default;
  LowPass2(float sample_rate_hz, float cutoff_hz);
  float apply(float sample);

 private:
  float b0_ = 1.0f;
  float b1_ = 0.0f;
  float b2_ = 0.0f;
  float a1_ = 0.0f;
  float a2_ = 0.0f;
  float delay1_ = 0.0f;
  float delay2_ = 0.0f;
};

struct PidGains {
  float kp = 0.0f;
  float ki = 0.0f;
  float kd = 0.0f;
  float kff = 0.0f;
};

// pidInit's arguments plus the limits the callers set after it.
struct PidConfig {
  PidGains gains;
  float dt = 0.0f;                 // s between updates
  float integral_limit = 5000.0f;  // DEFAULT_PID_INTEGRATION_LIMIT; 0: none
  float output_limit = 0.0f;       // DEFAULT_PID_OUTPUT_LIMIT; 0: none
  bool derivative_filter = false;  // enableDFilter
  float sample_rate_hz = 0.0f;     // of the filter, the loop's rate
  float cutoff_hz = 0.0f;          // of the filter
};

// Contributions of the last update, as the firmware logs them (outP, outI, outD, outFF).
struct PidTerms {
  float p = 0.0f;
  float i = 0.0f;
  float d = 0.0f;
  float ff = 0.0f;
};

class PidAxis {
 public:
  // pidInit: clears the state and restarts the filter. Throws std::invalid_argument if dt
  // is not > 0, or the filter is enabled without a cutoff in (0, sample rate / 2).
  explicit PidAxis(const PidConfig& config, float desired = 0.0f);

  // pidUpdate. update_error false: use the error last given to set_error.
  float update(float measured, bool update_error = true);
  void set_desired(float desired) { desired_ = desired; }
  void set_error(float error) { error_ = error; }
  // pidReset: error, previous measurement, integral and derivative to 0. The filter keeps
  // its state, and the gains and limits stay.
  void reset();

  void set_gains(const PidGains& gains) { config_.gains = gains; }
  void set_output_limit(float limit) { config_.output_limit = limit; }
  void set_integral_limit(float limit) { config_.integral_limit = limit; }

  const PidConfig& config() const { return config_; }
  float desired() const { return desired_; }
  float error() const { return error_; }
  float integral() const { return integral_; }
  float derivative() const { return derivative_; }
  const PidTerms& terms() const { return terms_; }

 private:
  PidConfig config_;
  LowPass2 filter_;
  float desired_ = 0.0f;
  float error_ = 0.0f;
  float previous_measured_ = 0.0f;
  float integral_ = 0.0f;
  float derivative_ = 0.0f;
  PidTerms terms_;
};

}  // namespace flockd::sim
