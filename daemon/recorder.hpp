#pragma once
// The flight recorder: every tick as CSV rows, one for the VC and one per drone, flushed at
// least every flush_interval (so a crash loses at most that much; the file is written with
// stdio and fflush, so what was flushed survives the process).
//
//   t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz,vbat
//   who = "vc" (x.. is the VC pose and velocity) or a drone's name (x.. its reference,
//   p.. its last known position and velocity, vbat its last battery voltage (pm.vbat, V),
//   each empty when unknown).

#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "base/result.hpp"
#include "formation/references.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::daemon {

class Recorder {
 public:
  static Result<std::unique_ptr<Recorder>> open(const std::string& path, double flush_interval_s);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  void vc(double t, std::string_view state, const formation::VcState& vc);
  void drone(double t, std::string_view name, std::string_view role, std::string_view link,
             const formation::Reference& reference, const std::optional<formation::Vec3>& position,
             const std::optional<formation::Vec3>& velocity,
             std::optional<double> vbat = std::nullopt);
  // Flushes when flush_interval has passed since the last flush (mission time t).
  void end_tick(double t);
  void flush();
  std::uint64_t rows() const { return rows_; }
  std::uint64_t write_errors() const { return errors_; }
  const std::string& path() const { return path_; }

 private:
  Recorder(std::FILE* f, std::string path, double flush_interval_s);
  void row(const char* line, int length);

  std::FILE* file_;
  std::string path_;
  double flush_interval_s_;
  double last_flush_ = 0.0;
  std::uint64_t rows_ = 0;
  std::uint64_t errors_ = 0;
};

}  // namespace flockd::daemon
