#include "daemon/control_server.hpp"

#include <fcntl.h>
#include <grp.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <array>
#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>
#include <cerrno>
#include <chrono>
#include <deque>
#include <map>
#include <optional>
#include <set>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace flockd::daemon {

namespace asio = boost::asio;
using json = nlohmann::json;
using stream_protocol = asio::local::stream_protocol;

namespace {

constexpr std::size_t kReadChunk = 8192;
// Writes gather up to this many queued lines / bytes per system call.
constexpr std::size_t kMaxGatherLines = 64;
constexpr std::size_t kMaxGatherBytes = 256 * 1024;
// A connection being closed after its last reply (EOF, line too long) gets this long to take
// it before it is closed anyway.
constexpr auto kCloseLinger = std::chrono::seconds(1);
// After a failed accept (EMFILE, ...), try again this much later instead of spinning.
constexpr auto kAcceptRetry = std::chrono::milliseconds(100);

using Line = std::shared_ptr<const std::string>;

std::string serialise_text(const json& j) {
  // replace: a handler's string with invalid UTF-8 must not make the reply throw.
  auto s = j.dump(-1, ' ', false, json::error_handler_t::replace);
  s += '\n';
  return s;
}

Line serialise(const json& j) {
  return std::make_shared<const std::string>(serialise_text(j));
}

std::string errno_text(int err) {
  return std::error_code(err, std::system_category()).message();
}

// "[json.exception.parse_error.101] parse error at line 1, column 2: ..." -> "parse error at
// line 1, column 2: ...".
std::string json_error_text(const json::exception& e) {
  std::string_view what = e.what();
  if (!what.empty() && what.front() == '[') {
    if (const auto close = what.find("] "); close != std::string_view::npos) {
      what.remove_prefix(close + 2);
    }
  }
  return std::string(what);
}

void set_cloexec(int fd) {
  const int flags = ::fcntl(fd, F_GETFD);
  if (flags >= 0) ::fcntl(fd, F_SETFD, flags | FD_CLOEXEC);
}

bool blank(std::string_view line) {
  return line.find_first_not_of(" \t\r") == std::string_view::npos;
}

// A socket file at path: none, stale (removed) or live (error).
Status prepare_socket_path(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return {};
    return unexpected(path + ": " + errno_text(errno));
  }
  if (!S_ISSOCK(st.st_mode)) {
    return unexpected(path + ": exists and is not a socket (not replacing it)");
  }
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) return unexpected(path + ": socket: " + errno_text(errno));
  sockaddr_un sa{};
  sa.sun_family = AF_UNIX;
  path.copy(sa.sun_path, sizeof(sa.sun_path) - 1);
  const int r = ::connect(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof(sa));
  const int err = errno;
  ::close(fd);
  // EAGAIN: a listener whose backlog is full is alive too.
  if (r == 0 || err == EAGAIN || err == EINPROGRESS) {
    return unexpected(path + ": socket in use (is another flockd running?)");
  }
  if (err == ENOENT) return {};
  if (err != ECONNREFUSED)
    return unexpected(path + ": cannot probe the existing socket: " + errno_text(err));
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
    return unexpected(path + ": cannot remove the stale socket: " + errno_text(errno));
  }
  spdlog::info("ctl: replaced the stale socket {}", path);
  return {};
}

// One connection.
// Lines one client gets handled per turn of the event loop.
constexpr std::size_t kLinesPerTurn = 32;

struct Client : std::enable_shared_from_this<Client> {
  Client(stream_protocol::socket s, std::uint64_t number, PeerCredentials credentials)
      : socket(std::move(s)), linger(socket.get_executor()), id(number), peer(credentials) {}

  stream_protocol::socket socket;
  asio::steady_timer linger;
  std::uint64_t id;
  PeerCredentials peer;

  std::array<char, kReadChunk> read_buf{};
  std::string pending;      // bytes read that do not end a line yet
  std::size_t scanned = 0;  // bytes of `pending` known to hold no newline

  std::deque<Line> queue;      // not handed to the kernel yet
  std::vector<Line> inflight;  // being written (the async_write's buffers)
  std::vector<asio::const_buffer> buffers;
  std::size_t queued_bytes = 0;  // queue + inflight
  bool writing = false;

  bool closing = false;  // close once the queue is flushed; read nothing more
  bool closed = false;
  std::string close_reason;

  bool subscribed = false;
  std::optional<std::set<std::string, std::less<>>> kinds;  // nullopt: every event
};

}  // namespace

Result<unsigned> lookup_group(const std::string& name) {
  long size = ::sysconf(_SC_GETGR_R_SIZE_MAX);
  std::vector<char> buf(size > 0 ? static_cast<std::size_t>(size) : 4096);
  for (;;) {
    group gr{};
    group* found = nullptr;
    const int err = ::getgrnam_r(name.c_str(), &gr, buf.data(), buf.size(), &found);
    if (err == ERANGE && buf.size() < (1u << 20)) {
      buf.resize(buf.size() * 2);
      continue;
    }
    if (err != 0) return unexpected("group '" + name + "': " + errno_text(err));
    if (found == nullptr) return unexpected("unknown group '" + name + "'");
    return found->gr_gid;
  }
}

struct ControlServer::Impl : std::enable_shared_from_this<ControlServer::Impl> {
  Impl(asio::io_context& context, ControlServerConfig cfg, ControlHandler h, json hello_info)
      : io(context),
        config(std::move(cfg)),
        handler(std::move(h)),
        hello(std::move(hello_info)),
        acceptor(context),
        accept_retry(context) {}

  asio::io_context& io;
  ControlServerConfig config;
  ControlHandler handler;
  json hello;
  stream_protocol::acceptor acceptor;
  asio::steady_timer accept_retry;
  std::map<std::uint64_t, std::shared_ptr<Client>> clients;
  std::uint64_t next_client = 1;
  Stats stats;
  bool stopped = false;
  // The socket file bound, so that the destructor only removes its own.
  dev_t bound_dev = 0;
  ino_t bound_ino = 0;
  bool bound = false;

  Status bind_and_listen();
  void shutdown();

  void start_accept();
  void on_accept(const boost::system::error_code& ec, stream_protocol::socket socket);
  void reject(stream_protocol::socket& socket);

  void start_read(const std::shared_ptr<Client>& c);
  void process_pending(const std::shared_ptr<Client>& c);
  void on_read(const std::shared_ptr<Client>& c, const boost::system::error_code& ec,
               std::size_t n);
  void handle_line(Client& c, std::string_view line);
  void handle_subscribe(Client& c, const json& id, const json& request);
  void dispatch(Client& c, json id, std::string cmd, json request);

  void reply_ok(Client& c, const json& id, json result);
  void reply_error(Client& c, const json& id, const std::string& code, const std::string& message);
  bool enqueue(Client& c, Line line);
  void start_write(const std::shared_ptr<Client>& c);
  void on_write(const std::shared_ptr<Client>& c, const boost::system::error_code& ec);
  void close_after_flush(const std::shared_ptr<Client>& c, std::string reason);
  void close_client(Client& c, const std::string& reason);
};

// --- setup and teardown ---------------------------------------------------------------------

Status ControlServer::Impl::bind_and_listen() {
  const std::string& path = config.socket_path;
  if (path.empty()) return unexpected(std::string("control socket: empty path"));
  if (path.size() >= sizeof(sockaddr_un::sun_path)) {
    return unexpected(path + ": path too long for a UNIX socket (at most " +
                      std::to_string(sizeof(sockaddr_un::sun_path) - 1) + " bytes)");
  }
  if (config.max_clients < 1) return unexpected(path + ": max_clients must be at least 1");
  if (config.max_line_bytes < 1) return unexpected(path + ": max_line_bytes must be at least 1");
  if (config.max_output_bytes < 1) {
    return unexpected(path + ": max_output_bytes must be at least 1");
  }
  std::optional<gid_t> gid;
  if (!config.group.empty()) {
    auto g = lookup_group(config.group);
    if (!g) return unexpected(path + ": " + g.error());
    gid = *g;
  }
  if (auto st = prepare_socket_path(path); !st) return st;

  boost::system::error_code ec;
  acceptor.open(stream_protocol(), ec);
  if (ec) return unexpected(path + ": socket: " + ec.message());
  set_cloexec(acceptor.native_handle());
  acceptor.bind(stream_protocol::endpoint(path), ec);
  if (ec) return unexpected(path + ": bind: " + ec.message());
  // From here on the file is ours: remove it again on any failure.
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    bound_dev = st.st_dev;
    bound_ino = st.st_ino;
    bound = true;
  }
  auto fail = [&](std::string message) -> Status {
    acceptor.close(ec);
    ::unlink(path.c_str());
    bound = false;
    return unexpected(path + ": " + std::move(message));
  };
  // Mode and group before listen: nobody can connect before they are right.
  if (::chmod(path.c_str(), static_cast<mode_t>(config.mode)) != 0) {
    return fail("chmod: " + errno_text(errno));
  }
  if (gid && ::chown(path.c_str(), static_cast<uid_t>(-1), *gid) != 0) {
    return fail("chown to group '" + config.group + "': " + errno_text(errno));
  }
  acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return fail("listen: " + ec.message());
  return {};
}

void ControlServer::Impl::shutdown() {
  if (stopped) return;
  stopped = true;
  boost::system::error_code ec;
  acceptor.close(ec);
  accept_retry.cancel();
  auto all = std::move(clients);
  clients.clear();
  for (auto& [id, c] : all) close_client(*c, "server shutting down");
  if (bound) {
    struct stat st {};
    if (::stat(config.socket_path.c_str(), &st) == 0 && st.st_dev == bound_dev &&
        st.st_ino == bound_ino) {
      ::unlink(config.socket_path.c_str());
    }
    bound = false;
  }
}

// --- accepting -------------------------------------------------------------------------------

void ControlServer::Impl::start_accept() {
  if (stopped) return;
  acceptor.async_accept([weak = weak_from_this()](const boost::system::error_code& ec,
                                                  stream_protocol::socket socket) {
    if (auto self = weak.lock()) self->on_accept(ec, std::move(socket));
  });
}

void ControlServer::Impl::on_accept(const boost::system::error_code& ec,
                                    stream_protocol::socket socket) {
  if (stopped || ec == asio::error::operation_aborted) return;
  if (ec) {
    spdlog::warn("ctl: accept failed: {}", ec.message());
    accept_retry.expires_after(kAcceptRetry);
    accept_retry.async_wait([weak = weak_from_this()](const boost::system::error_code& e) {
      if (auto self = weak.lock(); self && !e) self->start_accept();
    });
    return;
  }
  set_cloexec(socket.native_handle());
  if (clients.size() >= static_cast<std::size_t>(config.max_clients)) {
    reject(socket);
  } else {
    PeerCredentials peer;
    ucred cred{};
    socklen_t len = sizeof(cred);
    if (::getsockopt(socket.native_handle(), SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0) {
      peer.pid = static_cast<int>(cred.pid);
      peer.uid = static_cast<unsigned>(cred.uid);
      peer.gid = static_cast<unsigned>(cred.gid);
    }
    const std::uint64_t id = next_client++;
    auto c = std::make_shared<Client>(std::move(socket), id, peer);
    clients.emplace(id, c);
    ++stats.accepted;
    spdlog::info("ctl: client {} connected (uid {} pid {})", id, peer.uid, peer.pid);
    json h = hello.is_object() ? hello : json::object();
    h["type"] = "hello";
    h["proto"] = {{"major", ControlServer::kProtoMajor}, {"minor", ControlServer::kProtoMinor}};
    h["client"] = id;
    if (enqueue(*c, serialise(h))) start_read(c);
  }
  start_accept();
}

void ControlServer::Impl::reject(stream_protocol::socket& socket) {
  ++stats.rejected_full;
  spdlog::warn("ctl: refusing a connection: {} clients already connected", clients.size());
  const json error = {{"type", "error"},
                      {"error",
                       {{"code", "too_many_clients"},
                        {"message", "too many clients (" + std::to_string(config.max_clients) +
                                        "); try again later"}}}};
  const Line line = serialise(error);
  // A fresh socket's buffer takes a short line at once; never wait for it.
  const auto sent =
      ::send(socket.native_handle(), line->data(), line->size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  (void)sent;
  boost::system::error_code ec;
  socket.shutdown(stream_protocol::socket::shutdown_both, ec);
  socket.close(ec);
}

// --- reading ---------------------------------------------------------------------------------

void ControlServer::Impl::start_read(const std::shared_ptr<Client>& c) {
  if (c->closed || c->closing) return;
  c->socket.async_read_some(
      asio::buffer(c->read_buf),
      [weak = weak_from_this(), c](const boost::system::error_code& ec, std::size_t n) {
        if (auto self = weak.lock()) self->on_read(c, ec, n);
      });
}

void ControlServer::Impl::on_read(const std::shared_ptr<Client>& c,
                                  const boost::system::error_code& ec, std::size_t n) {
  if (c->closed || c->closing) return;
  if (ec) {
    if (ec == asio::error::eof) {
      // The client is done sending; it still gets the replies already queued.
      close_after_flush(c, "closed by the client");
    } else {
      close_client(*c, "read failed: " + ec.message());
    }
    return;
  }
  c->scanned = c->pending.size();  // a read starts only when no complete line is left
  c->pending.append(c->read_buf.data(), n);
  process_pending(c);
}

void ControlServer::Impl::process_pending(const std::shared_ptr<Client>& c) {
  if (c->closed || c->closing) return;
  std::string& pending = c->pending;
  std::size_t search = c->scanned;
  std::size_t start = 0;
  std::size_t handled = 0;
  bool too_long = false, more = false;
  for (;;) {
    const std::size_t nl = pending.find('\n', search);
    if (nl == std::string::npos) break;
    if (handled == kLinesPerTurn) {
      more = true;
      break;
    }
    const std::string_view line(pending.data() + start, nl - start);
    start = search = nl + 1;
    if (line.size() > config.max_line_bytes) {
      too_long = true;
      break;
    }
    // Handled now, before anything else is read: a command never waits for later input.
    handle_line(*c, line);
    ++handled;
    if (c->closed || c->closing) return;
  }
  if (!too_long) {
    pending.erase(0, start);
    c->scanned = more ? 0 : pending.size();
    too_long = !more && pending.size() > config.max_line_bytes;
  }
  if (too_long) {
    // The framing is lost: answer once, then close.
    ++stats.oversize_lines;
    spdlog::warn("ctl: client {} sent a line over {} bytes; disconnecting", c->id,
                 config.max_line_bytes);
    pending.clear();
    pending.shrink_to_fit();
    reply_error(*c, nullptr, "line_too_long",
                "request line longer than " + std::to_string(config.max_line_bytes) +
                    " bytes; closing the connection");
    close_after_flush(c, "line too long");
    return;
  }
  if (more) {
    // A burst of requests yields to the loop (the streaming tick, other clients) between
    // turns, so a flood cannot hold up a tick or another client's emergency stop.
    asio::post(io, [weak = weak_from_this(), c] {
      if (auto self = weak.lock()) self->process_pending(c);
    });
    return;
  }
  start_read(c);
}

void ControlServer::Impl::handle_line(Client& c, std::string_view line) {
  auto parsed = parse_request_line(line);
  if (!parsed) return;  // blank
  ++stats.requests;
  if (!parsed->has_value()) {
    const RejectedRequest& r = parsed->error();
    reply_error(c, r.id, r.error.code, r.error.message);
    return;
  }
  ParsedRequest& request = parsed->value();
  if (spdlog::should_log(spdlog::level::debug)) {
    spdlog::debug("ctl: client {} cmd {} id {}", c.id, request.cmd,
                  request.id.dump(-1, ' ', false, json::error_handler_t::replace));
  }
  if (request.cmd == "subscribe") {
    handle_subscribe(c, request.id, request.body);
  } else if (request.cmd == "unsubscribe") {
    c.subscribed = false;
    c.kinds.reset();
    reply_ok(c, request.id, {{"subscribed", false}});
  } else {
    dispatch(c, std::move(request.id), std::move(request.cmd), std::move(request.body));
  }
}

void ControlServer::Impl::handle_subscribe(Client& c, const json& id, const json& request) {
  std::optional<std::set<std::string, std::less<>>> kinds;
  if (const auto it = request.find("events"); it != request.end() && !it->is_null()) {
    if (!it->is_array()) {
      reply_error(c, id, "bad_request", "\"events\" must be an array of event kinds");
      return;
    }
    kinds.emplace();
    for (const auto& k : *it) {
      if (!k.is_string()) {
        reply_error(c, id, "bad_request", "\"events\" must be an array of strings");
        return;
      }
      kinds->insert(k.get<std::string>());
    }
    if (kinds->empty()) kinds.reset();  // [] means no filter
  }
  c.subscribed = true;
  c.kinds = std::move(kinds);
  json result = {{"subscribed", true}};
  if (c.kinds) result["events"] = *c.kinds;
  reply_ok(c, id, std::move(result));
}

void ControlServer::Impl::dispatch(Client& c, json id, std::string cmd, json request) {
  const ControlRequest r{c.id, c.peer, std::move(id), std::move(cmd), std::move(request)};
  std::optional<Result<json, ControlError>> result;
  try {
    result.emplace(handler ? handler(r)
                           : Result<json, ControlError>(unexpected(
                                 ControlError{"unknown_command", "no commands available"})));
  } catch (const std::exception& e) {
    spdlog::error("ctl: command '{}' from client {} failed with an exception: {}", r.cmd, c.id,
                  e.what());
  } catch (...) {
    spdlog::error("ctl: command '{}' from client {} failed with an unknown exception", r.cmd, c.id);
  }
  // The handler may have published an event that disconnected this (slow) client.
  if (c.closed || c.closing) return;
  if (!result) {
    reply_error(c, r.id, "internal", "internal error while handling '" + r.cmd + "'");
  } else if (result->has_value()) {
    reply_ok(c, r.id, std::move(*result).value());
  } else {
    const ControlError& e = result->error();
    reply_error(c, r.id, e.code.empty() ? "internal" : e.code, e.message);
  }
}

// --- writing ---------------------------------------------------------------------------------

void ControlServer::Impl::reply_ok(Client& c, const json& id, json result) {
  enqueue(c, std::make_shared<const std::string>(reply_line(id, std::move(result))));
}

void ControlServer::Impl::reply_error(Client& c, const json& id, const std::string& code,
                                      const std::string& message) {
  ++stats.errors;
  spdlog::debug("ctl: client {} error {}: {}", c.id, code, message);
  enqueue(c, std::make_shared<const std::string>(
                 reply_line(id, unexpected(ControlError{code, message}))));
}

bool ControlServer::Impl::enqueue(Client& c, Line line) {
  if (c.closed) return false;
  if (c.queued_bytes + line->size() > config.max_output_bytes) {
    ++stats.slow_disconnects;
    spdlog::warn(
        "ctl: client {} is not reading its output ({} bytes queued, limit {}); "
        "disconnecting",
        c.id, c.queued_bytes, config.max_output_bytes);
    close_client(c, "too slow");
    return false;
  }
  c.queued_bytes += line->size();
  stats.queued_bytes += line->size();
  c.queue.push_back(std::move(line));
  if (!c.writing) start_write(c.shared_from_this());
  return true;
}

void ControlServer::Impl::start_write(const std::shared_ptr<Client>& c) {
  if (c->closed || c->writing || c->queue.empty()) return;
  c->writing = true;
  c->buffers.clear();
  std::size_t bytes = 0;
  while (!c->queue.empty() && c->inflight.size() < kMaxGatherLines &&
         (c->inflight.empty() || bytes + c->queue.front()->size() <= kMaxGatherBytes)) {
    bytes += c->queue.front()->size();
    c->buffers.push_back(asio::buffer(*c->queue.front()));
    c->inflight.push_back(std::move(c->queue.front()));
    c->queue.pop_front();
  }
  asio::async_write(c->socket, c->buffers,
                    [weak = weak_from_this(), c](const boost::system::error_code& ec, std::size_t) {
                      if (auto self = weak.lock()) self->on_write(c, ec);
                    });
}

void ControlServer::Impl::on_write(const std::shared_ptr<Client>& c,
                                   const boost::system::error_code& ec) {
  std::size_t bytes = 0;
  for (const auto& l : c->inflight) bytes += l->size();
  c->inflight.clear();
  c->buffers.clear();
  c->writing = false;
  if (c->closed) return;  // its bytes were discounted when it was closed
  c->queued_bytes -= bytes;
  stats.queued_bytes -= bytes;
  if (ec) {
    close_client(*c, "write failed: " + ec.message());
  } else if (!c->queue.empty()) {
    start_write(c);
  } else if (c->closing) {
    close_client(*c, c->close_reason);
  }
}

void ControlServer::Impl::close_after_flush(const std::shared_ptr<Client>& c, std::string reason) {
  if (c->closed) return;
  c->closing = true;
  c->close_reason = std::move(reason);
  if (!c->writing && c->queue.empty()) {
    close_client(*c, c->close_reason);
    return;
  }
  c->linger.expires_after(kCloseLinger);
  c->linger.async_wait([weak = weak_from_this(), c](const boost::system::error_code& e) {
    if (auto self = weak.lock(); self && !e && !c->closed) {
      self->close_client(*c, c->close_reason + " (output not taken)");
    }
  });
}

void ControlServer::Impl::close_client(Client& c, const std::string& reason) {
  if (c.closed) return;
  c.closed = true;
  c.closing = true;
  stats.queued_bytes -= c.queued_bytes;
  c.queued_bytes = 0;
  c.queue.clear();  // inflight stays until the aborted write completes
  boost::system::error_code ec;
  c.linger.cancel();
  c.socket.shutdown(stream_protocol::socket::shutdown_both, ec);
  c.socket.close(ec);
  clients.erase(c.id);  // may destroy c's last owner but one: callers hold a shared_ptr
  spdlog::info("ctl: client {} disconnected ({})", c.id, reason);
}

// --- one line, without a connection ---------------------------------------------------------

std::optional<Result<ParsedRequest, RejectedRequest>> parse_request_line(std::string_view line) {
  using Parsed = Result<ParsedRequest, RejectedRequest>;
  auto reject = [](json id, std::string message) -> Parsed {
    return unexpected(
        RejectedRequest{std::move(id), ControlError{"bad_request", std::move(message)}});
  };
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (blank(line)) return std::nullopt;
  json request;
  try {
    request = json::parse(line);
  } catch (const json::exception& e) {
    return reject(nullptr, "invalid JSON: " + json_error_text(e));
  }
  if (!request.is_object()) {
    return reject(nullptr,
                  std::string("a request must be a JSON object, not ") + request.type_name());
  }
  json id = nullptr;
  if (const auto it = request.find("id"); it != request.end()) {
    if (it->is_structured()) {
      return reject(nullptr, "\"id\" must be a string, number, boolean or null");
    }
    id = *it;
  }
  const auto cmd = request.find("cmd");
  if (cmd == request.end()) return reject(std::move(id), "missing \"cmd\"");
  if (!cmd->is_string()) {
    return reject(std::move(id), std::string("\"cmd\" must be a string, not ") + cmd->type_name());
  }
  std::string name = cmd->get<std::string>();
  return Parsed(ParsedRequest{std::move(id), std::move(name), std::move(request)});
}

std::string reply_line(const json& id, Result<json, ControlError> outcome) {
  if (outcome.has_value()) {
    json result = std::move(outcome).value();
    if (result.is_null()) result = json::object();
    return serialise_text(
        {{"type", "reply"}, {"id", id}, {"ok", true}, {"result", std::move(result)}});
  }
  const ControlError& e = outcome.error();
  return serialise_text(
      {{"type", "reply"},
       {"id", id},
       {"ok", false},
       {"error", {{"code", e.code.empty() ? "internal" : e.code}, {"message", e.message}}}});
}

// --- ControlServer ---------------------------------------------------------------------------

Result<std::unique_ptr<ControlServer>> ControlServer::open(asio::io_context& io,
                                                           ControlServerConfig config,
                                                           ControlHandler handler,
                                                           json hello_info) {
  auto impl =
      std::make_shared<Impl>(io, std::move(config), std::move(handler), std::move(hello_info));
  if (auto st = impl->bind_and_listen(); !st) return unexpected(st.error());
  spdlog::info("ctl: listening on {}", impl->config.socket_path);
  impl->start_accept();
  return std::unique_ptr<ControlServer>(new ControlServer(std::move(impl)));
}

ControlServer::ControlServer(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}

ControlServer::~ControlServer() {
  if (impl_) impl_->shutdown();
}

void ControlServer::publish_event(json event) {
  if (!event.is_object()) {
    spdlog::warn("ctl: dropping an event that is not an object");
    return;
  }
  event["type"] = "event";
  std::string_view kind;
  if (const auto it = event.find("kind"); it != event.end() && it->is_string()) {
    kind = it->get_ref<const std::string&>();
  }
  Line line;  // serialised once, for the first client that takes it
  for (auto it = impl_->clients.begin(); it != impl_->clients.end();) {
    const std::shared_ptr<Client> c = it->second;
    ++it;  // enqueue may erase c
    if (!c->subscribed || c->closing) continue;
    if (c->kinds && c->kinds->find(kind) == c->kinds->end()) continue;
    if (!line) line = serialise(event);
    impl_->enqueue(*c, line);
  }
}

std::size_t ControlServer::clients() const {
  return impl_->clients.size();
}

std::size_t ControlServer::subscribers() const {
  std::size_t n = 0;
  for (const auto& [id, c] : impl_->clients) n += c->subscribed && !c->closing ? 1 : 0;
  return n;
}

const ControlServerConfig& ControlServer::config() const {
  return impl_->config;
}

ControlServer::Stats ControlServer::stats() const {
  return impl_->stats;
}

}  // namespace flockd::daemon
