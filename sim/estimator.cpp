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
  return {dynamics.estimate(), s.velocity, s.yaw};
}

Handling Estimator::on_localization(const crtp::CrtpPacket& p) {
  auto m = crtp::decode_localization(p);
  if (!m) return Handling::unsupported;
  if (const auto* position = std::get_if<crtp::ExtPosition>(&*m)) {
    external_position_ = vec(position->position);
  } else if (const auto* pose = std::get_if<crtp::ExtPose>(&*m)) {
    external_position_ = vec(pose->position);
  } else if (const auto* positions = std::get_if<std::vector<crtp::PackedPosition>>(&*m)) {
    for (const auto& i : *positions) {
      if (i.id == packed_id_) external_position_ = vec(i.position);
    }
  } else if (const auto* poses = std::get_if<std::vector<crtp::PackedPose>>(&*m)) {
    for (const auto& i : *poses) {
      if (i.id == packed_id_) external_position_ = vec(i.position);
    }
  }
  return Handling::handled;
}

}  // namespace flockd::sim
