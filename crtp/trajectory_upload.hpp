#pragma once
// A trajectory upload into one drone's trajectory memory over its link (port 4), reliable
// and bounded in air time. A non-blocking state machine driven from its owner's thread,
// like ParamSession:
//
//   start -> locating:   memory count [0x01], then info [0x02, id] for id 0, 1, ... until
//                        the trajectory memory (type 0x12) is found; never an id at or
//                        above the count (firmware from 2026 ASSERTs and resets on one).
//                        Skipped once the id is known (it stays known across uploads).
//         -> writing:    4:2 [id, address, up to 25 bytes] -> [id, address, status], in
//                        order, at most `window` in flight and `max_requests_per_s` started
//                        a second, so the drones streaming on the same dongle keep their
//                        slots (the link interleaves its setpoints between requests)
//         -> verifying:  4:1 [id, address, 24] -> [id, address, status, bytes], compared
//                        with what was written; a range that differs is written again
//                        (`rewrites` times at most)
//         -> done
//   failed: a write or read answered EIO (outside the memory), a request without its reply
//   after every attempt (the link retries each `request.attempts` times), no trajectory
//   memory on the drone, a range still different after its rewrites. start() again to
//   retry; the bytes are written again from the beginning (writes are idempotent).
//
// The link matches a reply by the request's first bytes: 1 (count), 2 (info), 5 (read and
// write: id and address).
//
// Thread-compatible: every member is called from the owner's thread.

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/clock.hpp"
#include "crtp/link.hpp"

namespace flockd::crtp {

struct TrajectoryUploadConfig {
  RequestOptions request;           // every request: timeout x attempts
  std::size_t window = 2;           // requests in flight at once
  double max_requests_per_s = 200;  // started a second, at most
  bool verify = true;               // read everything back
  int rewrites = 2;                 // per range that reads back different
  bool operator==(const TrajectoryUploadConfig&) const = default;
};

// Empty if usable; otherwise what is wrong.
std::string validate(const TrajectoryUploadConfig& c);

enum class UploadState { idle, locating, writing, verifying, done, failed };
std::string_view to_string(UploadState s);

struct UploadProgress {
  std::size_t total_bytes = 0;
  std::size_t written_bytes = 0;   // acked with status 0
  std::size_t verified_bytes = 0;  // read back equal
  std::uint64_t requests = 0;      // sent, all kinds
  std::uint64_t attempts = 0;      // the link's attempts for them (resends after a timeout;
                                   // the radio's own retransmissions are not counted)
  std::uint64_t rewritten_ranges = 0;
  Nanos started{0};
  std::optional<Nanos> finished;
};

class TrajectoryUpload {
 public:
  // Throws std::invalid_argument if validate(config) is not empty.
  TrajectoryUpload(std::shared_ptr<CrazyflieLink> link, TrajectoryUploadConfig config);
  ~TrajectoryUpload();
  TrajectoryUpload(const TrajectoryUpload&) = delete;
  TrajectoryUpload& operator=(const TrajectoryUpload&) = delete;

  // Upload `bytes` at `offset` of the trajectory memory (dropping an upload in progress:
  // its replies are ignored). Never blocks.
  void start(std::uint32_t offset, std::vector<std::uint8_t> bytes, Nanos now);
  // Feed everything the owner drains from the link; true when it was the upload's.
  bool on_result(const RequestResult& r, Nanos now);
  // Sends what the window and the rate allow.
  void tick(Nanos now);

  UploadState state() const { return state_; }
  bool done() const { return state_ == UploadState::done; }
  bool failed() const { return state_ == UploadState::failed; }
  const UploadProgress& progress() const { return progress_; }
  const std::string& error() const { return error_; }
  std::optional<std::uint8_t> memory_id() const { return memory_id_; }
  std::size_t requests_in_flight() const { return in_flight(); }

 private:
  enum class Step : std::uint8_t { count, info, write, read };
  struct Pending {
    RequestId id = 0;
    Step step = Step::count;
    std::uint32_t offset = 0;  // into bytes_ (write, read)
    std::size_t length = 0;
    std::uint64_t generation = 0;
    Nanos sent{0};
  };
  struct Range {
    std::uint32_t offset = 0;  // into bytes_
    std::size_t length = 0;
  };

  void send(Step step, const CrtpPacket& packet, std::size_t echo, std::uint32_t offset,
            std::size_t length, Nanos now);
  bool may_send(Nanos now);
  std::size_t in_flight() const;  // of the current upload
  void fail(std::string why, Nanos now);
  void next_stage(Nanos now);
  void on_count(const CrtpPacket& reply, Nanos now);
  void on_info(const CrtpPacket& reply, std::uint8_t id, Nanos now);
  void on_write(const CrtpPacket& reply, const Pending& p, Nanos now);
  void on_read(const CrtpPacket& reply, const Pending& p, Nanos now);

  std::shared_ptr<CrazyflieLink> link_;
  TrajectoryUploadConfig config_;
  UploadState state_ = UploadState::idle;
  std::string error_;
  UploadProgress progress_;
  std::optional<std::uint8_t> memory_id_;
  std::uint8_t memory_count_ = 0;
  std::uint8_t next_info_ = 0;
  std::uint32_t base_ = 0;  // the memory address of bytes_[0]
  std::vector<std::uint8_t> bytes_;
  std::deque<Range> to_write_;
  std::deque<Range> to_read_;
  std::vector<int> rewrites_;  // per 24-byte read range
  std::vector<Pending> pending_;
  std::uint64_t generation_ = 0;
  double tokens_ = 0.0;
  Nanos last_refill_{0};
};

}  // namespace flockd::crtp
