#pragma once
// The daemon's local control socket (docs/control-protocol.md): a UNIX stream socket, one
// JSON object per line in both directions. It lives on the daemon's single-threaded
// io_context, next to the streaming tick, so nothing here blocks: every read and write is
// asynchronous, a request is handled as soon as its line has been read, and a client that
// does not read its output is disconnected instead of being buffered for without bound.
//
// Not thread-safe: every member (and the destructor) must be called on the thread running
// the io_context (or while it is not running).

#include <boost/asio/io_context.hpp>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "base/result.hpp"

namespace flockd::daemon {

// The connecting process, read once per connection with SO_PEERCRED.
struct PeerCredentials {
  int pid = -1;
  unsigned uid = 0;
  unsigned gid = 0;
};

struct ControlServerConfig {
  std::string socket_path = "/run/flockd/control.sock";
  // Empty: keep the process's group; else chown the socket file to this group (an unknown
  // group is an error).
  std::string group;
  std::uint32_t mode = 0660;  // chmod after bind, before listen
  // One more connection gets an error line ("too_many_clients") instead of the hello and is
  // closed.
  int max_clients = 16;
  // A longer line gets the error reply "line_too_long" and the connection is closed (the
  // framing is lost).
  std::size_t max_line_bytes = 64 * 1024;
  // Output queued for one client (replies and events not yet taken by the kernel); a client
  // whose queue would grow beyond it is slow and is disconnected.
  std::size_t max_output_bytes = 1024 * 1024;
};

// An error reply: {"code": ..., "message": ...}. Codes the server itself sends: bad_request,
// unknown_command (the daemon's handler, by convention), line_too_long, internal,
// too_many_clients; the handler adds its own (invalid_state, not_found, ...).
struct ControlError {
  std::string code;
  std::string message;
};

struct ControlRequest {
  std::uint64_t client = 0;  // the connection's number (1, 2, ...), as in the logs
  PeerCredentials peer;
  nlohmann::json id;    // echoed in the reply; null when absent
  std::string cmd;      // the "cmd" field
  nlohmann::json body;  // the whole request object
};

// Handles every command but subscribe/unsubscribe. Called on the io_context's thread as
// soon as the request's line has been read; it must not block. A result object becomes
// {"ok":true,"result":...}, an error {"ok":false,"error":...}. An exception escaping it is
// a bug: the client gets "internal" and the server goes on. It may call publish_event.
using ControlHandler =
    std::function<Result<nlohmann::json, ControlError>(const ControlRequest& request)>;

// What the server does with one request line before and after the handler, without a
// connection (the server's own path; also driven by tests/fuzz/fuzz_control.cpp).
struct ParsedRequest {
  nlohmann::json id;    // null when absent
  std::string cmd;      // the "cmd" field
  nlohmann::json body;  // the whole request object
};
struct RejectedRequest {
  nlohmann::json id;   // the request's id when it could be read, else null
  ControlError error;  // bad_request
};
// `line` without its '\n' (a trailing '\r' is dropped). nullopt: a blank line, ignored.
std::optional<Result<ParsedRequest, RejectedRequest>> parse_request_line(std::string_view line);
// The reply line, '\n' included, the server sends for a request's outcome:
// {"type":"reply","id":...,"ok":true,"result":{...}} (a null result is sent as {}) or
// {"type":"reply","id":...,"ok":false,"error":{"code":...,"message":...}} (an empty code is
// sent as "internal"). Strings that are not UTF-8 are replaced, never thrown on.
std::string reply_line(const nlohmann::json& id, Result<nlohmann::json, ControlError> outcome);

// A group's id by name ("unknown group 'x'" when there is none): the socket's, and the
// live view's token file's.
Result<unsigned> lookup_group(const std::string& name);

class ControlServer {
 public:
  // Protocol version sent in the hello.
  static constexpr int kProtoMajor = 1;
  static constexpr int kProtoMinor = 0;

  // Binds the socket, chmods/chowns it, listens and starts accepting. A stale socket file
  // (nobody accepts on it) is replaced; a live one (another daemon answers) is the error
  // "socket in use"; any other file at the path is left alone and is an error. The fields
  // of hello_info (an object; e.g. "server", "version", "pid") are added to every hello.
  static Result<std::unique_ptr<ControlServer>> open(boost::asio::io_context& io,
                                                     ControlServerConfig config,
                                                     ControlHandler handler,
                                                     nlohmann::json hello_info);

  // Closes every client and unlinks the socket file (if it is still the one bound).
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  // Sets "type":"event" and queues the event to every subscribed client whose filter
  // accepts its "kind" (a client without a filter gets every event). Serialised once.
  void publish_event(nlohmann::json event);

  std::size_t clients() const;      // connections currently open
  std::size_t subscribers() const;  // of which subscribed to events
  const ControlServerConfig& config() const;

  struct Stats {
    std::uint64_t accepted = 0;          // connections accepted and greeted
    std::uint64_t rejected_full = 0;     // connections refused: max_clients reached
    std::uint64_t requests = 0;          // request lines handled (well-formed or not)
    std::uint64_t errors = 0;            // error replies sent
    std::uint64_t slow_disconnects = 0;  // clients dropped for exceeding max_output_bytes
    std::uint64_t oversize_lines = 0;    // clients dropped for a line over max_line_bytes
    std::size_t queued_bytes = 0;        // output queued now, all clients together
  };
  Stats stats() const;

  struct Impl;

 private:
  explicit ControlServer(std::shared_ptr<Impl> impl);
  std::shared_ptr<Impl> impl_;
};

}  // namespace flockd::daemon
