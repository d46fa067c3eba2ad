#pragma once
// The simulated Crazyflie's trajectory evaluation, in float as the firmware computes it:
// poly4d pieces read from the trajectory memory while they play (the firmware points into
// the memory, so bytes rewritten during playback change the flight), and the compressed
// format's playhead. Models src/modules/src/pptraj.c (polyval, polyder, polystretchtime,
// polyreflect, polybezier, poly4d_eval, piecewise_eval, piecewise_eval_reversed,
// traj_eval_transform) and src/modules/src/pptraj_compressed.c, firmware 2026.08.
//
// Written again from the firmware's equations, apart from flockd's trajectory/ codecs: the
// simulated firmware must not share the code it checks.
//
// Where the firmware would read outside its 4096-byte memory (a definition past the end, a
// compressed walk with no end marker), it reads whatever RAM follows: the simulation cannot
// know that, so it makes the evaluation invalid (NaN), which the planner turns into
// plan_disable as the firmware does for any invalid evaluation.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "crtp/mem_codec.hpp"

namespace flockd::sim {

// TRAJECTORY_MEMORY_SIZE (crtp_commander_high_level.c), 4096 bytes.
using TrajectoryMemory = std::array<std::uint8_t, crtp::kTrajectoryMemorySize>;

// struct poly4d: x, y, z, yaw coefficients (ascending powers), the duration.
struct FwPoly4d {
  std::array<std::array<float, 8>, 4> p{};
  float duration = 0.0f;
};

// struct traj_eval. Invalid: a NaN position (traj_eval_invalid).
struct FwTrajEval {
  Eigen::Vector3f pos = Eigen::Vector3f::Zero();
  Eigen::Vector3f vel = Eigen::Vector3f::Zero();
  Eigen::Vector3f acc = Eigen::Vector3f::Zero();
  Eigen::Vector3f jerk = Eigen::Vector3f::Zero();
  Eigen::Vector3f omega = Eigen::Vector3f::Zero();
  float yaw = 0.0f;
  bool valid() const { return !pos.array().isNaN().any(); }
  static FwTrajEval invalid();
};

FwTrajEval poly4d_eval(const FwPoly4d& p, float t);

// math3d.h, in float: an angle into [-pi, pi), and the shortest turn from start to goal.
float normalize_radians(float r);
float shortest_signed_angle_radians(float start, float goal);

// The piece at `offset` as the firmware's pointer cast reads it; nullopt: past the memory.
std::optional<FwPoly4d> read_poly4d(const TrajectoryMemory& m, std::int64_t offset);

// struct piecewise_traj: a poly4d trajectory being played, its pieces in the memory.
struct FwPiecewise {
  float t_begin = 0.0f;  // s since boot
  float timescale = 1.0f;
  Eigen::Vector3f shift = Eigen::Vector3f::Zero();
  float shift_yaw = 0.0f;  // rad; the forward evaluation only
  std::uint32_t offset = 0;
  std::uint8_t n_pieces = 0;
};
FwTrajEval piecewise_eval(const TrajectoryMemory& m, const FwPiecewise& tr, float t);
FwTrajEval piecewise_eval_reversed(const TrajectoryMemory& m, const FwPiecewise& tr, float t);
// piecewise_is_finished; a trajectory that cannot be read counts as finished.
bool piecewise_is_finished(const TrajectoryMemory& m, const FwPiecewise& tr, float t);

// STORED_ANGLE_SCALE (pptraj_compressed.c): a stored yaw v is v / scale radians. 1800 / pi
// (tenths of a degree) since commit 7ce8c762 ("Fixed yaw stored angle scale", first in
// 2026.08-rc1); 0.1 before it, so a stored v was read as 10 v radians.
inline constexpr float kStoredAngleScale = 1800.0f / 3.14159265358979323846f;
inline constexpr float kStoredAngleScaleBefore2026_08 = 0.1f;
// The scale of a build by its firmware tag: a tag of 2026.08 or later (its pre-releases and
// the builds past them included) has the fix; any other, an older tag's " +N" builds
// included (they may or may not have it), the old scale.
float stored_angle_scale_of(std::string_view firmware_tag);

// struct piecewise_traj_compressed and its playhead.
class FwCompressed {
 public:
  // piecewise_compressed_load at `offset`: the start point, the first piece, the total
  // duration (walked to the end marker).
  void load(const TrajectoryMemory& m, std::uint32_t offset);
  // piecewise_compressed_eval: rewinds when t is before the current piece, advances piece
  // by piece past its end, evaluates and adds the shift.
  FwTrajEval eval(const TrajectoryMemory& m, float t);
  // piecewise_compressed_is_finished.
  bool is_finished(float t) const { return overran_ || (t - t_begin) >= duration_; }
  float duration() const { return duration_; }

  float t_begin = 0.0f;
  Eigen::Vector3f shift = Eigen::Vector3f::Zero();
  float stored_angle_scale = kStoredAngleScale;  // the build's (stored_angle_scale_of)

 private:
  void rewind(const TrajectoryMemory& m);
  void advance(const TrajectoryMemory& m);
  void update_piece(const TrajectoryMemory& m, const Eigen::Vector3f& pos, float yaw);

  std::uint32_t data_ = 0;                // the start point's offset
  std::optional<std::uint32_t> current_;  // the current piece's header; nullopt: past the end
  float t_begin_relative_ = 0.0f;         // the current piece's start, from t_begin
  FwPoly4d poly_;                         // the current piece as a polynomial
  float duration_ = 0.0f;
  bool overran_ = false;  // a read fell outside the memory
};

}  // namespace flockd::sim
