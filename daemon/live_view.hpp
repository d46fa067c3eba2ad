#pragma once
// What the live view (docs/live-view.md) is sent: a scene once (drones, pads, the arena,
// the VC's path) and a frame at web.rate_hz. The live ones come from the Station
// (Station::view_scene, view_frame); the replayer's from a recording, in the same shape, so
// one page shows both.

#include <nlohmann/json.hpp>

#include "config/flight_config.hpp"
#include "daemon/recording_reader.hpp"
#include "formation/arena.hpp"

namespace flockd::daemon {

// {"min", "max", "polygon", "margin", "default", "obstacles": [...]}; infinite walls (an
// arena without them) are null.
nlohmann::json arena_json(const formation::ArenaSpec& arena);

// The replayer's scene: the recording's drones, its VC path (at most kViewPathPoints) and
// duration; with the flight's config, its arena, pads and d_min too (else null).
nlohmann::json replay_scene(const Recording& recording, const config::FlightConfig* config);
// A frame of tick: positions and references exactly as recorded.
nlohmann::json replay_frame(const Recording& recording, const RecordedTick& tick);

constexpr std::size_t kViewPathPoints = 400;

}  // namespace flockd::daemon
