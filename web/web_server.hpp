#pragma once
// The live view's server (docs/live-view.md): HTTP for the page built into the binary and
// a WebSocket at /ws, with Boost.Beast on the caller's single-threaded io_context (the
// daemon's, next to the tick). Nothing here may delay a tick, so nothing blocks and nothing
// grows without bound:
//   - frames coalesce: a client still writing the last frame gets only the newest one next;
//   - events and replies queue up to max_queue_bytes; a client beyond it is dropped;
//   - a write pending longer than stall_s, or a peer silent through a keep-alive ping for
//     idle_s (a browser tab answers pings; a client that never reads does not), drops it;
//   - a message longer than max_message_bytes closes the connection (1009) unread;
//   - HTTP requests are small GETs with bounded headers and a read deadline.
//
// Not thread-safe: every member (and the destructor) on the io_context's thread.

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio/io_context.hpp>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "base/result.hpp"

namespace flockd::web {

struct WebServerConfig {
  std::string listen = "127.0.0.1:8080";  // host:port; port 0 picks a free one
  // WebSocket clients. When full, a newcomer closes the oldest client that never showed the
  // token; with every client holding it, the newcomer gets HTTP 503.
  std::size_t max_clients = 64;
  // Plain HTTP connections open at once (a newcomer closes the oldest); each serves 100
  // requests at most.
  std::size_t max_http_connections = 64;
  std::size_t max_message_bytes = 64 * 1024;
  std::size_t max_queue_bytes = 4 * 1024 * 1024;
  double stall_s = 5.0;
  double idle_s = 10.0;
  double http_timeout_s = 10.0;
  // Empty: commands need no token (the replayer). Else a message's "token" must equal it;
  // {"cmd":"auth"} with it marks the client as the operator's (never evicted; below).
  std::string token;
};

// A command's message, its "token" removed, as one JSON line; returns the reply object
// (the control socket's {"type":"reply",...}), serialised. Called on the io_context's
// thread; it must not block.
using CommandHandler = std::function<std::string(const nlohmann::json& request)>;

class WebServer {
 public:
  // Binds and listens. `hello` (an object) is sent to every client first, "type":"hello"
  // added.
  static Result<std::unique_ptr<WebServer>> open(boost::asio::io_context& io,
                                                 WebServerConfig config, nlohmann::json hello,
                                                 CommandHandler handler);
  // Closes every connection.
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  // Replaces the command handler (null: every command is answered "unknown_command").
  void set_handler(CommandHandler handler);
  // Replaces the token (empty: commands need none). The daemon sets it once every socket
  // is bound, so that a second daemon that fails to start never overwrites the first's.
  void set_token(std::string token);
  // The hello for clients that connect from now on (the scene may change: a reshape).
  void set_hello(nlohmann::json hello);
  // Serialised once, coalesced per client ("type":"frame" set).
  void publish_frame(nlohmann::json frame);
  // Serialised once, queued for every client ("type":"event" set).
  void publish_event(nlohmann::json event);

  // "127.0.0.1:8080": the address bound (the real port when 0 was asked).
  std::string address() const;
  const WebServerConfig& config() const;

  struct Stats {
    std::size_t clients = 0;             // WebSocket clients connected now
    std::uint64_t accepted = 0;          // WebSocket handshakes completed
    std::uint64_t rejected_full = 0;     // upgrades refused: max_clients, all with the token
    std::uint64_t evicted = 0;           // clients without the token closed for a newcomer
    std::uint64_t http_requests = 0;     // HTTP requests answered (assets, errors)
    std::uint64_t http_errors = 0;       // of which 4xx/5xx
    std::uint64_t messages = 0;          // WebSocket messages received
    std::uint64_t forbidden = 0;         // commands refused for their token
    std::uint64_t dropped_slow = 0;      // clients dropped: queue over max_queue_bytes
    std::uint64_t dropped_stalled = 0;   // clients dropped: a write pending over stall_s
    std::uint64_t closed_on_error = 0;   // clients closed by a protocol error or oversize
    std::uint64_t frames_coalesced = 0;  // frames replaced before a client got them
    std::size_t queued_bytes = 0;        // output queued now, every client together
  };
  Stats stats() const;

  struct Impl;

 private:
  explicit WebServer(std::shared_ptr<Impl> impl);
  std::shared_ptr<Impl> impl_;
};

// Constant-time comparison (a token compared byte by byte would leak its prefix by timing).
bool token_matches(std::string_view expected, std::string_view given);

}  // namespace flockd::web
