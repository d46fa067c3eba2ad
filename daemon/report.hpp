#pragma once
// The end-of-run report (--report FILE): JSON from Station::report(), several runs
// aggregated (--runs N), and the table printed at the end in the paper's layout.

#include <nlohmann/json.hpp>

#include <ostream>
#include <vector>

namespace flockd::daemon {

// {"runs": N, "seeds": [...], "completed": k, "drones": [{name, cohesion: {mean, std,
// std_of_means}, ...}], "min_separation": worst over runs, "reshapes": every run's, ...}.
// mean and std pool every run's samples (the paper's mean ± std over its runs);
// std_of_means is the spread between the runs' means.
nlohmann::json aggregate_reports(const std::vector<nlohmann::json>& runs);

// Per drone: cohesion, reference error, alignment, separation to each other drone, as
// mean ± std; then the minimum separation, the reshapes and the streamer's figures. Takes a
// single run's report or an aggregate.
void print_report_table(std::ostream& out, const nlohmann::json& report);

}  // namespace flockd::daemon
