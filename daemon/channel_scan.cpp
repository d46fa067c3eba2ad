#include "daemon/channel_scan.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <utility>

namespace flockd::daemon {
namespace {

constexpr int kCr2MaxChannel = 100;  // a Crazyradio 2.0's last channel (legacy_usb.c)

std::string short_place(const ScanPlace& p) {
  return std::to_string(p.channel) + "/" + std::string(crtp::to_string(p.rate));
}

template <class T>
void add_unique(std::vector<T>& v, const T& x) {
  if (std::find(v.begin(), v.end(), x) == v.end()) v.push_back(x);
}

}  // namespace

std::string_view to_string(ScanVerdict v) {
  switch (v) {
    case ScanVerdict::found:
      return "found";
    case ScanVerdict::elsewhere:
      return "elsewhere";
    case ScanVerdict::silent:
      return "silent";
    case ScanVerdict::not_scanned:
      return "not_scanned";
  }
  return "?";
}

std::string place_uri(int radio, const ScanPlace& p) {
  crtp::RadioUri u;
  u.dongle = radio;
  u.channel = p.channel;
  u.rate = p.rate;
  u.address = p.address;
  return u.to_string();
}

double sweep_seconds(const crtp::ChannelScanRequest& r) {
  const double per_try = r.rate == crtp::DataRate::rate_250k ? 0.003 : 0.001;
  return (r.last - r.first + 1) * (r.arc + 1) * per_try;
}

ScanPlan plan_scan(const config::ScanConfig& config, std::span<const ScanDrone> drones,
                   std::span<const ScanDongle> dongles, double max_sweep_s) {
  const double longest = std::min(max_sweep_s, kMaxSweep_s);
  ScanPlan plan;
  std::vector<std::uint64_t> addresses;
  for (const auto& d : drones) add_unique(addresses, d.target.address);
  for (auto a : config.addresses) add_unique(addresses, a);
  if (config.address_range) {
    for (std::uint64_t a = config.address_range->first; a <= config.address_range->second; ++a) {
      add_unique(addresses, a);
    }
  }
  std::vector<ScanDongle> usable;
  for (const auto& d : dongles) {
    if (d.running && d.has_air) usable.push_back(d);
  }
  std::map<int, double> load;
  std::set<std::string> missing;

  const auto pick = [&](crtp::DataRate rate, int last) -> const ScanDongle* {
    const ScanDongle* best = nullptr;
    for (const auto& d : usable) {
      if (last > d.max_channel || (rate == crtp::DataRate::rate_250k && !d.rate_250k)) continue;
      if (!best || load[d.radio] < load[best->radio]) best = &d;
    }
    return best;
  };
  const auto assign = [&](crtp::DataRate rate, std::uint64_t address, int first, int last) {
    // Short sweeps, so that the broadcasts between them (the e-stop watchdog's) get out.
    const double per_channel = sweep_seconds({rate, address, 0, 0, config.arc});
    const int chunk = std::max(1, static_cast<int>(longest / per_channel + 1e-9));
    for (int a = first; a <= last; a += chunk) {
      const int b = std::min(last, a + chunk - 1);
      const ScanDongle* best = pick(rate, b);
      if (!best) {
        if (usable.empty()) {
          missing.insert("every channel: no dongle running");
        } else if (rate == crtp::DataRate::rate_250k) {
          missing.insert("250K: no running Crazyradio PA (a Crazyradio 2.0 does not send 250K)");
        } else {
          missing.insert("channels above " + std::to_string(kCr2MaxChannel) +
                         ": no running Crazyradio PA (a Crazyradio 2.0 reaches channel " +
                         std::to_string(kCr2MaxChannel) + ")");
        }
        continue;
      }
      ScanSweep s{best->radio, {rate, address, a, b, config.arc}};
      load[best->radio] += sweep_seconds(s.request);
      plan.sweeps.push_back(s);
    }
  };

  for (const auto address : addresses) {
    std::vector<crtp::DataRate> rates = config.rates;
    for (const auto& d : drones) {
      if (d.target.address == address) add_unique(rates, d.target.rate);
    }
    for (const auto rate : rates) {
      std::array<bool, crtp::kMaxRadioChannel + 1> sweep{};
      const bool in_config =
          std::find(config.rates.begin(), config.rates.end(), rate) != config.rates.end();
      if (in_config) {
        for (int ch = config.first_channel; ch <= config.last_channel; ++ch) sweep[ch] = true;
      }
      for (const auto& d : drones) {
        if (d.target.address == address && d.target.rate == rate) sweep[d.target.channel] = true;
      }
      for (const auto& d : drones) {
        if (!d.link_up || d.target.address != address || d.target.rate != rate) continue;
        for (int ch = d.target.channel - 1; ch <= d.target.channel + 1; ++ch) {
          if (ch >= 0 && ch <= crtp::kMaxRadioChannel) sweep[ch] = false;
        }
      }
      // Each run of channels to sweep: the part every dongle reaches, then the part only a
      // PA does.
      for (int a = 0; a <= crtp::kMaxRadioChannel; ++a) {
        if (!sweep[a]) continue;
        int b = a;
        while (b + 1 <= crtp::kMaxRadioChannel && sweep[b + 1] && b + 1 != kCr2MaxChannel + 1) {
          ++b;
        }
        assign(rate, address, a, b);
        a = b;
      }
    }
  }
  plan.not_scanned.assign(missing.begin(), missing.end());
  return plan;
}

bool ScanReport::all_found() const {
  return std::all_of(drones.begin(), drones.end(),
                     [](const DroneScanRow& r) { return r.verdict == ScanVerdict::found; });
}

ScanReport summarize_scan(std::span<const ScanDrone> drones, const ScanPlan& plan,
                          std::span<const ScanSweepOutcome> outcomes) {
  ScanReport report;
  report.not_scanned = plan.not_scanned;
  std::map<ScanPlace, int> answers;  // place -> the first dongle that heard it
  std::vector<crtp::ChannelScanRequest> covered;
  for (const auto& o : outcomes) {
    const auto& r = o.result.request;
    if (!o.result.error.empty()) {
      report.errors.push_back(
          "radio " + std::to_string(o.radio) + ": sweep of " + crtp::address_text(r.address) +
          " at " + std::string(crtp::to_string(r.rate)) + ", channels " + std::to_string(r.first) +
          "-" + std::to_string(r.last) + ": " + o.result.error);
      continue;
    }
    covered.push_back(r);
    for (int ch : o.result.channels) answers.emplace(ScanPlace{ch, r.rate, r.address}, o.radio);
  }
  std::set<ScanPlace> configured;
  std::set<std::uint64_t> configured_addresses;
  for (const auto& d : drones) {
    configured.insert({d.target.channel, d.target.rate, d.target.address});
    configured_addresses.insert(d.target.address);
  }
  for (const auto& d : drones) {
    DroneScanRow row;
    row.drone = d.name;
    row.radio = d.radio;
    row.configured = {d.target.channel, d.target.rate, d.target.address};
    for (const auto& [place, radio] : answers) {
      if (place.address == d.target.address && configured.count(place) == 0) {
        row.elsewhere.push_back(place);
      }
    }
    const bool swept = std::any_of(covered.begin(), covered.end(), [&](const auto& r) {
      return r.rate == d.target.rate && r.address == d.target.address &&
             r.first <= d.target.channel && d.target.channel <= r.last;
    });
    const std::string here = short_place(row.configured);
    std::string there;
    for (const auto& p : row.elsewhere)
      there += (there.empty() ? "" : ", ") + place_uri(d.radio, p);
    if (d.link_up) {
      row.verdict = ScanVerdict::found;
      row.detail = "its link answers at " + here + " (its place is not swept)";
    } else if (answers.count(row.configured) != 0) {
      row.verdict = ScanVerdict::found;
      row.detail = "answers at " + here;
    } else if (!swept) {
      row.verdict = ScanVerdict::not_scanned;
      row.detail = here + " could not be swept" + (there.empty() ? "" : "; answers at " + there);
    } else if (!row.elsewhere.empty()) {
      row.verdict = ScanVerdict::elsewhere;
      row.detail = "no answer at " + here + ", but its address answers at " + there +
                   ": its URI or its radio settings are wrong";
    } else {
      row.verdict = ScanVerdict::silent;
      row.detail = "no answer at " + here +
                   ", nor at its address anywhere swept: off, out of range, or on another address";
    }
    report.drones.push_back(std::move(row));
  }
  for (const auto& [place, radio] : answers) {
    if (configured_addresses.count(place.address) == 0)
      report.unconfigured.emplace_back(radio, place);
  }
  return report;
}

}  // namespace flockd::daemon
