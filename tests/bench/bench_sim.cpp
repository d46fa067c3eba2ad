// Simulator benchmarks: what one simulated Crazyflie costs the machine that flies a swarm
// of them (every test and demo flight runs the simulated firmware at 1 kHz a drone).
//   KalmanSecond   one simulated second of the onboard estimator (estimator_kalman.c's
//                  loop): 1000 process-noise steps, 100 predictions, 100 mocap positions
//                  (three scalar updates each) and the finalize after each: the time is
//                  what one drone-second of the estimator costs.

#include <benchmark/benchmark.h>

#include "sim/kalman_core.hpp"

namespace {

using flockd::sim::KalmanCore;

void KalmanSecond(benchmark::State& state) {
  KalmanCore filter;
  const Eigen::Vector3d hover_accelerometer(0.0, 0.0, 9.81);
  const Eigen::Vector3d gyro(0.01, -0.02, 0.005);
  int tick = 0;
  for (auto _ : state) {
    for (int i = 0; i < 1000; ++i, ++tick) {
      if (tick % 10 == 9) filter.predict(hover_accelerometer, gyro, 0.01, true);
      filter.add_process_noise(0.001);
      if (tick % 10 == 4) {
        // A mocap position a few millimetres off, so every update moves the filter.
        const double wobble = 0.003 * static_cast<double>((tick / 10) % 7 - 3);
        filter.update_position(Eigen::Vector3d(wobble, -wobble, 1.0 + wobble), 0.001);
      }
      filter.finalize();
    }
    benchmark::DoNotOptimize(filter.state().data());
  }
}
BENCHMARK(KalmanSecond)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
