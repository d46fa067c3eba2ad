#include "daemon/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

namespace flockd::daemon {

using nlohmann::json;

namespace {

// Every run's samples pooled (weighted by their count): the mean and standard deviation
// over all ten flights, as the paper reports them; and the spread of the runs' means.
struct Acc {
  double n_total = 0, sum = 0, sum_sq = 0;  // sample count, sum of x, sum of x^2
  double sum_mean = 0, sum_sq_mean = 0;
  int runs = 0;
  void add(const json& s) {
    if (!s.is_object()) return;
    const double m = s.value("mean", 0.0), sd = s.value("std", 0.0);
    const double n = std::max(1.0, s.value("n", 1.0));
    n_total += n;
    sum += n * m;
    sum_sq += n * (sd * sd + m * m);
    sum_mean += m;
    sum_sq_mean += m * m;
    ++runs;
  }
  json result() const {
    if (runs == 0) return nullptr;
    const double mean = sum / n_total;
    const double var = std::max(0.0, sum_sq / n_total - mean * mean);
    const double mean_of_means = sum_mean / runs;
    const double var_means = std::max(0.0, sum_sq_mean / runs - mean_of_means * mean_of_means);
    return {{"mean", mean},
            {"std", std::sqrt(var)},
            {"std_of_means", std::sqrt(var_means)},
            {"runs", runs}};
  }
};

std::string pm(const json& s) {
  if (!s.is_object()) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3f ± %.3f", s.value("mean", 0.0), s.value("std", 0.0));
  return buf;
}

// ", members within 0.10 m of their slots 1.41 s after it (0.05 m: 1.62 s)", or why not.
std::string settle_text(const json& rs) {
  if (!rs.contains("settled_0_10_s")) return "";
  char buf[512];
  const json& loose = rs["settled_0_10_s"];
  if (!loose.is_number()) {
    std::snprintf(buf, sizeof buf, ", members never within 0.10 m of their slots (%s)",
                  rs["settled_reason"].is_string() ? rs["settled_reason"].get<std::string>().c_str()
                                                   : "no reason");
    return buf;
  }
  char tight[32] = "never";
  if (rs["settled_0_05_s"].is_number()) {
    std::snprintf(tight, sizeof tight, "%.2f s", rs["settled_0_05_s"].get<double>());
  }
  std::snprintf(buf, sizeof buf,
                ", members within 0.10 m of their slots %.2f s after it (0.05 m: %s)",
                loose.get<double>(), tight);
  return buf;
}

// The worst over the runs: a reshape that never settled makes the maximum null.
struct WorstSettle {
  double since_fault = 0, loose = 0, tight = 0;
  int reshapes = 0, unsettled_loose = 0, unsettled_tight = 0;
  void add(const json& rs) {
    ++reshapes;
    if (rs.contains("since_fault_s") && rs["since_fault_s"].is_number()) {
      since_fault = std::max(since_fault, rs["since_fault_s"].get<double>());
    }
    const auto take = [&](const char* key, double& worst, int& unsettled) {
      if (rs.contains(key) && rs[key].is_number()) {
        worst = std::max(worst, rs[key].get<double>());
      } else {
        ++unsettled;
      }
    };
    take("settled_0_10_s", loose, unsettled_loose);
    take("settled_0_05_s", tight, unsettled_tight);
  }
  json result() const {
    if (reshapes == 0) return nullptr;
    return {{"reshapes", reshapes},
            {"since_fault_s", since_fault},
            {"settled_0_10_s", unsettled_loose ? json(nullptr) : json(loose)},
            {"settled_0_05_s", unsettled_tight ? json(nullptr) : json(tight)},
            {"unsettled_0_10", unsettled_loose},
            {"unsettled_0_05", unsettled_tight}};
  }
};

}  // namespace

json aggregate_reports(const std::vector<json>& runs) {
  json out;
  out["runs"] = runs.size();
  json seeds = json::array();
  int completed = 0;
  std::vector<std::string> names;
  std::map<std::string, Acc> coh, err, ali;
  std::map<std::string, std::map<std::string, Acc>> sep;
  double min_sep = INFINITY;
  json min_pair = nullptr;
  json reshapes = json::array();
  double worst_p99 = 0, worst_max = 0;
  double max_ref_err = 0;
  WorstSettle worst_settle;
  for (const auto& r : runs) {
    seeds.push_back(r.value("seed", 0));
    completed += r.value("completed", false) ? 1 : 0;
    const json& m = r["metrics"];
    for (const auto& d : m["drones"]) {
      const std::string name = d["name"];
      if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
      coh[name].add(d["cohesion"]);
      err[name].add(d["reference_error"]);
      ali[name].add(d["alignment"]);
      for (const auto& [other, s] : d["separation"].items()) sep[name][other].add(s);
    }
    if (m["min_separation"].is_object() &&
        m["min_separation"]["distance"].get<double>() < min_sep) {
      min_sep = m["min_separation"]["distance"];
      min_pair = m["min_separation"];
      min_pair["seed"] = r.value("seed", 0);
    }
    max_ref_err = std::max(max_ref_err, m.value("max_reference_error", 0.0));
    for (auto rs : r["reshapes"]) {
      rs["seed"] = r.value("seed", 0);
      worst_settle.add(rs);
      reshapes.push_back(rs);
    }
    worst_p99 = std::max(worst_p99, r["stream"]["lateness_ms"].value("p99", 0.0));
    worst_max = std::max(worst_max, r["stream"]["lateness_ms"].value("max", 0.0));
  }
  out["seeds"] = seeds;
  out["completed"] = completed;
  json drones = json::array();
  for (const auto& n : names) {
    json s = json::object();
    for (const auto& [other, acc] : sep[n]) s[other] = acc.result();
    drones.push_back({{"name", n},
                      {"cohesion", coh[n].result()},
                      {"reference_error", err[n].result()},
                      {"alignment", ali[n].result()},
                      {"separation", s}});
  }
  out["metrics"] = {
      {"drones", drones}, {"min_separation", min_pair}, {"max_reference_error", max_ref_err}};
  out["reshapes"] = reshapes;
  out["reshape_worst"] = worst_settle.result();
  out["stream"] = {{"lateness_ms", {{"p99", worst_p99}, {"max", worst_max}}}};
  if (!runs.empty()) {
    out["config"] = runs.front().value("config", "");
    out["setpoint"] = runs.front().value("setpoint", "");
    out["d_min"] = runs.front().value("d_min", 0.0);
  }
  out["per_run"] = runs;
  return out;
}

void print_report_table(std::ostream& out, const json& r) {
  char buf[512];
  const bool aggregate = r.contains("per_run");
  if (aggregate) {
    std::snprintf(buf, sizeof buf,
                  "%s: %d runs, %d completed, %s setpoints (mean ± std within a flight)\n",
                  r.value("config", "").c_str(), r.value("runs", 0), r.value("completed", 0),
                  r.value("setpoint", "").c_str());
  } else {
    std::snprintf(buf, sizeof buf, "%s: seed %llu, %s, %s setpoints, %.1f s\n",
                  r.value("config", "").c_str(),
                  static_cast<unsigned long long>(r.value("seed", 0ull)),
                  r.value("completed", false) ? "flight completed" : "flight NOT completed",
                  r.value("setpoint", "").c_str(), r.value("duration_s", 0.0));
  }
  out << buf;
  const json& m = r["metrics"];
  std::snprintf(buf, sizeof buf, "  %-8s %-16s %-16s %-16s %s\n", "drone", "cohesion [m]",
                "ref. error [m]", "alignment [m/s]", "separation [m]");
  out << buf;
  for (const auto& d : m["drones"]) {
    std::string sep;
    for (const auto& [other, s] : d["separation"].items()) sep += " " + other + " " + pm(s);
    std::snprintf(buf, sizeof buf, "  %-8s %-16s %-16s %-16s%s\n",
                  d["name"].get<std::string>().c_str(), pm(d["cohesion"]).c_str(),
                  pm(d["reference_error"]).c_str(), pm(d["alignment"]).c_str(), sep.c_str());
    out << buf;
  }
  if (m["min_separation"].is_object()) {
    const auto& ms = m["min_separation"];
    std::snprintf(buf, sizeof buf,
                  "  minimum separation %.3f m (%s-%s at t = %.2f s; d_min %.2f m); largest "
                  "reference error %.3f m\n",
                  ms.value("distance", 0.0), ms["pair"][0].get<std::string>().c_str(),
                  ms["pair"][1].get<std::string>().c_str(), ms.value("t", 0.0),
                  r.value("d_min", 0.0), m.value("max_reference_error", 0.0));
    out << buf;
  }
  for (const auto& rs : r["reshapes"]) {
    if (rs["completed_t"].is_null()) {
      std::snprintf(buf, sizeof buf, "  reshape after losing %s: not completed\n",
                    rs.value("drone", "").c_str());
    } else if (!rs["fault_t"].is_null()) {
      std::snprintf(buf, sizeof buf,
                    "  %s failed at t = %.2f s, detected after %.2f s, formation reshaped %.2f s "
                    "after the fault%s\n",
                    rs.value("drone", "").c_str(), rs.value("fault_t", 0.0),
                    rs.value("detection_s", 0.0), rs.value("since_fault_s", 0.0),
                    settle_text(rs).c_str());
    } else {
      std::snprintf(buf, sizeof buf, "  %s lost at t = %.2f s, formation reshaped %.2f s later%s\n",
                    rs.value("drone", "").c_str(), rs.value("detected_t", 0.0),
                    rs.value("since_fault_s", 0.0), settle_text(rs).c_str());
    }
    out << buf;
  }
  if (aggregate && r.contains("reshape_worst") && r["reshape_worst"].is_object()) {
    const json& w = r["reshape_worst"];
    const auto secs = [](const json& v) {
      char b[32] = "never (a run)";
      if (v.is_number()) std::snprintf(b, sizeof b, "%.2f s", v.get<double>());
      return std::string(b);
    };
    std::snprintf(buf, sizeof buf,
                  "  worst over the runs: reshaped %.2f s after the fault, members within 0.10 m "
                  "of their slots %s after it (0.05 m: %s)\n",
                  w.value("since_fault_s", 0.0), secs(w["settled_0_10_s"]).c_str(),
                  secs(w["settled_0_05_s"]).c_str());
    out << buf;
  }
  const auto& st = r["stream"];
  if (st.is_object() && st.contains("lateness_ms")) {
    // On the simulated clock, lateness is how far the radios' last exchange ran past the
    // deadline: a property of the simulation, not of this machine.
    std::snprintf(buf, sizeof buf, "  streaming: tick lateness p99 %.3f ms, max %.3f ms%s\n",
                  st["lateness_ms"].value("p99", 0.0), st["lateness_ms"].value("max", 0.0),
                  r.value("simulated_clock", false) ? " (simulated clock)" : "");
    out << buf;
  }
}

}  // namespace flockd::daemon
