// Reading a recording back (flockd-view): rows written out by hand in the Recorder's format
// (its header, daemon/recorder.hpp), and what the replayer's frame shows of them.
#include <doctest/doctest.h>

#include <sstream>
#include <string>

#include "daemon/live_view.hpp"
#include "daemon/recording_reader.hpp"

namespace {

using namespace flockd;

const char* kTwoTicks =
    "t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz,vbat\n"
    "1.000,vc,flying,,,1.0000,2.0000,0.5000,0.2500,0.5000,0.0000,0.0000,,,,,,,\n"
    "1.000,cf1,,member,ok,1.5000,2.0000,0.5000,0.0000,0.5000,0.0000,0.0000,1.4900,2.0100,"
    "0.5000,0.5000,0.0000,0.0000,3.912\n"
    "1.000,cf2,,member,ok,0.5000,2.0000,0.5000,0.0000,0.5000,0.0000,0.0000,0.5100,1.9900,"
    "0.5000,0.5000,0.0000,0.0000,\n"
    "1.010,vc,flying,,,1.0050,2.0000,0.5000,0.2500,0.5000,0.0000,0.0000,,,,,,,\n"
    "1.010,cf1,,member,ok,1.5050,2.0000,0.5000,0.0000,0.5000,0.0000,0.0000,1.4950,2.0100,"
    "0.5000,0.5000,0.0000,0.0000,3.911\n"
    "1.010,cf2,,lost,lost,0.5050,2.0000,0.5000,0.0000,0.5000,0.0000,0.0000,,,,,,,\n";

daemon::Recording read(const std::string& text) {
  std::istringstream in(text);
  auto r = daemon::read_recording(in, "flight.csv");
  REQUIRE(r.has_value());
  return std::move(*r);
}

std::string error_of(const std::string& text) {
  std::istringstream in(text);
  auto r = daemon::read_recording(in, "flight.csv");
  REQUIRE_FALSE(r.has_value());
  return r.error();
}

TEST_CASE("recording: ticks, drones, labels and the values as written") {
  const auto r = read(kTwoTicks);
  REQUIRE(r.ticks.size() == 2);
  CHECK(r.drones == std::vector<std::string>{"cf1", "cf2"});
  CHECK(r.duration() == 1.01);
  const auto& second = r.ticks[1];
  CHECK(second.vc[0] == 1.005);
  CHECK(second.vc_yaw == 0.25);
  REQUIRE(second.drones.size() == 2);
  CHECK(r.labels[second.drones[1].role] == "lost");
  CHECK(r.labels[second.drones[1].link] == "lost");
  CHECK_FALSE(second.drones[1].position.has_value());
  CHECK(second.drones[0].position->at(0) == 1.495);
  CHECK(*second.drones[0].vbat == 3.911);
  CHECK_FALSE(r.ticks[0].drones[1].vbat.has_value());
}

TEST_CASE("recording: the tick shown at t is the last one at or before it") {
  const auto r = read(kTwoTicks);
  CHECK(daemon::tick_at(r, 0.0) == &r.ticks[0]);  // before the first: the first
  CHECK(daemon::tick_at(r, 1.0) == &r.ticks[0]);
  CHECK(daemon::tick_at(r, 1.009) == &r.ticks[0]);
  CHECK(daemon::tick_at(r, 1.01) == &r.ticks[1]);
  CHECK(daemon::tick_at(r, 99.0) == &r.ticks[1]);
  CHECK(daemon::tick_at(daemon::Recording{}, 1.0) == nullptr);
}

TEST_CASE("recording: the replayer's frame holds the rows' numbers") {
  const auto r = read(kTwoTicks);
  const auto f = daemon::replay_frame(r, r.ticks[1]);
  CHECK(f["t"] == 1.01);
  CHECK(f["vc"]["p"] == nlohmann::json::array({1.005, 2.0, 0.5}));
  CHECK(f["vc"]["yaw"].get<double>() == doctest::Approx(0.25 * 180.0 / 3.141592653589793));
  REQUIRE(f["drones"].size() == 2);
  CHECK(f["drones"][0]["name"] == "cf1");
  CHECK(f["drones"][0]["p"] == nlohmann::json::array({1.495, 2.01, 0.5}));
  CHECK(f["drones"][0]["ref"] == nlohmann::json::array({1.505, 2.0, 0.5}));
  CHECK(f["drones"][1]["p"].is_null());
  CHECK(f["drones"][1]["role"] == "lost");
  const auto scene = daemon::replay_scene(r, nullptr);
  CHECK(scene["duration"] == 1.01);
  CHECK(scene["drones"].size() == 2);
  CHECK(scene["vc_path"].size() == 2);
  CHECK(scene["arena"].is_null());
}

TEST_CASE("recording: what is not a recording is refused with its line") {
  const std::string header = "t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz,vbat\n";
  CHECK(error_of(header + "1.000,cf1,,member,ok,1,2,3,0,0,0,0,,,,,,,\n") ==
        "flight.csv:2: a drone's row before the first VC row");
  CHECK(error_of(header + "1.000,vc,flying,,,1,2,3\n") == "flight.csv:2: 8 columns, not 19");
  CHECK(error_of(header + "x,vc,flying,,,1,2,3,0,0,0,0,,,,,,,\n") ==
        "flight.csv:2: t 'x' is not a number");
  CHECK(error_of(header + "2.000,vc,flying,,,1,2,3,0,0,0,0,,,,,,,\n" +
                 "1.000,vc,flying,,,1,2,3,0,0,0,0,,,,,,,\n") == "flight.csv:3: t goes backwards");
  CHECK(error_of(header + "1.000,vc,flying,,,1,2,3,0,0,0,0,,,,,,,\n" +
                 "1.500,cf1,,member,ok,1,2,3,0,0,0,0,,,,,,,\n") ==
        "flight.csv:3: a drone's row at another t than its VC row");
  CHECK(error_of(header + "1.000,vc,flying,,,1,nan?,3,0,0,0,0,,,,,,,\n") ==
        "flight.csv:2: x, y or z is not a number");
  CHECK(error_of(header + "inf,vc,flying,,,1,2,3,0,0,0,0,,,,,,,\n") ==
        "flight.csv:2: t 'inf' is not a number");
  CHECK(error_of(header + std::string(5000, ',') + "\n") ==
        "flight.csv:2: a line of 5000 characters");
}

TEST_CASE("recording: a last line cut short (a crash mid-write) is dropped and said") {
  const std::string cut = std::string(kTwoTicks) + "1.020,vc,flying,,,1.0100,2.00";
  const auto r = read(cut);
  CHECK(r.ticks.size() == 2);
  CHECK(r.dropped_last_line == "flight.csv:8: 7 columns, not 19");
  CHECK(read(kTwoTicks).dropped_last_line.empty());
  // The same line anywhere but last is an error: that file is not a recording.
  CHECK(error_of(std::string(kTwoTicks) + "1.020,vc,flying,,,1.0100,2.00\n" + kTwoTicks) ==
        "flight.csv:8: 7 columns, not 19");
}

}  // namespace
