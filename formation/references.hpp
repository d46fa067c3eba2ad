#pragma once
// References P_i(t) = sigma_VC(t) * G_i(t) with feed-forward from rigid-body kinematics:
//   p = p_VC + R r
//   v = v_VC + w x (R r) + R r'
//   a = a_VC + alpha x (R r) + w x (w x (R r)) + 2 w x (R r') + R r''
//   j = j_VC + R r''' + 3 w x R r'' + 3 alpha x R r' + 3 w x (w x R r') + alpha' x R r
//       + 3 w x (alpha x R r) + w x (w x (w x R r))       (w, alpha, alpha' along z)
// where r, r', r'' are the slot's offset and its rates in the VC frame (non-zero only
// while a transition moves the slot).

#include <span>

#include "formation/formation_shape.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::formation {

// A slot as it moves in the VC frame (a static slot has zero rates).
struct SlotState {
  Vec3 offset = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();
  double yaw = 0.0;
  double yaw_rate = 0.0;
  Vec3 jerk = Vec3::Zero();

  static SlotState at_rest(const Slot& s) {
    return {s.offset, Vec3::Zero(), Vec3::Zero(), s.yaw, 0.0, Vec3::Zero()};
  }
};

// One drone's reference in the world frame.
struct Reference {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();
  double yaw = 0.0;       // rad
  double yaw_rate = 0.0;  // rad/s
  // d(acceleration)/dt, m/s^3: the body rates' feed-forward (daemon/reference_setpoint).
  Vec3 jerk = Vec3::Zero();
};

Reference reference_for(const VcState& vc, const SlotState& slot);

// out.size() must equal slots.size(). Allocates nothing.
void compute_references(const VcState& vc, std::span<const SlotState> slots,
                        std::span<Reference> out);

}  // namespace flockd::formation
