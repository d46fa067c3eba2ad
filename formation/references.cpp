#include "formation/references.hpp"

#include <cassert>

namespace flockd::formation {

namespace {

// The VC's rotation and rates, worked out once per tick rather than once per drone.
struct VcFrame {
  explicit VcFrame(const VcState& state)
      : vc(state), c(std::cos(state.yaw)), s(std::sin(state.yaw)), yaw(wrap_angle(state.yaw)) {}
  Vec3 rotate(const Vec3& v) const { return {c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z()}; }
  const VcState& vc;
  double c, s, yaw;
};

// w = (0, 0, wz): the cross products written out.
inline Vec3 cross_z(double wz, const Vec3& r) {
  return {-wz * r.y(), wz * r.x(), 0.0};
}

inline Reference reference_in(const VcFrame& f, const SlotState& slot) {
  const VcState& vc = f.vc;
  const Vec3 r = f.rotate(slot.offset);
  const Vec3 w_r = cross_z(vc.yaw_rate, r);
  Reference out;
  out.position = vc.position + r;
  out.velocity = vc.velocity + w_r;
  const double w = vc.yaw_rate, al = vc.yaw_accel;
  out.acceleration = vc.acceleration + cross_z(al, r) + cross_z(w, w_r);
  const Vec3 w_w_r = cross_z(w, w_r);
  out.jerk =
      vc.jerk + cross_z(vc.yaw_jerk, r) + 3.0 * cross_z(w, cross_z(al, r)) + cross_z(w, w_w_r);
  if (!slot.velocity.isZero(0.0) || !slot.acceleration.isZero(0.0) || !slot.jerk.isZero(0.0)) {
    const Vec3 rd = f.rotate(slot.velocity);
    const Vec3 rdd = f.rotate(slot.acceleration);
    const Vec3 w_rd = cross_z(w, rd);
    out.velocity += rd;
    out.acceleration += 2.0 * w_rd + rdd;
    out.jerk += f.rotate(slot.jerk) + 3.0 * cross_z(w, rdd) + 3.0 * cross_z(al, rd) +
                3.0 * cross_z(w, w_rd);
  }
  // Both angles are within (-pi, pi]: one correction wraps the sum.
  const bool wrapped = slot.yaw <= kPi && slot.yaw > -kPi;
  double yaw = f.yaw + (wrapped ? slot.yaw : wrap_angle(slot.yaw));
  if (yaw > kPi) yaw -= 2.0 * kPi;
  if (yaw <= -kPi) yaw += 2.0 * kPi;
  out.yaw = yaw;
  out.yaw_rate = vc.yaw_rate + slot.yaw_rate;
  return out;
}

}  // namespace

Reference reference_for(const VcState& vc, const SlotState& slot) {
  return reference_in(VcFrame(vc), slot);
}

void compute_references(const VcState& vc, std::span<const SlotState> slots,
                        std::span<Reference> out) {
  assert(slots.size() == out.size());
  const VcFrame frame(vc);
  for (std::size_t i = 0; i < slots.size(); ++i) out[i] = reference_in(frame, slots[i]);
}

}  // namespace flockd::formation
