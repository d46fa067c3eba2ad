#pragma once
// Reads back what the Recorder wrote (recorder.hpp's CSV), for the replayer (flockd-view):
// one tick per mission time, the VC's row and every drone's. Compact, because a 10-minute
// flight of 50 drones at 100 Hz is three million rows: a row's role and link are indices
// into one table of labels.

#include <array>
#include <cstdint>
#include <istream>
#include <optional>
#include <string>
#include <vector>

#include "base/result.hpp"

namespace flockd::daemon {

struct RecordedDrone {
  std::uint16_t drone = 0;  // index into Recording::drones
  std::uint8_t role = 0;    // index into Recording::labels
  std::uint8_t link = 0;
  std::array<double, 3> reference{};
  std::optional<std::array<double, 3>> position;
  std::optional<double> vbat;
};

struct RecordedTick {
  double t = 0.0;
  std::uint8_t state = 0;  // index into Recording::labels
  std::array<double, 3> vc{};
  double vc_yaw = 0.0;  // rad
  std::vector<RecordedDrone> drones;
};

struct Recording {
  std::vector<std::string> drones;  // names, in order of first appearance
  std::vector<std::string> labels;  // states, roles and links
  std::vector<RecordedTick> ticks;  // by t, ascending
  // A last line that was not whole (the flight ended mid-write), dropped: "file:line: why";
  // empty when every line was read.
  std::string dropped_last_line;
  double duration() const { return ticks.empty() ? 0.0 : ticks.back().t; }
};

// `source` names the input in errors: "flight.csv:12: ...". A row before the first VC row,
// a wrong column count, a number that does not parse (or a t that is not finite), a line
// over 4096 characters, a t that goes backwards: an error, except on the last line, which
// a crash can leave half-written: dropped and said in dropped_last_line. The whole
// recording is held in memory (about 80 bytes a drone row: 250 MB for ten minutes of 50
// drones at 100 Hz).
Result<Recording> read_recording(std::istream& in, const std::string& source);

// The tick shown at t: the last one with tick.t <= t (the first when t is before it);
// nullptr for an empty recording.
const RecordedTick* tick_at(const Recording& recording, double t);

}  // namespace flockd::daemon
