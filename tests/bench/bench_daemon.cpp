// Daemon benchmarks: flockd flying 12 drones at 100 Hz on the mock radio, in real time.
// Each benchmark is one iteration of wall-clock time (a minute, or ten); the results are
// the counters, not the time.
//
//   BM_Daemon12Drones100Hz           spawns the real flockd binary (the honest one: the
//                                    whole daemon as shipped, control socket included, no
//                                    benchmark code in its process) and samples
//                                    /proc/<pid>/{stat,status,task/*/schedstat} once a
//                                    second from outside; SIGTERM at the end (it lands, then
//                                    exits) and reads its --report for the tick lateness.
//   BM_Daemon12Drones100HzInProcess  the same flight in this process (Station, MissionScript,
//                                    StationLoop on an io_context, no control socket), for
//                                    what the outside cannot see: missed ticks exactly, and
//                                    how long each tick takes (steady clock around it).
//   BM_Daemon12Drones10Minutes       as the first, 600 s: is resident memory flat? Only
//                                    registered with FLOCKD_BENCH_LONG=1 or a
//                                    --benchmark_filter naming it.
//   BM_Daemon12Drones100HzSimClock   where the CPU goes: the same flight on a simulated
//                                    clock, no waiting (compute of station and radio stack).
//   BM_MockSwarm12Drones             the 12 simulated Crazyflies alone (mock radio only).
//   BM_Mission12DronesFailureEvents  what a loss and a link back cost the loop thread, and
//                                    what the reshape's planning costs the ReshapeWorker.
//   BM_BareTimerLoop100Hz            what the machine gives: a bare 100 Hz loop on absolute
//                                    deadlines (clock_nanosleep, nothing else), the same
//                                    60 s, the same lateness histogram. Run next to the
//                                    others, it tells the VM's stalls from flockd's.
//
// The flight: 12 drones on 2 mock Crazyradio 2.0 (6 per dongle, each on its own channel),
// full-state setpoints at 100 Hz, telemetry log blocks every 20 ms, simulation.realtime:
// true; the script takes off, assembles a polygon of radius 1.5 m around the VC and flies a
// circle of radius 3 m (enough turns for the run); at the end SIGTERM lands it.
//
// Counters (ms, %, MB):
//   lat_p50_ms, lat_p99_ms, lat_max_ms   tick lateness (tick ran - its deadline), the
//                                        daemon's own histogram (10 us buckets, upper edge)
//   late_ticks     ticks more than one period late; missed_ticks: ticks skipped because the
//                  loop was more than a period behind (spawned: deadlines in the run minus
//                  ticks run, +-1)
//   cpu_pct        the whole process, % of one core, over the flight (from 5 s to the stop)
//   cpu_loop_pct   the loop thread alone (the station: main thread, tid == pid)
//   cpu_rest_pct   every other thread: the dongle workers, which also run the simulated
//                  Crazyflies' firmware and physics (mock radio only)
//   cpu_life_pct   the whole process over its whole life, start-up and landing included
//   rss_start_mb   resident memory 5 s in; rss_end_mb at the stop; rss_max_mb VmHWM
//   rss_growth_mb_min  least-squares slope of VmRSS from 10 s to the stop, MB per minute
//   sp_rate        acked setpoints per second per drone (100 = the radios keep up)
//   exchanges_s    radio exchanges per second, all dongles
//   invol_cs_s     involuntary context switches of the loop thread per second (preempted)
//   load_1m        the machine's 1-minute load average at the end (2 cores: > 2 is busy)
//   (in-process) tick_p50_us, tick_p99_us, tick_max_us: Station::tick + script + hook;
//   tick_cpu_pct: the time inside ticks, % of one core.
//
// Environment: FLOCKD_BENCH_SECONDS overrides every duration (a quick try);
// FLOCKD_BENCH_RADIOS (2, at most 3) the number of mock dongles; FLOCKD_BENCH_PRIORITY (0) the
// stream.priority (SCHED_FIFO, needs CAP_SYS_NICE); FLOCKD_BIN the flockd binary (default:
// the one built with this tree); FLOCKD_BENCH_TRACE=file.csv writes the 1 s samples of the
// spawned runs; FLOCKD_BENCH_KEEP=1 keeps the run's folder (config, logs, report).

#include <benchmark/benchmark.h>
#include <dirent.h>
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <boost/asio.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "config/config_loader.hpp"
#include "crtp/setpoint_codec.hpp"
#include "daemon/mission_script.hpp"
#include "daemon/station.hpp"
#include "daemon/station_loop.hpp"
#include "daemon/tick_stats.hpp"
#include "mocap/plain_udp_source.hpp"
#include "sim/radio_medium.hpp"
#include "sim/simulated_crazyflie.hpp"

extern char** environ;

namespace {

using namespace flockd;
using nlohmann::json;
using SteadyTime = std::chrono::steady_clock::time_point;

constexpr double kWarmup_s = 5.0;       // connect, TOC download, take-off begin
constexpr double kRssSlopeFrom_s = 10;  // RSS slope from here on
constexpr double kMaxExit_s = 120.0;    // after SIGTERM: landing, then exit

double env_double(const char* name, double fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const double d = std::strtod(v, &end);
  return end != v ? d : fallback;
}

double seconds_since(SteadyTime t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct Setup {
  int drones = 12;
  int radios = 2;
  double rate_hz = 100.0;
  double seconds = 60.0;
  int priority = 0;
  std::string socket_path;
  double formation_radius = 1.5;  // m: the polygon's (and d_max)
};

Setup make_setup(double seconds) {
  Setup s;
  s.seconds = env_double("FLOCKD_BENCH_SECONDS", seconds);
  // Channels 80, 90, 100: a Crazyradio 2.0 sends nothing above 100.
  s.radios = std::clamp(static_cast<int>(env_double("FLOCKD_BENCH_RADIOS", 2)), 1, 3);
  s.priority = static_cast<int>(env_double("FLOCKD_BENCH_PRIORITY", 0));
  return s;
}

// 12 drones on the ground in a 4 x 3 grid, 1 m apart; the script takes off, assembles a
// polygon and flies a circle long enough for the run.
std::string flight_yaml(const Setup& s) {
  constexpr double kCircleRadius = 3.0, kSpeed = 0.5;
  const double lap_s = 2.0 * std::numbers::pi * kCircleRadius / kSpeed;
  const int turns = static_cast<int>(std::ceil((s.seconds + 60.0) / lap_s));
  const int per_radio = (s.drones + s.radios - 1) / s.radios;
  std::ostringstream y;
  y << "stream: { rate_hz: " << s.rate_hz << ", setpoint: full_state, priority: " << s.priority
    << " }\n";
  y << "radios:\n";
  for (int r = 0; r < s.radios; ++r) y << "  - { id: " << r << ", driver: mock }\n";
  y << "drones:\n";
  for (int i = 0; i < s.drones; ++i) {
    const int radio = i / per_radio;
    char line[200];
    std::snprintf(line, sizeof line,
                  "  - { name: cf%d, uri: radio://%d/%d/2M/E7E7E7E7%02X, initial_position: [%.1f, "
                  "%.1f, 0] }\n",
                  i + 1, radio, 80 + 10 * radio, i + 1, (i % 4) - 1.5, (i / 4) - 1.0);
    y << line;
  }
  y << "formation: { shape: polygon, radius: " << s.formation_radius
    << ", d_max: " << s.formation_radius << ", d_min: 0.5 }\n";
  y << "trajectory:\n  max_speed: " << kSpeed
    << "\n  segments:\n    - circle: { radius: " << kCircleRadius << ", turns: " << turns << " }\n";
  y << "mission:\n  script: [takeoff, assemble, go]\n";
  y << "telemetry: { period_s: 0.02 }\n";
  if (!s.socket_path.empty()) y << "control: { socket: " << s.socket_path << " }\n";
  y << "simulation: { realtime: true, seed: 1 }\n";
  return y.str();
}

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

double load_1m() {
  double l = 0.0;
  std::istringstream(read_text("/proc/loadavg")) >> l;
  return l;
}

// "VmRSS:  1234 kB" -> 1234
long status_field(const std::string& status, const char* key) {
  const auto at = status.find(key);
  if (at == std::string::npos) return -1;
  return std::strtol(status.c_str() + at + std::strlen(key), nullptr, 10);
}

// utime + stime of /proc/<pid>/stat or /proc/<pid>/task/<tid>/stat, seconds.
std::optional<double> stat_cpu_s(const std::string& path) {
  const std::string s = read_text(path);
  const auto paren = s.rfind(')');
  if (paren == std::string::npos) return std::nullopt;
  std::istringstream in(s.substr(paren + 2));
  std::vector<std::string> f;
  for (std::string w; in >> w;) f.push_back(w);
  if (f.size() < 13) return std::nullopt;  // f[0] is field 3 (state): utime 14, stime 15
  const double tck = static_cast<double>(sysconf(_SC_CLK_TCK));
  return (std::stod(f[11]) + std::stod(f[12])) / tck;
}

// On-CPU time of a thread from schedstat (ns resolution), seconds.
std::optional<double> schedstat_s(const std::string& path) {
  std::istringstream in(read_text(path));
  double ns = 0;
  if (!(in >> ns)) return std::nullopt;
  return ns * 1e-9;
}

struct ProcSample {
  double t = 0;                   // since spawn, s
  double cpu_s = 0;               // the process
  double rss_mb = 0;              // VmRSS
  double hwm_mb = 0;              // VmHWM
  long invol_cs = 0;              // of the main thread
  std::map<int, double> threads;  // tid -> on-CPU s
};

std::optional<ProcSample> sample_proc(int pid, double t) {
  const std::string base = "/proc/" + std::to_string(pid);
  ProcSample p;
  p.t = t;
  auto cpu = stat_cpu_s(base + "/stat");
  if (!cpu) return std::nullopt;
  p.cpu_s = *cpu;
  const std::string status = read_text(base + "/status");
  p.rss_mb = static_cast<double>(status_field(status, "VmRSS:")) / 1024.0;
  p.hwm_mb = static_cast<double>(status_field(status, "VmHWM:")) / 1024.0;
  p.invol_cs = status_field(status, "nonvoluntary_ctxt_switches:");
  if (DIR* d = opendir((base + "/task").c_str())) {
    while (dirent* e = readdir(d)) {
      if (e->d_name[0] == '.') continue;
      const int tid = std::atoi(e->d_name);
      if (auto s = schedstat_s(base + "/task/" + e->d_name + "/schedstat")) {
        p.threads[tid] = *s;
      } else if (auto s2 = stat_cpu_s(base + "/task/" + e->d_name + "/stat")) {
        p.threads[tid] = *s2;
      }
    }
    closedir(d);
  }
  return p;
}

// Least-squares slope of y over x.
double slope(const std::vector<std::pair<double, double>>& xy) {
  if (xy.size() < 2) return 0.0;
  double sx = 0, sy = 0;
  for (const auto& [x, y] : xy) sx += x, sy += y;
  const double n = static_cast<double>(xy.size()), mx = sx / n, my = sy / n;
  double num = 0, den = 0;
  for (const auto& [x, y] : xy) num += (x - mx) * (y - my), den += (x - mx) * (x - mx);
  return den > 0 ? num / den : 0.0;
}

double rss_growth_mb_per_min(const std::vector<ProcSample>& samples, double stop_t) {
  std::vector<std::pair<double, double>> xy;
  for (const auto& s : samples) {
    if (s.t >= kRssSlopeFrom_s && s.t <= stop_t) xy.emplace_back(s.t, s.rss_mb);
  }
  return slope(xy) * 60.0;
}

bool reached_flying(const json& report) {
  for (const auto& e : report.value("events", json::array())) {
    if (e.value("kind", "") == "state" && e.value("to", "") == "flying") return true;
  }
  return false;
}

double setpoint_rate(const json& report, double flight_s, int drones) {
  double acked = 0;
  for (const auto& l : report.value("links", json::array()))
    acked += l.value("setpoints_acked", 0.0);
  return flight_s > 0 ? acked / flight_s / drones : 0.0;
}

std::string flockd_binary() {
  if (const char* b = std::getenv("FLOCKD_BIN"); b && *b) return b;
#ifdef FLOCKD_BINARY
  return FLOCKD_BINARY;
#else
  return "flockd";
#endif
}

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double process_cpu_s() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

void write_trace(const std::vector<ProcSample>& samples, int pid) {
  const char* path = std::getenv("FLOCKD_BENCH_TRACE");
  if (!path || !*path) return;
  std::ofstream f(path);
  f << "t,cpu_s,loop_cpu_s,rest_cpu_s,threads,rss_mb,hwm_mb\n";
  for (const auto& s : samples) {
    double loop = 0, rest = 0;
    for (const auto& [tid, cpu] : s.threads) (tid == pid ? loop : rest) += cpu;
    f << s.t << ',' << s.cpu_s << ',' << loop << ',' << rest << ',' << s.threads.size() << ','
      << s.rss_mb << ',' << s.hwm_mb << '\n';
  }
}

// Counters common to both ways of running: the daemon's report (lateness, setpoints).
void report_counters(benchmark::State& state, const json& report, const Setup& s) {
  const json& st = report["stream"];
  const json& lat = st["lateness_ms"];
  state.counters["lat_p50_ms"] = lat.value("p50", -1.0);
  state.counters["lat_p99_ms"] = lat.value("p99", -1.0);
  state.counters["lat_max_ms"] = lat.value("max", -1.0);
  state.counters["late_ticks"] = st.value("late_ticks", 0.0);
  state.counters["ticks"] = st.value("ticks", 0.0);
  state.counters["flew"] = reached_flying(report) ? 1 : 0;
  state.counters["sp_rate"] = setpoint_rate(report, report.value("duration_s", 0.0), s.drones);
  double sent = 0;
  for (const auto& l : report.value("links", json::array())) sent += l.value("sent", 0.0);
  const double d = report.value("duration_s", 0.0);
  state.counters["exchanges_s"] = d > 0 ? sent / d : 0.0;
}

// ---- The spawned daemon ----

void run_spawned(benchmark::State& state, double seconds) {
  Setup s = make_setup(seconds);
  char tmpl[] = "/tmp/flockd-bench-XXXXXX";
  if (!mkdtemp(tmpl)) {
    state.SkipWithError("mkdtemp failed");
    return;
  }
  const std::string dir = tmpl;
  s.socket_path = dir + "/control.sock";
  const std::string cfg_path = dir + "/flight.yaml";
  std::ofstream(cfg_path) << flight_yaml(s);
  const std::string report_path = dir + "/report.json";
  const std::string out_path = dir + "/stdout.log", err_path = dir + "/stderr.log";

  const std::string bin = flockd_binary();
  std::vector<std::string> args{bin, "--config", cfg_path, "--report", report_path};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::vector<ProcSample> samples;
  samples.reserve(static_cast<std::size_t>(s.seconds) + 8);
  double stop_t = 0.0, life_s = 0.0;
  rusage ru{};
  int wstatus = 0;
  pid_t pid = 0;
  for (auto _ : state) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const SteadyTime t0 = std::chrono::steady_clock::now();
    const int rc = posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) {
      state.SkipWithError(("cannot spawn " + bin + ": " + std::strerror(rc)).c_str());
      return;
    }
    bool exited_early = false;
    for (int k = 1; k < static_cast<int>(std::ceil(s.seconds)); ++k) {
      std::this_thread::sleep_until(t0 + std::chrono::seconds(k));
      if (waitpid(pid, &wstatus, WNOHANG) == pid) {
        exited_early = true;
        break;
      }
      if (auto p = sample_proc(pid, seconds_since(t0))) samples.push_back(std::move(*p));
    }
    if (exited_early) {
      state.SkipWithError(("flockd exited early: " + read_text(err_path).substr(0, 400)).c_str());
      return;
    }
    std::this_thread::sleep_until(t0 +
                                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                      std::chrono::duration<double>(s.seconds)));
    if (auto p = sample_proc(pid, seconds_since(t0))) samples.push_back(std::move(*p));
    stop_t = seconds_since(t0);
    kill(pid, SIGTERM);
    bool reaped = false;
    while (seconds_since(t0) < stop_t + kMaxExit_s) {
      if (wait4(pid, &wstatus, WNOHANG, &ru) == pid) {
        reaped = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (!reaped) {
      kill(pid, SIGKILL);
      wait4(pid, &wstatus, 0, &ru);
      state.SkipWithError("flockd did not exit within 120 s of SIGTERM");
      return;
    }
    life_s = seconds_since(t0);
  }
  write_trace(samples, pid);

  json report;
  try {
    report = json::parse(read_text(report_path));
  } catch (const std::exception& e) {
    state.SkipWithError(("no report: " + std::string(e.what())).c_str());
    return;
  }
  report_counters(state, report, s);
  // Ticks the loop skipped: every deadline of the run that has no tick (+-1).
  state.counters["missed_ticks"] =
      std::max(0.0, std::floor(report.value("duration_s", 0.0) * s.rate_hz) + 1.0 -
                        report["stream"].value("ticks", 0.0));

  // The flight window: from kWarmup_s to the stop.
  const auto first = std::find_if(samples.begin(), samples.end(),
                                  [](const ProcSample& p) { return p.t >= kWarmup_s; });
  if (first != samples.end() && samples.back().t > first->t) {
    const ProcSample& a = *first;
    const ProcSample& b = samples.back();
    const double w = b.t - a.t;
    double loop = 0, rest = 0;
    for (const auto& [tid, cpu] : b.threads) {
      const auto it = a.threads.find(tid);
      (tid == pid ? loop : rest) += cpu - (it == a.threads.end() ? 0.0 : it->second);
    }
    state.counters["cpu_pct"] = 100.0 * (b.cpu_s - a.cpu_s) / w;
    state.counters["cpu_loop_pct"] = 100.0 * loop / w;
    state.counters["cpu_rest_pct"] = 100.0 * rest / w;
    state.counters["threads"] = static_cast<double>(b.threads.size());
    state.counters["rss_start_mb"] = a.rss_mb;
    state.counters["invol_cs_s"] = static_cast<double>(b.invol_cs - a.invol_cs) / w;
  }
  if (!samples.empty()) {
    state.counters["rss_end_mb"] = samples.back().rss_mb;
    state.counters["rss_max_mb"] = samples.back().hwm_mb;
  }
  state.counters["rss_growth_mb_min"] = rss_growth_mb_per_min(samples, stop_t);
  const double life_cpu = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                          1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  state.counters["cpu_life_pct"] = life_s > 0 ? 100.0 * life_cpu / life_s : 0.0;
  state.counters["load_1m"] = load_1m();
  const bool ok = WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0;
  if (!ok) {
    state.SkipWithError(
        ("flockd exit status " + std::to_string(WEXITSTATUS(wstatus)) + " (see " + err_path + ")")
            .c_str());
  }
  if (ok && std::getenv("FLOCKD_BENCH_KEEP") == nullptr) {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
}

// ---- The same flight in this process ----

struct SelfSample {
  double t = 0, rss_mb = 0, hwm_mb = 0;
};

SelfSample sample_self(double t) {
  const std::string status = read_text("/proc/self/status");
  return {t, static_cast<double>(status_field(status, "VmRSS:")) / 1024.0,
          static_cast<double>(status_field(status, "VmHWM:")) / 1024.0};
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto rank =
      static_cast<std::size_t>(std::max(1.0, std::ceil(q * static_cast<double>(v.size()))));
  return v[std::min(rank, v.size()) - 1];
}

void run_in_process(benchmark::State& state, double seconds) {
  const Setup s = make_setup(seconds);
  auto cfg = config::load_config_from_string(flight_yaml(s), "bench_daemon.yaml");
  if (!cfg) {
    state.SkipWithError(config::to_string(cfg.error()).c_str());
    return;
  }
  spdlog::set_level(spdlog::level::warn);
  if (s.priority > 0) {
    sched_param p{};
    p.sched_priority = s.priority;
    if (sched_setscheduler(0, SCHED_FIFO, &p) != 0) {
      state.SkipWithError("SCHED_FIFO not permitted");
      return;
    }
  }
  std::vector<double> tick_us;
  tick_us.reserve(static_cast<std::size_t>((s.seconds + 120.0) * s.rate_hz));
  std::vector<SelfSample> rss;
  rss.reserve(static_cast<std::size_t>(s.seconds) + 200);
  json report;
  std::uint64_t missed = 0;
  int code = -1;
  // Window snapshots: [0] at kWarmup_s, [1] at the stop.
  double wall[2] = {0, 0}, proc[2] = {0, 0}, loop_cpu[2] = {0, 0}, ticks_s[2] = {0, 0};
  bool window_open = false;
  double in_ticks_s = 0.0;
  for (auto _ : state) {
    daemon::StationOptions so;
    so.simulated_clock = false;
    auto station = daemon::Station::create(*cfg, so);
    if (!station) {
      state.SkipWithError(station.error().c_str());
      return;
    }
    daemon::MissionScript script(cfg->mission.script);
    boost::asio::io_context io;
    daemon::LoopOptions lo;
    const SteadyTime t0 = std::chrono::steady_clock::now();
    double next_sample = 1.0;
    lo.after_tick = [&](const daemon::Station&, Nanos now) {
      const Nanos end =
          std::chrono::duration_cast<Nanos>(std::chrono::steady_clock::now().time_since_epoch());
      const double us = std::chrono::duration<double, std::micro>(end - now).count();
      tick_us.push_back(us);
      in_ticks_s += us * 1e-6;
      const double t = seconds_since(t0);
      if (!window_open && t >= kWarmup_s) {
        window_open = true;
        wall[0] = t, proc[0] = process_cpu_s(), loop_cpu[0] = thread_cpu_s();
        ticks_s[0] = in_ticks_s;
      }
      if (t >= next_sample) {
        next_sample += 1.0;
        rss.push_back(sample_self(t));
      }
    };
    daemon::StationLoop loop(**station, io, &script, lo);
    boost::asio::steady_timer stop(io);
    stop.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(s.seconds)));
    stop.async_wait([&](const boost::system::error_code& ec) {
      if (ec) return;
      const double t = seconds_since(t0);
      wall[1] = t, proc[1] = process_cpu_s(), loop_cpu[1] = thread_cpu_s();
      ticks_s[1] = in_ticks_s;
      rss.push_back(sample_self(t));
      loop.request_stop("benchmark");
    });
    code = loop.run();
    missed = loop.missed_ticks();
    report = (*station)->report();
  }
  if (s.priority > 0) {
    sched_param p{};
    sched_setscheduler(0, SCHED_OTHER, &p);
  }
  report_counters(state, report, s);
  state.counters["missed_ticks"] = static_cast<double>(missed);
  const double w = wall[1] - wall[0];
  if (window_open && w > 0) {
    state.counters["cpu_pct"] = 100.0 * (proc[1] - proc[0]) / w;
    state.counters["cpu_loop_pct"] = 100.0 * (loop_cpu[1] - loop_cpu[0]) / w;
    state.counters["cpu_rest_pct"] =
        100.0 * ((proc[1] - proc[0]) - (loop_cpu[1] - loop_cpu[0])) / w;
    state.counters["tick_cpu_pct"] = 100.0 * (ticks_s[1] - ticks_s[0]) / w;
  }
  state.counters["tick_p50_us"] = percentile(tick_us, 0.5);
  state.counters["tick_p99_us"] = percentile(tick_us, 0.99);
  state.counters["tick_max_us"] = percentile(tick_us, 1.0);
  std::vector<ProcSample> as_proc;
  for (const auto& r : rss) {
    ProcSample p;
    p.t = r.t, p.rss_mb = r.rss_mb, p.hwm_mb = r.hwm_mb;
    as_proc.push_back(p);
  }
  const auto first =
      std::find_if(rss.begin(), rss.end(), [](const SelfSample& p) { return p.t >= kWarmup_s; });
  if (first != rss.end()) state.counters["rss_start_mb"] = first->rss_mb;
  if (!rss.empty()) {
    state.counters["rss_end_mb"] = rss.back().rss_mb;
    state.counters["rss_max_mb"] = rss.back().hwm_mb;
  }
  state.counters["rss_growth_mb_min"] = rss_growth_mb_per_min(as_proc, wall[1]);
  state.counters["load_1m"] = load_1m();
  if (code != 0) state.SkipWithError("the loop ended with a non-zero status");
}

// The station of `cfg` on a SimulatedClock; null (the benchmark skipped, saying why) when it
// cannot be built.
std::unique_ptr<daemon::Station> simulated_station(benchmark::State& state,
                                                   const config::FlightConfig& cfg) {
  daemon::StationOptions so;
  so.simulated_clock = true;
  auto created = daemon::Station::create(cfg, so);
  if (!created) {
    state.SkipWithError(created.error().c_str());
    return nullptr;
  }
  return std::move(*created);
}

// ---- Where the CPU goes: the same flight on the simulated clock, and the swarm alone ----

// The flight of the benchmarks above on a SimulatedClock, as fast as it runs, on one
// thread, stepped as StationLoop steps it (radios to each deadline, then the tick, then the
// script): the compute of the station, the radio stack, the mock dongles and the simulated
// Crazyflies without any real-time waiting. Per simulated second, % of one core:
//   sim_cpu_pct    everything;  sim_tick_pct  Station::tick and the script;
//   sim_radio_pct  Station::advance_to: links, schedulers, driver, mock dongles, swarm.
void run_simulated_clock(benchmark::State& state, double seconds) {
  const Setup s = make_setup(seconds);
  auto cfg = config::load_config_from_string(flight_yaml(s), "bench_daemon.yaml");
  if (!cfg) {
    state.SkipWithError(config::to_string(cfg.error()).c_str());
    return;
  }
  spdlog::set_level(spdlog::level::warn);
  double tick_cpu = 0, radio_cpu = 0, mission_s = 0;
  json report;
  for (auto _ : state) {
    auto created = simulated_station(state, *cfg);
    if (!created) return;
    daemon::Station& st = *created;
    daemon::MissionScript script(cfg->mission.script);
    const Nanos period = from_seconds(st.period_s());
    st.start();
    bool landing = false;
    for (std::int64_t k = 0;; ++k) {
      const Nanos deadline = st.epoch() + period * k;
      const double c0 = thread_cpu_s();
      st.advance_to(deadline);
      const double c1 = thread_cpu_s();
      st.tick(deadline, st.clock().now());
      const double t = st.mission_time(deadline);
      if (!landing) script.tick(t, st);
      radio_cpu += c1 - c0;
      tick_cpu += thread_cpu_s() - c1;
      if (!landing && t >= s.seconds) {
        landing = true;
        (void)st.command("land", json::object(), daemon::CommandOrigin{"benchmark"});
      }
      if (landing && !daemon::is_airborne(st.mission().state())) break;
      if (t > s.seconds + 120.0) break;
    }
    st.shutdown();
    report = st.report();
    mission_s = report.value("duration_s", 0.0);
  }
  if (mission_s > 0) {
    state.counters["sim_cpu_pct"] = 100.0 * (tick_cpu + radio_cpu) / mission_s;
    state.counters["sim_tick_pct"] = 100.0 * tick_cpu / mission_s;
    state.counters["sim_radio_pct"] = 100.0 * radio_cpu / mission_s;
  }
  state.counters["mission_s"] = mission_s;
  report_counters(state, report, s);
}

// The 12 simulated Crazyflies alone (firmware at 1 kHz and physics), flying a hover at 1 m
// from position setpoints sent to each every 10 ms, advanced as the dongles advance them
// (before each radio exchange, ~1700 a second): the share of cpu_rest_pct that exists only
// because the drones are simulated in the process. swarm_cpu_pct: % of one core per
// simulated second; z_mean: their mean height at the end (they flew).
void BM_MockSwarm12Drones(benchmark::State& state) {
  constexpr int kDrones = 12;
  constexpr Nanos kExchange = std::chrono::microseconds(580);  // ~1700 exchanges/s
  const Nanos run = from_seconds(env_double("FLOCKD_BENCH_SECONDS", 60.0));
  double cpu = 0, z = 0;
  for (auto _ : state) {
    SimulatedClock clock;
    sim::RadioMedium medium(clock);
    for (int i = 0; i < kDrones; ++i) {
      sim::SimulatedCrazyflieConfig c;
      c.name = "cf" + std::to_string(i + 1);
      c.address = 0xE7E7E7E701ULL + static_cast<std::uint64_t>(i);
      c.seed = static_cast<std::uint64_t>(i + 1);
      c.initial_position = {static_cast<double>(i % 4), static_cast<double>(i / 4), 0.0};
      medium.add(c);
    }
    std::vector<std::vector<std::uint8_t>> wire(kDrones);
    for (int i = 0; i < kDrones; ++i) {
      crtp::PositionSetpoint sp;
      sp.position = {static_cast<float>(i % 4), static_cast<float>(i / 4), 1.0f};
      const auto w = crtp::encode_position_setpoint(sp).value().to_wire();
      wire[static_cast<std::size_t>(i)].assign(w.span().begin(), w.span().end());
    }
    const double c0 = thread_cpu_s();
    Nanos next_setpoint{0};
    std::size_t turn = 0;
    while (clock.now() < run) {
      clock.advance(kExchange);
      if (clock.now() >= next_setpoint) {
        // One packet per exchange, round robin; every drone gets one every 10 ms or so.
        next_setpoint += std::chrono::milliseconds(10) / kDrones;
        sim::AirPacket p;
        p.address = 0xE7E7E7E701ULL + turn;
        p.payload = wire[turn];
        (void)medium.transmit(p, nullptr);
        turn = (turn + 1) % kDrones;
      } else {
        medium.advance_to_now();
      }
    }
    cpu = thread_cpu_s() - c0;
    z = 0;
    for (int i = 0; i < kDrones; ++i) {
      z += medium.at(static_cast<std::size_t>(i)).snapshot().vehicle.position.z() / kDrones;
    }
  }
  state.counters["swarm_cpu_pct"] = 100.0 * cpu / to_seconds(run);
  state.counters["z_mean"] = z;
}

// Issue 13's scenario, config/examples/swarm-50.yaml (50 drones on 3 dongles, onboard, 100 Hz
// of poses, a drone dead mid-flight), on the simulated clock as StationLoop steps it. What
// the loop thread would pay in real time: Station::tick, the script and the pose input (the
// frames received and forwarded), thread CPU per tick (tick_p50_us, tick_p99_us, tick_max_us)
// and per simulated second (tick_cpu_pct, % of one core). sim_radio_pct is the radios' side with
// the 50 simulated Crazyflies, which in real time run on the dongles' threads and, for the
// simulation, in this process only.
void BM_Swarm50SimClock(benchmark::State& state) {
  const std::string path = std::string(FLOCKD_SOURCE_DIR) + "/config/examples/swarm-50.yaml";
  auto cfg = config::load_config(path);
  if (!cfg) {
    state.SkipWithError(("cannot load " + path).c_str());
    return;
  }
  spdlog::set_level(spdlog::level::warn);
  std::vector<double> tick_us;
  double tick_cpu = 0, radio_cpu = 0, mission_s = 0;
  bool completed = false;
  for (auto _ : state) {
    tick_us.clear();
    tick_cpu = radio_cpu = 0;
    auto created = simulated_station(state, *cfg);
    if (!created) return;
    daemon::Station& st = *created;
    daemon::MissionScript script(cfg->mission.script);
    // The mock mocap's frames come over loopback UDP to the plain pose input, as in flockd.
    boost::asio::io_context io;
    auto source = mocap::PlainUdpSource::open(
        io, cfg->positioning.mocap->listen, st.clock(),
        [&st](const mocap::PoseFrame& f, Nanos t) { st.on_pose_frame(f, t); });
    if (!source) {
      state.SkipWithError("cannot open the pose input");
      return;
    }
    st.set_mock_mocap_target((*source)->port());
    st.set_pose_source(source->get());
    const Nanos period = from_seconds(st.period_s());
    st.start();
    for (std::int64_t k = 0;; ++k) {
      const Nanos deadline = st.epoch() + period * k;
      double pose_cpu = 0.0;  // receiving and forwarding the frames: the loop thread's
      for (auto e = st.next_sim_event(); e && *e < deadline; e = st.next_sim_event()) {
        const double a = thread_cpu_s();
        st.advance_to(*e);
        const double b = thread_cpu_s();
        io.poll();
        pose_cpu += thread_cpu_s() - b;
        radio_cpu += b - a;
      }
      const double c0 = thread_cpu_s();
      st.advance_to(deadline);
      const double c1 = thread_cpu_s();
      io.poll();
      st.tick(deadline, st.clock().now());
      script.tick(st.mission_time(deadline), st);
      const double c2 = thread_cpu_s();
      radio_cpu += c1 - c0;
      tick_cpu += c2 - c1 + pose_cpu;
      tick_us.push_back((c2 - c1 + pose_cpu) * 1e6);
      if (tick_us.back() > 20000.0 && std::getenv("FLOCKD_BENCH_SLOW_TICKS")) {
        std::fprintf(stderr, "slow tick at t = %.3f s: %.1f ms (%s)\n", st.mission_time(deadline),
                     tick_us.back() / 1e3, daemon::to_string(st.mission().state()).data());
      }
      const double t = st.mission_time(deadline);
      if (script.done(st, t) || t > 300.0) break;
    }
    st.shutdown();
    const json report = st.report();
    mission_s = report.value("duration_s", 0.0);
    completed = report.value("completed", false);
  }
  std::sort(tick_us.begin(), tick_us.end());
  const auto pct = [&](double q) {
    return tick_us.empty() ? 0.0 : tick_us[static_cast<std::size_t>(q * (tick_us.size() - 1))];
  };
  state.counters["tick_p50_us"] = pct(0.5);
  state.counters["tick_p99_us"] = pct(0.99);
  state.counters["tick_max_us"] = tick_us.empty() ? 0.0 : tick_us.back();
  if (mission_s > 0) {
    state.counters["tick_cpu_pct"] = 100.0 * tick_cpu / mission_s;
    state.counters["sim_radio_pct"] = 100.0 * radio_cpu / mission_s;
  }
  state.counters["mission_s"] = mission_s;
  state.counters["completed"] = completed ? 1.0 : 0.0;
}

// What the loop thread pays for the events of a failure, 12 drones flying the circle
// (the Mission alone, ticked 100 times a second): the tick in which a member's link goes
// LOST (since reshapes are planned off the tick: detach and the job), the reshape's planning
// itself (plan_reshape, now on the ReshapeWorker; the same job planned `kPlans` times), and
// the tick in which a lost drone is heard again (its descent planned against the others).
// Counters in ms, medians over the iterations.
void BM_Mission12DronesFailureEvents(benchmark::State& state) {
  const Setup s = make_setup(60.0);
  auto cfg = config::load_config_from_string(flight_yaml(s), "bench_daemon.yaml");
  if (!cfg) {
    state.SkipWithError(config::to_string(cfg.error()).c_str());
    return;
  }
  using Clock = std::chrono::steady_clock;
  auto ms_since = [](Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  };
  std::vector<double> loss_tick, plan, back_tick;
  for (auto _ : state) {
    daemon::Mission m(*cfg);
    std::vector<daemon::DroneOutput> out(m.drones());
    double t = 0.0;
    auto tick_for = [&](double seconds) {
      for (const double end = t + seconds; t < end; t += 0.01) m.tick(t, out);
    };
    m.begin_connecting(t);
    m.connected(t, std::vector<bool>(m.drones(), true));
    (void)m.takeoff(t);
    tick_for(5.0);
    (void)m.assemble(t);
    tick_for(15.0);
    (void)m.go(t);
    tick_for(20.0);
    const auto lost = static_cast<std::size_t>(state.iterations() % m.drones());
    const formation::Vec3 where = out[lost].reference.position;
    auto t0 = Clock::now();
    m.on_link(t, lost, crtp::LinkHealth::lost, where);
    m.tick(t, out);
    loss_tick.push_back(ms_since(t0));
    auto job = m.take_reshape_job();
    if (!job) {
      state.SkipWithError("no reshape job after a loss");
      return;
    }
    constexpr int kPlans = 3;
    daemon::ReshapeOutcome outcome;
    for (int k = 0; k < kPlans; ++k) {
      t0 = Clock::now();
      outcome = daemon::plan_reshape(*job);
      plan.push_back(ms_since(t0));
    }
    m.reshape_planned(t, std::move(outcome));
    tick_for(1.0);
    t0 = Clock::now();
    m.on_link(t, lost, crtp::LinkHealth::ok, where);
    m.tick(t, out);
    back_tick.push_back(ms_since(t0));
    tick_for(1.0);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  auto max_of = [](const std::vector<double>& v) {
    return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end());
  };
  state.counters["loss_tick_ms"] = median(loss_tick);
  state.counters["loss_tick_max_ms"] = max_of(loss_tick);
  state.counters["plan_ms"] = median(plan);
  state.counters["plan_max_ms"] = max_of(plan);
  state.counters["link_back_tick_ms"] = median(back_tick);
  state.counters["link_back_tick_max_ms"] = max_of(back_tick);
}

// What the live view costs the loop thread (docs/live-view.md): one frame of 50 drones on 3
// dongles in flight (Station::view_frame, then serialised once, as WebServer::publish_frame
// does), beside the control socket's status of the same station. At 10 frames a second, a
// frame's time ×10 is the loop's share per second.
void BM_LiveViewFrame(benchmark::State& state, bool status) {
  Setup s = make_setup(20.0);
  s.drones = 50;
  s.radios = 3;
  s.formation_radius = 5.0;  // 50 slots 0.63 m apart
  s.rate_hz = 20.0;          // 17 drones a dongle: streamed at 100 Hz they do not fit (issue 13)
  auto cfg = config::load_config_from_string(flight_yaml(s), "bench_daemon.yaml");
  if (!cfg) {
    state.SkipWithError(config::to_string(cfg.error()).c_str());
    return;
  }
  spdlog::set_level(spdlog::level::warn);
  auto created = simulated_station(state, *cfg);
  if (!created) return;
  daemon::Station& st = *created;
  daemon::MissionScript script(cfg->mission.script);
  const Nanos period = from_seconds(st.period_s());
  st.start();
  // Off the ground, assembled and on the trajectory (or 60 s of mission: the counter says).
  for (std::int64_t k = 0; st.mission().state() != daemon::MissionState::flying &&
                           st.mission_time(st.epoch() + period * k) < 60.0;
       ++k) {
    const Nanos deadline = st.epoch() + period * k;
    st.advance_to(deadline);
    st.tick(deadline, st.clock().now());
    script.tick(st.mission_time(deadline), st);
  }
  std::size_t bytes = 0;
  for (auto _ : state) {
    const json j = status ? st.status() : st.view_frame(0);
    const std::string text = j.dump();
    bytes = text.size();
    benchmark::DoNotOptimize(text.data());
  }
  state.counters["bytes"] = static_cast<double>(bytes);
  state.counters["flying"] = st.mission().state() == daemon::MissionState::flying ? 1 : 0;
  state.counters["members"] = static_cast<double>(st.mission().members().size());
  st.shutdown();
}

void BM_BareTimerLoop100Hz(benchmark::State& state) {
  const double seconds = make_setup(60.0).seconds;
  const std::int64_t period = 10'000'000;  // ns
  daemon::LatenessHistogram lat;
  std::uint64_t late = 0;
  for (auto _ : state) {
    prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);  // as flockd's loop thread
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    std::int64_t next = now.tv_sec * 1'000'000'000LL + now.tv_nsec;
    const auto ticks = static_cast<std::int64_t>(seconds * 100.0);
    for (std::int64_t k = 0; k < ticks; ++k) {
      next += period;
      const timespec deadline{static_cast<time_t>(next / 1'000'000'000LL),
                              static_cast<long>(next % 1'000'000'000LL)};
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr);
      clock_gettime(CLOCK_MONOTONIC, &now);
      const std::int64_t l = now.tv_sec * 1'000'000'000LL + now.tv_nsec - next;
      lat.add(Nanos(l));
      late += l > period;
    }
  }
  state.counters["lat_p50_ms"] = to_seconds(lat.percentile(0.5)) * 1e3;
  state.counters["lat_p99_ms"] = to_seconds(lat.percentile(0.99)) * 1e3;
  state.counters["lat_max_ms"] = to_seconds(lat.max()) * 1e3;
  state.counters["late_ticks"] = static_cast<double>(late);
  state.counters["load_1m"] = load_1m();
}

void BM_Daemon12Drones100HzSimClock(benchmark::State& state) {
  run_simulated_clock(state, 60.0);
}

void BM_Daemon12Drones100Hz(benchmark::State& state) {
  run_spawned(state, 60.0);
}
void BM_Daemon12Drones100HzInProcess(benchmark::State& state) {
  run_in_process(state, 60.0);
}
void BM_Daemon12Drones10Minutes(benchmark::State& state) {
  run_spawned(state, 600.0);
}

}  // namespace

int main(int argc, char** argv) {
  bool long_run =
      std::getenv("FLOCKD_BENCH_LONG") && std::string(std::getenv("FLOCKD_BENCH_LONG")) == "1";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--benchmark_filter=", 0) == 0 && a.find("10Minutes") != std::string::npos) {
      long_run = true;
    }
  }
  benchmark::RegisterBenchmark("BM_Mission12DronesFailureEvents", BM_Mission12DronesFailureEvents)
      ->Iterations(12)
      ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_Swarm50SimClock", BM_Swarm50SimClock)
      ->Iterations(1)
      ->Repetitions(3)
      ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_LiveViewFrame50Drones", BM_LiveViewFrame, false)
      ->Unit(benchmark::kMicrosecond)
      ->Repetitions(3)
      ->ReportAggregatesOnly(true);
  benchmark::RegisterBenchmark("BM_StatusJson50Drones", BM_LiveViewFrame, true)
      ->Unit(benchmark::kMicrosecond)
      ->Repetitions(3)
      ->ReportAggregatesOnly(true);
  benchmark::RegisterBenchmark("BM_BareTimerLoop100Hz", BM_BareTimerLoop100Hz)
      ->Iterations(1)
      ->Unit(benchmark::kSecond)
      ->UseRealTime();
  benchmark::RegisterBenchmark("BM_Daemon12Drones100Hz", BM_Daemon12Drones100Hz)
      ->Iterations(1)
      ->Unit(benchmark::kSecond)
      ->UseRealTime();
  benchmark::RegisterBenchmark("BM_Daemon12Drones100HzInProcess", BM_Daemon12Drones100HzInProcess)
      ->Iterations(1)
      ->Unit(benchmark::kSecond)
      ->UseRealTime();
  benchmark::RegisterBenchmark("BM_Daemon12Drones100HzSimClock", BM_Daemon12Drones100HzSimClock)
      ->Iterations(1)
      ->Unit(benchmark::kSecond)
      ->UseRealTime();
  benchmark::RegisterBenchmark("BM_MockSwarm12Drones", BM_MockSwarm12Drones)
      ->Iterations(1)
      ->Unit(benchmark::kSecond)
      ->UseRealTime();
  if (long_run) {
    benchmark::RegisterBenchmark("BM_Daemon12Drones10Minutes", BM_Daemon12Drones10Minutes)
        ->Iterations(1)
        ->Unit(benchmark::kSecond)
        ->UseRealTime();
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
