#pragma once
// The simulated Crazyflie's state estimate (stateEstimate.*) and the external positions the
// localization service hands it. Models src/modules/src/estimator/estimator.c
// (stateEstimator, estimatorEnqueue) and, for the positions,
// src/modules/src/crtp_localization_service.c (extPositionHandler, extPoseHandler,
// extPosePackedHandler).
//
// Simplified: no Kalman filter. The estimate is the true state plus white position noise;
// the noise is drawn by the dynamics (sim/dynamics.hpp, SimulatedDynamics::estimate) at the
// position loop rate from its seeded generator, so seeded runs keep their sequence. External
// positions are kept (the last one for this drone) but not fused.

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

  // A localization port packet (not the supervisor requests it also carries).
  Handling on_localization(const crtp::CrtpPacket& p);
  const std::optional<Eigen::Vector3d>& external_position() const { return external_position_; }
  // A fresh boot forgets it.
  void reset() { external_position_.reset(); }

 private:
  std::uint8_t packed_id_;
  std::optional<Eigen::Vector3d> external_position_;  // last mocap position for this drone
};

}  // namespace flockd::sim
