// The flight recorder's rows, compared with lines written out by hand from its header.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "daemon/recorder.hpp"

namespace {

using namespace flockd;

TEST_CASE("recorder: a VC row, a drone with position, velocity and battery, one with none") {
  char dir[] = "/tmp/flockd-recorder-XXXXXX";
  REQUIRE(::mkdtemp(dir) != nullptr);
  const std::string path = std::string(dir) + "/flight.csv";
  {
    auto r = daemon::Recorder::open(path, 0.5);
    REQUIRE(r.has_value());
    formation::VcState vc;
    vc.position = formation::Vec3(1.0, 2.0, 0.5);
    vc.yaw = 0.25;
    vc.velocity = formation::Vec3(0.5, 0.0, 0.0);
    (*r)->vc(1.0, "flying", vc);
    formation::Reference ref;
    ref.position = formation::Vec3(1.5, 2.0, 0.5);
    ref.velocity = formation::Vec3(0.5, 0.0, 0.0);
    (*r)->drone(1.0, "cf1", "member", "ok", ref, formation::Vec3(1.49, 2.01, 0.5),
                formation::Vec3(0.5, 0.0, 0.0), 3.912);
    (*r)->drone(1.0, "cf2", "lost", "lost", ref, std::nullopt, std::nullopt);
    CHECK((*r)->rows() == 4);
    CHECK((*r)->write_errors() == 0);
  }
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  CHECK(ss.str() ==
        "t,who,state,role,link,x,y,z,yaw,vx,vy,vz,px,py,pz,pvx,pvy,pvz,vbat\n"
        "1.000,vc,flying,,,1.0000,2.0000,0.5000,0.2500,0.5000,0.0000,0.0000,,,,,,,\n"
        "1.000,cf1,,member,ok,1.5000,2.0000,0.5000,0.0000,0.5000,0.0000,0.0000,1.4900,2.0100,"
        "0.5000,0.5000,0.0000,0.0000,3.912\n"
        "1.000,cf2,,lost,lost,1.5000,2.0000,0.5000,0.0000,0.5000,0.0000,0.0000,,,,,,,\n");
  std::remove(path.c_str());
  ::rmdir(dir);
}

}  // namespace
