#pragma once
// The end-of-run report (--report FILE): JSON from Station::report(), several runs
// aggregated (--runs N), and the table printed at the end in the paper's layout.

#include <nlohmann/json.hpp>

#include <ostream>
#include <vector>

namespace flockd::daemon {

// {"runs": N, "seeds": [...], "completed": k, "drones": [{name, cohesion: {mean, std,
// std_of_means}, ...}], "min_separation": worst over runs, "reshapes": every run's, ...}.
// Means are the mean of the runs' means; std the mean of the runs' standard deviations (the
// spread within a flight); std_of_means the spread between runs.
nlohmann::json aggregate_reports(const std::vector<nlohmann::json>& runs);

// Per drone: cohesion, reference error, alignment, separation to each other drone, as
// mean ± std; then the minimum separation, the reshapes and the streamer's figures. Takes a
// single run's report or an aggregate.
void print_report_table(std::ostream& out, const nlohmann::json& report);

}  // namespace flockd::daemon
