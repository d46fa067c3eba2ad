// The flockd binary's command line: exit statuses and messages.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

struct Run {
  int status = -1;
  std::string output;  // stdout and stderr
};

Run run(const std::string& args) {
  const std::string cmd = std::string(FLOCKD_EXE) + " " + args + " 2>&1";
  Run r;
  FILE* p = popen(cmd.c_str(), "r");
  REQUIRE(p != nullptr);
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.output += buf.data();
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::string temp_file(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "flockd-cli-test";
  std::filesystem::create_directories(dir);
  const auto path = dir / name;
  std::ofstream(path) << text;
  return path.string();
}

const std::string kDemo = FLOCKD_SOURCE_DIR "/config/examples/demo.yaml";

}  // namespace

TEST_SUITE("flockd_cli") {
  TEST_CASE("--check-config accepts the demo") {
    const auto r = run("--config " + kDemo + " --check-config");
    CHECK(r.status == 0);
    CHECK(r.output.find("ok") != std::string::npos);
  }

  // The demo's three flown as a column 0.8 m apart at up to 1.5 m/s round its loop: 1.5 x
  // 0.3 + 0.6 = 1.05 m needed, more on the loop's outside; --check-config still passes it
  // (exit 0) and warns, naming the pair.
  TEST_CASE("--check-config warns about a column tighter than the loss rule") {
    const auto r = run("--config " + kDemo +
                       " --set formation.shape=line --set formation.axis=longitudinal"
                       " --set formation.spacing=0.8 --set trajectory.max_speed=1.5"
                       " --check-config");
    CHECK(r.status == 0);
    CHECK(r.output.find("warning: a loss ahead may not be avoidable: cf") != std::string::npos);
    CHECK(r.output.find(" trails cf") != std::string::npos);
    CHECK(r.output.find("trail by more than 1.0") != std::string::npos);
    const auto ok = run("--config " + kDemo + " --check-config");
    CHECK(ok.output.find("warning: a loss") == std::string::npos);
  }

  TEST_CASE("a bad config exits 78 naming file:line:col") {
    const auto path = temp_file("bad.yaml",
                                "drones:\n"
                                "  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701 }\n"
                                "trajectory:\n"
                                "  waypoints: [[0, 0, 1], [5, 0, 1]]\n"
                                "  max_sped: 1.0\n");
    const auto r = run("--config " + path + " --check-config");
    CHECK(r.status == 78);
    CHECK(r.output.find(path + ":5:3:") != std::string::npos);
    CHECK(r.output.find("max_sped") != std::string::npos);
  }

  TEST_CASE("--dry-run --out writes the CSV and exits 0") {
    const auto out = std::filesystem::temp_directory_path() / "flockd-cli-test" / "plan.csv";
    std::filesystem::create_directories(out.parent_path());
    std::filesystem::remove(out);
    const auto r = run("--config " + kDemo + " --dry-run --out " + out.string());
    CHECK(r.status == 0);
    CHECK(r.output.find("feasible: yes") != std::string::npos);
    std::ifstream in(out);
    std::string header;
    std::getline(in, header);
    CHECK(header == "t,drone,x,y,z,yaw,vx,vy,vz,ax,ay,az");
  }

  TEST_CASE("--set overrides reach the plan") {
    const auto slow = run("--config " + kDemo + " --dry-run");
    const auto fast = run("--config " + kDemo + " --dry-run --set trajectory.max_speed=1.0");
    REQUIRE(slow.status == 0);
    REQUIRE(fast.status == 0);
    auto duration = [](const std::string& s) {
      const auto at = s.find("duration ");
      REQUIRE(at != std::string::npos);
      return std::stod(s.substr(at + 9));
    };
    CHECK(duration(fast.output) < duration(slow.output));
  }

  TEST_CASE("an infeasible plan exits 1 and says why") {
    const auto r =
        run("--config " + kDemo + " --dry-run --set mission.transition.max_duration=0.5");
    CHECK(r.status == 1);
    CHECK(r.output.find("no feasible plan") != std::string::npos);
  }

  TEST_CASE("--simulate flies the plan on the mock radio and prints the metrics") {
    const auto r = run("--config " + kDemo + " --simulate");
    CHECK(r.status == 0);
    CHECK(r.output.find("feasible: yes") != std::string::npos);
    CHECK(r.output.find("simulated flight on the mock radio") != std::string::npos);
    CHECK(r.output.find("ref. error") != std::string::npos);
  }

  TEST_CASE("--capture writes every radio exchange, and flockd-capture reads them all") {
    const auto dir = std::filesystem::temp_directory_path() / "flockd-cli-test";
    std::filesystem::create_directories(dir);
    const auto cap = dir / "flight.jsonl";
    std::filesystem::remove(cap);
    const auto r = run("--config " + kDemo + " --simulate --capture " + cap.string());
    CHECK(r.status == 0);
    CHECK(r.output.find("radio exchanges to") != std::string::npos);
    std::ifstream in(cap);
    std::string line;
    std::size_t lines = 0, setpoints = 0;
    while (std::getline(in, line)) {
      ++lines;
      // Full-state setpoints: port 7 channel 0, type 6, with the safelink bits anywhere.
      if (line.find("\"tx\":\"7") != std::string::npos) ++setpoints;
    }
    CHECK(lines > 10000);  // 3 drones x 100 Hz x 48 s, plus polls and the handshake
    CHECK(setpoints > 3 * 4000);
    const std::string tool = std::filesystem::path(FLOCKD_EXE).parent_path() / "flockd-capture";
    FILE* p = popen((tool + " " + cap.string() + " > /dev/null 2>&1").c_str(), "r");
    REQUIRE(p != nullptr);
    const int st = pclose(p);
    CHECK(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == 0);  // every line is a capture record
  }

  TEST_CASE("a simulated-clock mission without --exit-when-done is a usage error") {
    // Only mock radios and simulation.realtime false: nobody could steer it from the socket.
    const auto r = run("--config " + kDemo);
    CHECK(r.status == 64);
    CHECK(r.output.find("--exit-when-done") != std::string::npos);
  }

  TEST_CASE("the demo mission flies, loses a drone, reshapes, lands, and exits 0") {
    const auto r = run("--config " + kDemo + " --exit-when-done -q");
    CHECK(r.status == 0);
    CHECK(r.output.find("flight completed") != std::string::npos);
    CHECK(r.output.find("formation reshaped") != std::string::npos);
  }

  TEST_CASE("--exit-when-done without a script is a usage error") {
    const auto r = run("--config " + kDemo + " --exit-when-done --set mission.script=[]");
    CHECK(r.status == 64);
    CHECK(r.output.find("mission.script") != std::string::npos);
  }

  TEST_CASE("a malformed --set is a usage error") {
    const auto r = run("--config " + kDemo + " --dry-run --set nonsense");
    CHECK(r.status == 64);
  }
}
