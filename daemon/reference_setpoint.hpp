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

// The reference dt later, extrapolated from its own derivatives (constant jerk and yaw
// rate): what stream.lookahead_s streams, so that a setpoint the drone holds until the
// next one (the firmware does not extrapolate) is right in the middle of that hold rather
// than at its start, and the radio's delay is made up for. The mission, its events and the
// metrics stay at the tick's time.
formation::Reference lead_reference(const formation::Reference& r, double dt);

// What is streamed for r: led by stream.lookahead_s, as stream.setpoint says.
Result<crtp::CrtpPacket> encode_streamed(const formation::Reference& r,
                                         const config::StreamConfig& stream);

}  // namespace flockd::daemon
