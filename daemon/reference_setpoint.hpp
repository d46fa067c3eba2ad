#pragma once
// A reference as the setpoint packet the config asks for: full-state (position, velocity,
// acceleration feed-forward, attitude from yaw, and the body rates its jerk and yaw rate
// call for, formation/body_rates.hpp) or position-only.

#include "base/result.hpp"
#include "config/flight_config.hpp"
#include "crtp/packet.hpp"
#include "formation/references.hpp"

namespace flockd::daemon {

Result<crtp::CrtpPacket> encode_reference(const formation::Reference& r, config::SetpointKind kind);

}  // namespace flockd::daemon
