#pragma once
// The simulated Crazyflie's state estimate (stateEstimate.*) and the external positions the
// localization service hands it. Models src/modules/src/estimator/estimator.c
// (stateEstimator, estimatorEnqueue) and, for the positions,
// src/modules/src/crtp_localization_service.c (extPositionHandler, extPoseHandler,
// extPosePackedHandler).
//
// The filter itself (the firmware's Kalman filter, sim/kalman_core.hpp) runs inside the
// dynamics' 1 kHz loop (SimulatedDynamics::run_estimator);
// this module hands it the external positions, with locSrv.extPosStdDev as their std, as
// extPositionHandler and extPoseHandler do (estimatorEnqueuePosition / estimatorEnqueuePose).
//
// Simplified: a pose's orientation is not fused (mm_pose.c is not modelled: the filter
// learns its attitude from the gyro and the positions alone), so locSrv.extQuatStdDev has
// no effect.

#include <Eigen/Core>
#include <cstdint>
#include <optional>

#include "crtp/packet.hpp"
#include "sim/dynamics.hpp"
#include "sim/packet_handling.hpp"

namespace flockd::sim {

struct StateEstimate {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // stateEstimate.x/y/z, m
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // stateEstimate.vx/vy/vz, m/s
  double yaw = 0.0;                                    // rad
};

class Estimator {
 public:
  // `packed_id`: the id this drone answers to in packed position and pose messages.
  explicit Estimator(std::uint8_t packed_id) : packed_id_(packed_id) {}

  StateEstimate estimate(const SimulatedDynamics& dynamics) const;

  // A localization port packet (not the supervisor requests it also carries); a position
  // for this drone is fused by `dynamics` with std `ext_pos_std_dev` (m).
  Handling on_localization(const crtp::CrtpPacket& p, SimulatedDynamics& dynamics,
                           double ext_pos_std_dev);
  const std::optional<Eigen::Vector3d>& external_position() const { return external_position_; }
  // A fresh boot forgets it.
  void reset() { external_position_.reset(); }

 private:
  std::uint8_t packed_id_;
  std::optional<Eigen::Vector3d> external_position_;  // the last one for this drone
};

}  // namespace flockd::sim
