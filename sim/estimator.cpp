#include "sim/estimator.hpp"

#include <variant>
#include <vector>

#include "crtp/localization_codec.hpp"

namespace flockd::sim {

namespace {

Eigen::Vector3d vec(const crtp::Vec3f& v) {
  return {v.x, v.y, v.z};
}

}  // namespace

StateEstimate Estimator::estimate(const SimulatedDynamics& dynamics) const {
  const auto& s = dynamics.state();
  return {dynamics.estimate(), dynamics.velocity_estimate(), s.yaw};
}

Handling Estimator::on_localization(const crtp::CrtpPacket& p, SimulatedDynamics& dynamics,
                                    double ext_pos_std_dev) {
  auto m = crtp::decode_localization(p);
  if (!m) return Handling::unsupported;
  bool fresh = false;
  const auto take = [&](const crtp::Vec3f& v) {
    external_position_ = vec(v);
    fresh = true;
  };
  if (const auto* position = std::get_if<crtp::ExtPosition>(&*m)) {
    take(position->position);
  } else if (const auto* pose = std::get_if<crtp::ExtPose>(&*m)) {
    take(pose->position);
  } else if (const auto* positions = std::get_if<std::vector<crtp::PackedPosition>>(&*m)) {
    for (const auto& i : *positions) {
      if (i.id == packed_id_) take(i.position);
    }
  } else if (const auto* poses = std::get_if<std::vector<crtp::PackedPose>>(&*m)) {
    for (const auto& i : *poses) {
      if (i.id == packed_id_) take(i.position);
    }
  }
  if (fresh) dynamics.fuse_external_position(*external_position_, ext_pos_std_dev);
  return Handling::handled;
}

}  // namespace flockd::sim
