#pragma once
// Firmware parameters set at connect through the param TOC (port 2, TOC v2; docs/radio.md
// "Firmware parameters"), each written and read back.
//
// One ParamSession per drone link: a non-blocking state machine driven from its owner's
// thread, like TelemetrySession (crtp/telemetry.hpp), whose TocCache type it shares (one
// cache for param TOCs, another for log TOCs):
//
//   start -> reading_toc:  param TOC info [0x03] (count, CRC); the settings' ids from the
//                          TocCache, or item by item [0x02, id] until every name is found
//                          (an unknown name needs the whole TOC to be sure)
//         -> writing:      WRITE 2:2 [id, value as the TOC type] -> its echo
//         -> reading_back: READ 2:1 [id] -> [id, status, value], compared with what was
//                          written, byte for byte (ints exactly, floats bit for bit after
//                          the conversion to float32); then the next setting
//         -> verified:     every setting read back as written
//   refused: what retrying cannot heal: a name the TOC does not have, a value the type
//   cannot hold (1.5 for an integer, 300 for a uint8), a read-only or fp16 parameter, a
//   write answered ENOENT, a read-back error or a read-back that differs.
//   A request without its reply -> idle, and from the TOC info again after retry_after
//   (writes are idempotent); the owner decides how long to wait (the station: until its
//   connect timeout).
//
// A written 0 of an "auto select" parameter (stabilizer.controller, stabilizer.estimator)
// reads back as the firmware's choice (stabilizer.c: updateStateEstimatorAndControllerTypes
// stores controllerGetType() after controllerInit(0) picked the default), so any value
// verifies it; the check keeps what was read.
//
// A trigger (kalman.resetEstimation: the Kalman task re-inits and clears it) reads back as
// written or as 0, whichever the firmware got to first.
//
// Thread-compatible: every member is called from the owner's thread.

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "crtp/link.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/telemetry.hpp"

namespace flockd::crtp {

struct ParamSetting {
  std::string name;  // group.name
  double value = 0.0;
  bool operator==(const ParamSetting&) const = default;
};

struct ParamSessionConfig {
  std::vector<ParamSetting> settings;  // written in this order
  RequestOptions request;              // every TOC, write and read request
  Nanos retry_after = std::chrono::seconds(1);
  std::size_t toc_window = 2;  // TOC item requests in flight at once
  // Parameters whose 0 means "auto select": the firmware reads back what it selected.
  std::vector<std::string> auto_select = {"stabilizer.controller", "stabilizer.estimator"};
  // Parameters the firmware acts on and clears (estimator_kalman.c: resetEstimation):
  // they read back as written or as 0.
  std::vector<std::string> triggers = {"kalman.resetEstimation"};
  bool operator==(const ParamSessionConfig&) const = default;
};

// Empty if the config is usable; otherwise what is wrong.
std::string validate(const ParamSessionConfig& c);

// `v` as a value of `type`: an integer type takes only whole numbers in its range; float32
// rounds to the nearest float; fp16 cannot be written (param_log_codec.hpp).
Result<ParamValue> to_param_value(ParamType type, double v);
double to_double(const ParamValue& v);
// 7, -3, 0.4 (floats with the digits that read back as the same float).
std::string format_param_value(const ParamValue& v);

enum class ParamSessionState {
  idle,          // not started, or waiting to start again after a request got no reply
  reading_toc,   // TOC info, then the items not in the cache
  writing,       // a write sent, its echo awaited
  reading_back,  // the read after it
  verified,      // every setting written and read back as written
  refused,       // a setting cannot be set (error() says which and why); final
};
std::string_view to_string(ParamSessionState s);

// One setting as it went.
struct ParamCheck {
  std::string name;
  double requested = 0.0;
  std::optional<ParamType> type;        // from the TOC
  std::optional<ParamValue> written;    // what went on the air
  std::optional<ParamValue> read_back;  // what the drone answered to the read
  bool verified = false;
};

class ParamSession {
 public:
  // Throws std::invalid_argument if validate(config) is not empty. `cache` must outlive
  // the session.
  ParamSession(std::shared_ptr<CrazyflieLink> link, ParamSessionConfig config, TocCache& cache);
  ~ParamSession();
  ParamSession(const ParamSession&) = delete;
  ParamSession& operator=(const ParamSession&) = delete;

  // (Re)start from the TOC info, unless refused. Never blocks.
  void start(Nanos now);
  // Feed everything the owner drains from the link; true when it was the session's.
  bool on_result(const RequestResult& r, Nanos now);
  // Starting again after a failure, items other sessions fetch, lost results.
  void tick(Nanos now);

  ParamSessionState state() const { return state_; }
  bool done() const {
    return state_ == ParamSessionState::verified || state_ == ParamSessionState::refused;
  }
  const std::vector<ParamCheck>& checks() const { return checks_; }
  // Why refused; otherwise the last failure that will be retried ("" if none).
  const std::string& error() const { return error_; }
  const ParamSessionConfig& config() const { return config_; }

 private:
  enum class Step : std::uint8_t { toc_info, toc_item, write, read };
  using Pending = SessionRequest<Step>;

  void begin(Nanos now);
  void send(Step step, const CrtpPacket& packet, std::size_t echo, Nanos now,
            std::uint16_t toc_id = 0);
  void continue_toc(Nanos now);
  void write_next(Nanos now);
  void on_write_echo(const CrtpPacket& reply, Nanos now);
  void on_read_back(const CrtpPacket& reply, Nanos now);
  void refuse(std::string reason);
  void retry_later(Nanos now, std::string reason);
  std::size_t own_items_in_flight() const;
  Nanos request_budget() const;

  std::shared_ptr<CrazyflieLink> link_;
  const ParamSessionConfig config_;
  TocCache& cache_;
  const std::uint64_t owner_;

  ParamSessionState state_ = ParamSessionState::idle;
  std::uint64_t generation_ = 0;
  std::vector<Pending> pending_;
  std::optional<TocInfo> info_;
  std::optional<Nanos> restart_at_;
  std::size_t current_ = 0;  // the setting being written or read back
  std::vector<ParamCheck> checks_;
  std::string error_;
};

}  // namespace flockd::crtp
