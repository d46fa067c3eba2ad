#pragma once
// Telemetry from the drones' own state estimates through the Crazyflie log subsystem
// (port 5, TOC v2; docs/radio.md "Telemetry (log blocks)").
//
// One TelemetrySession per drone link: a non-blocking state machine driven from its
// owner's thread. It only ever posts requests on the link and looks at what the owner
// hands it, so a dead or slow drone costs a few queued requests, never a wait:
//
//   start -> reading_toc:    log TOC info [0x03] (count, CRC); the wanted variables'
//                            ids from the TocCache, or item by item [0x02, id] until all
//                            wanted names are found (what was fetched is cached by CRC)
//         -> creating_block: RESET [0x05] (or DELETE of our block), CREATE_BLOCK_V2
//                            [0x06, block, (type, id)...] (+ APPEND for more than 9 entries)
//         -> starting:       START_BLOCK [0x03, block, period / 10 ms]
//         -> running:        log data [block, t u24, values] decoded field by field by
//                            the TOC types; no data for sample_timeout: start over (counted)
//   a failure (no reply, an error result) -> idle, start over after retry_after; the
//   failure after fast_retries such retries in a row, or at once what cannot heal (a
//   missing variable, a block larger than 26 bytes) -> failed, start over every
//   failed_retry_after (while it tries, the state shows the steps again).
//
// The owner, every tick (~100 Hz), for each drone:
//   for (const auto& r : link->take_results()) if (!tel.on_result(r, now)) { /* others' */ }
//   for (const auto& p : link->take_downlink()) if (!tel.on_downlink(p)) { /* console... */ }
//   tel.tick(now);
//   if (auto s = tel.latest()) { /* s->position, s->velocity, s->received */ }
// with tel.start(now) once, and again when a LinkEvent says the link is back from LOST.
// Results nobody recognises (e.g. of a destroyed session) are to be dropped.
//
// Thread-compatible: every member is called from the owner's thread (the daemon's tick);
// the link itself is thread-safe. The TocCache is shared by the sessions of one owner
// thread and must outlive them.

#include <Eigen/Core>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "base/clock.hpp"
#include "crtp/link.hpp"
#include "crtp/param_log_codec.hpp"

namespace flockd::crtp {

struct TelemetryConfig {
  // "group.name" of TOC log variables; their values must fit one block (26 bytes: at most
  // six floats). Fetched as the TOC type.
  std::vector<std::string> variables = {"stateEstimate.x",  "stateEstimate.y",  "stateEstimate.z",
                                        "stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz"};
  // Log period. Sent with START_BLOCK in the firmware's 10 ms units: rounded to the
  // nearest 10 ms and clamped to 10 ms .. 2.55 s (see log_period_10ms).
  Nanos period = std::chrono::milliseconds(20);
  std::uint8_t block_id = 1;
  RequestOptions request;  // every TOC and log control request: timeout x attempts
  // After a failure: idle, and start again after retry_after, fast_retries times in a
  // row; the next failure makes the state `failed`, and from then on it starts again every
  // failed_retry_after (a sample resets the count).
  Nanos retry_after = std::chrono::seconds(1);
  int fast_retries = 3;
  Nanos failed_retry_after = std::chrono::seconds(10);
  // Running without a sample for this long (at least 3 periods) means the drone forgot the
  // block (a reboot): start over.
  Nanos sample_timeout = std::chrono::seconds(1);
  // true: RESET the log subsystem before creating the block, as cflib does on connect (any
  // other block on the drone goes too). false: DELETE only block_id.
  bool reset_all_blocks = true;
  std::size_t toc_window = 2;  // TOC item requests in flight at once
  bool operator==(const TelemetryConfig&) const = default;
};

// Empty if the config is usable; otherwise what is wrong.
std::string validate(const TelemetryConfig& c);
// The START_BLOCK period byte: period / 10 ms rounded to the nearest, clamped to 1..255
// (0 would mean "once").
std::uint8_t log_period_10ms(Nanos period);

enum class TelemetryState {
  idle,            // not started, stopped, or waiting to start again after a failure
  reading_toc,     // TOC info, then the items not in the cache
  creating_block,  // reset / delete, create (and append)
  starting,        // start block sent
  running,         // samples arrive
  failed,          // given up for now: tries again every failed_retry_after
};
std::string_view to_string(TelemetryState s);

struct TelemetrySample {
  Nanos received{0};           // end of the exchange that brought it (owner's clock)
  std::uint32_t drone_ms = 0;  // firmware timestamp: ms since boot, 24 bits (wraps ~4.66 h)
  // stateEstimate.x/y/z and vx/vy/vz if among the variables (m, m/s); NaN otherwise.
  Eigen::Vector3d position = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Vector3d velocity = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  std::vector<double> values;  // every variable, in config order
};

// Log TOC items by the TOC's CRC (from the info reply), so drones with the same firmware
// fetch their TOC once. Entries may be partial: sessions fetch only until they found their
// names. Sessions fetching the same TOC at the same time share the work: each item is
// claimed by the session requesting it, and the others wait for it instead of asking too.
// Thread-compatible (one thread).
class TocCache {
 public:
  TocCache() = default;
  TocCache(const TocCache&) = delete;
  TocCache& operator=(const TocCache&) = delete;

  std::size_t size() const { return tocs_.size(); }  // TOCs known
  void clear() { tocs_.clear(); }
  // Items known of the TOC with this CRC (0 if none), and whether that is all of them.
  std::size_t known_items(std::uint32_t crc) const;
  bool complete(std::uint32_t crc) const;
  // The item "group.name" of that TOC, if fetched.
  std::optional<TocItem> find(std::uint32_t crc, std::string_view full_name) const;

  // ---- For the sessions ----
  // Makes sure an entry for (crc, count) exists; a different count replaces it.
  void prepare(std::uint32_t crc, std::uint16_t count);
  // Stores a fetched item (ignored without a prepared entry or past its count). An item
  // with an empty name marks an id that cannot be used (a malformed reply).
  void put(std::uint32_t crc, const TocItem& item);
  void erase(std::uint32_t crc) { tocs_.erase(crc); }
  // The lowest id neither known nor claimed by someone (claims end at their `until`), now
  // claimed by `owner` until `until`; nullopt if none.
  std::optional<std::uint16_t> claim_next(std::uint32_t crc, std::uint64_t owner, Nanos now,
                                          Nanos until);
  void release(std::uint32_t crc, std::uint16_t id, std::uint64_t owner);
  void release_all(std::uint64_t owner);
  std::uint64_t new_owner() { return ++owners_; }

 private:
  struct Claim {
    std::uint64_t owner = 0;
    Nanos until{0};
  };
  struct Toc {
    std::uint16_t count = 0;
    std::vector<std::optional<TocItem>> items;  // by id
    std::vector<Claim> claims;                  // by id
    std::size_t known = 0;
    std::size_t first_unknown = 0;  // no unknown id below
    std::unordered_map<std::string, std::uint16_t> by_name;
  };
  std::map<std::uint32_t, Toc> tocs_;
  std::uint64_t owners_ = 0;
};

// One request of a TOC-based session (telemetry, params) in flight: what it was for, and
// the TOC and session generation it belongs to, so that a stale reply is recognised.
template <class Step>
struct SessionRequest {
  RequestId id = 0;
  Step step{};
  std::uint16_t toc_id = 0;
  std::uint32_t crc = 0;  // the TOC it belongs to (items)
  std::uint64_t generation = 0;
  Nanos sent{0};
};

// Sends `packet` as a request whose reply repeats its first `echo` payload bytes.
template <class Step>
SessionRequest<Step> send_session_request(CrazyflieLink& link, const RequestOptions& options,
                                          Step step, const CrtpPacket& packet, std::size_t echo,
                                          Nanos now, std::uint16_t toc_id, std::uint32_t crc,
                                          std::uint64_t generation) {
  SessionRequest<Step> p;
  p.id = link.request(packet, ExpectedReply::echoing(packet, echo), options);
  p.step = step;
  p.toc_id = toc_id;
  p.crc = crc;
  p.generation = generation;
  p.sent = now;
  return p;
}

class TelemetrySession {
 public:
  struct Stats {
    std::uint64_t samples = 0;
    std::uint64_t malformed = 0;          // log data of our block that did not decode
    std::uint64_t restarts = 0;           // started over because samples stopped while running
    std::uint64_t toc_items_fetched = 0;  // TOC item replies this session received
    std::uint64_t starts = 0;             // start() calls
    std::uint64_t retries = 0;            // started again after a failure
    std::uint64_t failures = 0;           // attempts that failed (timeouts, error results)
    std::uint64_t ignored = 0;            // log data of our block while no layout is known
    bool operator==(const Stats&) const = default;
  };

  // Throws std::invalid_argument if validate(config) is not empty. `cache` must outlive
  // the session.
  TelemetrySession(std::shared_ptr<CrazyflieLink> link, TelemetryConfig config, TocCache& cache);
  ~TelemetrySession();
  TelemetrySession(const TelemetrySession&) = delete;
  TelemetrySession& operator=(const TelemetrySession&) = delete;

  // (Re)start from the TOC info: at first, and whenever the drone may have forgotten its
  // blocks (the link back from LOST). Resets the failure count. Never blocks.
  void start(Nanos now);
  // Stops (the block is deleted on the drone, best effort) and stays idle until start().
  void stop();

  // Feed everything the owner drains from the link; true when it was the session's (its
  // own requests' results, stale ones included; log data of its block). Others are not.
  bool on_result(const RequestResult& r, Nanos now);
  bool on_downlink(const DownlinkPacket& p);
  // Timers: starting again after a failure, the sample watchdog, waiting for TOC items
  // other sessions fetch, results the link never delivered. Cheap; call every tick.
  void tick(Nanos now);

  TelemetryState state() const { return state_; }
  bool active() const { return active_; }  // started and not stopped
  std::optional<TelemetrySample> latest() const { return latest_; }
  Stats stats() const { return stats_; }
  // The most recent error ("" if none yet); kept after a recovery.
  std::string last_error() const { return last_error_; }
  // When the session starts again by itself after a failure, if it will.
  std::optional<Nanos> next_retry() const { return restart_at_; }
  // The TOC CRC of the drone, once the info reply came.
  std::optional<std::uint32_t> toc_crc() const;
  std::size_t requests_in_flight() const { return pending_.size(); }
  const TelemetryConfig& config() const { return config_; }
  const std::shared_ptr<CrazyflieLink>& link() const { return link_; }

 private:
  enum class Step : std::uint8_t {
    toc_info,
    toc_item,
    prepare,  // reset, or delete of our block
    create,
    append,
    remove,  // delete after EEXIST, then create again
    start,
    stop,  // delete on stop(): result ignored
  };
  using Pending = SessionRequest<Step>;

  void begin(Nanos now);
  void send(Step step, const CrtpPacket& packet, std::size_t echo, Nanos now,
            std::uint16_t toc_id = 0);
  void continue_toc(Nanos now);
  void create_block(Nanos now);
  void send_entries(Nanos now);
  void fail(Nanos now, std::string error, bool permanent);
  void handle(const Pending& p, const RequestResult& r, Nanos now);
  void handle_toc_item(const Pending& p, const RequestResult& r, Nanos now);
  void handle_control(const Pending& p, const CrtpPacket& reply, Nanos now);
  std::size_t own_items_in_flight() const;
  std::string describe(const Pending& p) const;
  Nanos request_budget() const;
  Nanos watchdog() const;

  std::shared_ptr<CrazyflieLink> link_;
  const TelemetryConfig config_;
  TocCache& cache_;
  const std::uint64_t owner_;
  const std::uint8_t period_10ms_;
  std::array<int, 6> known_index_{};  // x, y, z, vx, vy, vz in variables, or -1

  TelemetryState state_ = TelemetryState::idle;
  bool active_ = false;
  std::uint64_t generation_ = 0;
  std::vector<Pending> pending_;
  std::optional<Nanos> restart_at_;
  int consecutive_failures_ = 0;
  std::optional<TocInfo> info_;
  std::vector<LogBlockEntry> entries_;  // the block being created, in config order
  std::size_t entries_sent_ = 0;
  bool removed_after_exists_ = false;
  std::vector<LogType> layout_;  // fetch types of the block on the drone
  Nanos running_since_{0};
  std::optional<Nanos> last_sample_;
  bool sampled_in_run_ = false;  // a sample came since the block last started
  Nanos last_now_{0};            // the latest `now` seen (stop() has none)
  std::optional<TelemetrySample> latest_;
  Stats stats_;
  std::string last_error_;
};

}  // namespace flockd::crtp
