#include "web/web_server.hpp"

#include <spdlog/spdlog.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <deque>
#include <map>
#include <optional>

#include "base/listen_address.hpp"
#include "web/web_assets.hpp"

namespace flockd::web {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using json = nlohmann::json;
using error_code = boost::system::error_code;

namespace {

using Message = std::shared_ptr<const std::string>;
using SteadyClock = std::chrono::steady_clock;

SteadyClock::duration span(double s) {
  return std::chrono::duration_cast<SteadyClock::duration>(std::chrono::duration<double>(s));
}

Message serialise(const json& j) {
  return std::make_shared<const std::string>(
      j.dump(-1, ' ', false, json::error_handler_t::replace));
}

std::string error_reply(const json& id, std::string_view code, std::string_view message) {
  const json r{{"type", "reply"},
               {"id", id},
               {"ok", false},
               {"error", {{"code", code}, {"message", message}}}};
  return r.dump(-1, ' ', false, json::error_handler_t::replace);
}

// Request headers above this are refused (431) before any body is read; a GET has none.
constexpr std::uint32_t kHeaderLimit = 8 * 1024;
constexpr std::uint64_t kBodyLimit = 8 * 1024;
constexpr auto kAcceptRetry = std::chrono::milliseconds(100);

// Every response carries the same hardening: the page runs only its own script, connects
// only back to its server, and cannot be framed by another site.
template <class Body>
void harden(http::response<Body>& res) {
  res.set(http::field::server, "flockd");
  res.set(http::field::cache_control, "no-store");
  res.set("X-Content-Type-Options", "nosniff");
  res.set("X-Frame-Options", "DENY");
  res.set("Referrer-Policy", "no-referrer");
  res.set("Content-Security-Policy",
          "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
          "connect-src 'self'; frame-ancestors 'none'");
}

std::string_view path_of(std::string_view target) {
  const auto q = target.find_first_of("?#");
  return q == std::string_view::npos ? target : target.substr(0, q);
}

// A browser sends Origin on every WebSocket; another site's page must not read the swarm's
// frames through the operator's browser (cross-site WebSocket hijacking).
bool same_origin(const http::request<http::string_body>& req) {
  const auto origin = req.find(http::field::origin);
  if (origin == req.end()) return true;  // not a browser: the token guards commands
  const auto host = req.find(http::field::host);
  if (host == req.end()) return false;
  const std::string_view o(origin->value().data(), origin->value().size());
  const std::string_view h(host->value().data(), host->value().size());
  for (std::string_view scheme : {"http://", "https://"}) {
    if (o.size() == scheme.size() + h.size() && o.substr(0, scheme.size()) == scheme &&
        o.substr(scheme.size()) == h) {
      return true;
    }
  }
  return false;
}

// A page fetched through a name that resolves to the station (DNS rebinding) carries that
// name in Host: on a loopback address only loopback names are ours. A server on another
// address was opened to the network on purpose and takes any Host.
bool host_allowed(const http::request<http::string_body>& req, const tcp::endpoint& bound) {
  if (!bound.address().is_loopback()) return true;
  const auto host = req.find(http::field::host);
  if (host == req.end()) return false;
  std::string_view h(host->value().data(), host->value().size());
  const std::string port = ":" + std::to_string(bound.port());
  if (h.size() <= port.size() || h.substr(h.size() - port.size()) != port) return false;
  h.remove_suffix(port.size());
  if (h == "localhost" || h == "[::1]") return true;
  error_code ec;
  const auto a = asio::ip::make_address_v4(std::string(h), ec);
  return !ec && a.is_loopback();
}

// A forbidden command is logged this many times a client, then only counted (a page
// without its token, or a script probing, must not flood the journal from the loop thread).
constexpr int kForbiddenLogs = 3;
// A pipelined or keep-alive HTTP connection serves this many requests, then is closed.
constexpr int kRequestsPerConnection = 100;

}  // namespace

struct WsSession;
struct HttpSession;

struct WebServer::Impl : std::enable_shared_from_this<Impl> {
  Impl(asio::io_context& context, WebServerConfig c, CommandHandler h)
      : io(context),
        acceptor(context),
        config(std::move(c)),
        handler(std::move(h)),
        accept_retry(context) {}

  void start_accept();
  void on_accept(const error_code& ec, tcp::socket socket);
  void upgrade(tcp::socket socket, http::request<http::string_body> req);
  void broadcast(const Message& m, bool frame);
  void close_all();

  asio::io_context& io;
  tcp::acceptor acceptor;
  WebServerConfig config;
  CommandHandler handler;
  Message hello;
  std::map<std::uint64_t, std::weak_ptr<WsSession>> sessions;
  std::map<std::uint64_t, std::weak_ptr<HttpSession>> http_sessions;
  std::uint64_t next_id = 1;
  std::size_t pending_upgrades = 0;  // handshakes under way: they count against max_clients
  tcp::endpoint bound;
  Stats stats;
  asio::steady_timer accept_retry;
  bool closed = false;

  // A slot for one more WebSocket client: free, or made by closing the oldest client that
  // never showed the token (a read-only page cannot lock the operator out). False when
  // every client has the token.
  bool make_room();
};

// One WebSocket client.
struct WsSession : std::enable_shared_from_this<WsSession> {
  WsSession(tcp::socket socket, std::uint64_t number, std::weak_ptr<WebServer::Impl> owner)
      : ws(std::move(socket)), id(number), server(std::move(owner)) {}

  void start(http::request<http::string_body> req);
  void read();
  void on_read(const error_code& ec);
  void handle(std::string_view text, WebServer::Impl& srv);
  void enqueue(Message m, bool frame);
  void write_next();
  bool stalled(SteadyClock::time_point now, double stall_s) const {
    return writing && now - write_started > span(stall_s);
  }
  // Closes the socket (pending operations end with operation_aborted) and leaves the
  // server's table. Idempotent.
  void finish();

  websocket::stream<beast::tcp_stream> ws;
  std::uint64_t id;
  std::weak_ptr<WebServer::Impl> server;
  beast::flat_buffer in;
  std::deque<Message> queue;  // hello, events, replies: in order, bounded by bytes
  Message frame;              // the newest frame not yet written (frames coalesce)
  Message in_flight;          // the message being written, kept alive until it is
  std::size_t queued_bytes = 0;
  bool writing = false;
  SteadyClock::time_point write_started{};
  bool registered = false;
  bool finished = false;
  bool authenticated = false;  // has sent the token: never evicted for a newcomer
  int forbidden_logged = 0;
};

// One HTTP connection: static assets, or the upgrade to a WsSession.
struct HttpSession : std::enable_shared_from_this<HttpSession> {
  HttpSession(tcp::socket socket, std::uint64_t number, std::weak_ptr<WebServer::Impl> owner)
      : stream(std::move(socket)), id(number), server(std::move(owner)) {}

  void read();
  void on_read(const error_code& ec);
  void respond(http::status status, std::string_view type, std::string body, bool keep_alive,
               bool head, unsigned version);
  void finish();

  beast::tcp_stream stream;
  std::uint64_t id;
  std::weak_ptr<WebServer::Impl> server;
  beast::flat_buffer buffer;
  std::optional<http::request_parser<http::string_body>> parser;
  http::response<http::string_body> response;
  bool finished = false;
  int requests = 0;
};

// ---- WsSession ----

void WsSession::start(http::request<http::string_body> req) {
  auto srv = server.lock();
  if (!srv) return;
  beast::get_lowest_layer(ws).expires_never();
  websocket::stream_base::timeout t{};
  t.handshake_timeout = span(srv->config.http_timeout_s);
  t.idle_timeout = span(srv->config.idle_s);
  t.keep_alive_pings = true;
  ws.set_option(t);
  ws.read_message_max(srv->config.max_message_bytes);
  ws.auto_fragment(false);  // one frame a message: simpler for every client, no cost here
  ws.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, "flockd"); }));
  ++srv->pending_upgrades;
  ws.async_accept(req, [self = shared_from_this()](const error_code& ec) {
    auto s = self->server.lock();
    if (s) --s->pending_upgrades;
    if (!s || s->closed) return self->finish();
    if (ec) {
      // Beast has answered a bad upgrade (no key, wrong version) with a 400 already.
      ++s->stats.http_errors;
      spdlog::debug("web: client {}: upgrade refused: {}", self->id, ec.message());
      return self->finish();
    }
    s->sessions.emplace(self->id, self);
    self->registered = true;
    ++s->stats.accepted;
    s->stats.clients = s->sessions.size();
    spdlog::info("web: client {} connected ({} now)", self->id, s->stats.clients);
    if (s->hello) self->enqueue(s->hello, false);
    self->read();
  });
}

void WsSession::read() {
  ws.async_read(
      in, [self = shared_from_this()](const error_code& ec, std::size_t) { self->on_read(ec); });
}

void WsSession::on_read(const error_code& ec) {
  auto srv = server.lock();
  if (!srv || finished) return finish();
  if (ec) {
    if (ec != websocket::error::closed && ec != asio::error::operation_aborted &&
        ec != asio::error::eof && ec != beast::error::timeout) {
      ++srv->stats.closed_on_error;
      spdlog::info("web: client {} closed: {}", id, ec.message());
    } else if (ec == beast::error::timeout) {
      ++srv->stats.dropped_stalled;
      spdlog::info("web: client {} dropped: silent through a ping", id);
    }
    return finish();
  }
  ++srv->stats.messages;
  if (!ws.got_text()) {
    enqueue(std::make_shared<const std::string>(
                error_reply(nullptr, "bad_request", "text messages only")),
            false);
  } else {
    const auto data = in.cdata();
    handle(std::string_view(static_cast<const char*>(data.data()), data.size()), *srv);
  }
  in.consume(in.size());
  if (!finished) read();
}

void WsSession::handle(std::string_view text, WebServer::Impl& srv) {
  auto answer = [this](std::string line) {
    enqueue(std::make_shared<const std::string>(std::move(line)), false);
  };
  json request = json::parse(text, nullptr, false);
  if (request.is_discarded() || !request.is_object()) {
    return answer(error_reply(nullptr, "bad_request", "a message is one JSON object"));
  }
  json request_id = nullptr;
  if (const auto it = request.find("id"); it != request.end()) {
    // As the control socket: an id is a scalar (a nested one would be copied and dumped
    // recursively into every reply).
    if (it->is_structured()) {
      return answer(
          error_reply(nullptr, "bad_request", "\"id\" must be a string, number, boolean or null"));
    }
    request_id = *it;
  }
  const auto cmd = request.find("cmd");
  if (cmd == request.end() || !cmd->is_string()) {
    return answer(error_reply(request_id, "bad_request", "\"cmd\" (a string) is missing"));
  }
  if (!srv.config.token.empty()) {
    const auto token = request.find("token");
    if (token == request.end() || !token->is_string() ||
        !token_matches(srv.config.token, token->get_ref<const std::string&>())) {
      ++srv.stats.forbidden;
      if (forbidden_logged < kForbiddenLogs) {
        ++forbidden_logged;
        const std::string& name = cmd->get_ref<const std::string&>();
        spdlog::info("web: client {}: \"{}\" refused: no valid token{}", id,
                     name.size() > 40 ? name.substr(0, 40) + "..." : name,
                     forbidden_logged == kForbiddenLogs ? " (more are only counted)" : "");
      }
      return answer(error_reply(request_id, "forbidden",
                                "commands need the token: `flockctl web-url` prints the page's "
                                "address with it"));
    }
    authenticated = true;
  }
  // The page shows the token as soon as it has one, so that it keeps its slot.
  if (cmd->get_ref<const std::string&>() == "auth") {
    const json r{
        {"type", "reply"}, {"id", request_id}, {"ok", true}, {"result", {{"commands", true}}}};
    return answer(r.dump());
  }
  request.erase("token");
  if (!srv.handler) {
    return answer(error_reply(request_id, "unknown_command", "this server takes no commands"));
  }
  std::string reply;
  try {
    reply = srv.handler(request);
  } catch (const std::exception& e) {
    spdlog::error("web: client {}: handler threw: {}", id, e.what());
    reply = error_reply(request_id, "internal", "internal error");
  } catch (...) {
    spdlog::error("web: client {}: handler threw", id);
    reply = error_reply(request_id, "internal", "internal error");
  }
  answer(std::move(reply));
}

void WsSession::enqueue(Message m, bool is_frame) {
  auto srv = server.lock();
  if (!srv || finished) return;
  if (is_frame) {
    if (frame) {
      ++srv->stats.frames_coalesced;
      queued_bytes -= frame->size();
      srv->stats.queued_bytes -= frame->size();
    }
    frame = std::move(m);
    queued_bytes += frame->size();
    srv->stats.queued_bytes += frame->size();
  } else {
    queued_bytes += m->size();
    srv->stats.queued_bytes += m->size();
    queue.push_back(std::move(m));
  }
  if (queued_bytes > srv->config.max_queue_bytes) {
    ++srv->stats.dropped_slow;
    spdlog::warn("web: client {} dropped: {} bytes queued (at most {})", id, queued_bytes,
                 srv->config.max_queue_bytes);
    return finish();
  }
  if (!writing) write_next();
}

void WsSession::write_next() {
  auto srv = server.lock();
  if (!srv || finished) return;
  if (!queue.empty()) {
    in_flight = std::move(queue.front());
    queue.pop_front();
  } else if (frame) {
    in_flight = std::move(frame);
    frame.reset();
  } else {
    return;
  }
  queued_bytes -= in_flight->size();
  srv->stats.queued_bytes -= in_flight->size();
  writing = true;
  write_started = SteadyClock::now();
  ws.text(true);
  ws.async_write(asio::buffer(*in_flight),
                 [self = shared_from_this()](const error_code& ec, std::size_t) {
                   self->writing = false;
                   self->in_flight.reset();
                   if (ec) return self->finish();
                   self->write_next();
                 });
}

void WsSession::finish() {
  if (finished) return;
  finished = true;
  error_code ec;
  auto& socket = beast::get_lowest_layer(ws).socket();
  socket.shutdown(tcp::socket::shutdown_both, ec);
  socket.close(ec);
  auto srv = server.lock();
  if (!srv) return;
  srv->stats.queued_bytes -= queued_bytes;
  queued_bytes = 0;
  queue.clear();
  frame.reset();
  if (registered) {
    srv->sessions.erase(id);
    srv->stats.clients = srv->sessions.size();
    spdlog::info("web: client {} gone ({} now)", id, srv->stats.clients);
  }
}

// ---- HttpSession ----

void HttpSession::read() {
  auto srv = server.lock();
  if (!srv || finished) return finish();
  if (++requests > kRequestsPerConnection) return finish();
  parser.emplace();
  parser->header_limit(kHeaderLimit);
  parser->body_limit(kBodyLimit);
  stream.expires_after(span(srv->config.http_timeout_s));
  http::async_read(
      stream, buffer, *parser,
      [self = shared_from_this()](const error_code& ec, std::size_t) { self->on_read(ec); });
}

void HttpSession::on_read(const error_code& ec) {
  auto srv = server.lock();
  if (!srv || srv->closed) return finish();
  if (ec == http::error::end_of_stream || ec == asio::error::eof ||
      ec == asio::error::operation_aborted || ec == beast::error::timeout) {
    return finish();
  }
  if (ec) {
    ++srv->stats.http_requests;
    ++srv->stats.http_errors;
    const bool too_big = ec == http::error::header_limit || ec == http::error::body_limit;
    respond(too_big ? http::status::request_header_fields_too_large : http::status::bad_request,
            "text/plain; charset=utf-8", too_big ? "request too large\n" : "bad request\n", false,
            false, 11);
    return;
  }
  http::request<http::string_body> req = parser->release();
  const std::string_view target(req.target().data(), req.target().size());
  if (!host_allowed(req, srv->bound)) {
    ++srv->stats.http_requests;
    ++srv->stats.http_errors;
    return respond(http::status::forbidden, "text/plain; charset=utf-8",
                   "this station is served as 127.0.0.1 or localhost only\n", false, false,
                   req.version());
  }
  if (websocket::is_upgrade(req)) {
    if (path_of(target) != "/ws") {
      ++srv->stats.http_requests;
      ++srv->stats.http_errors;
      return respond(http::status::not_found, "text/plain; charset=utf-8",
                     "the WebSocket is at /ws\n", false, false, req.version());
    }
    if (!same_origin(req)) {
      ++srv->stats.http_requests;
      ++srv->stats.http_errors;
      spdlog::warn("web: refusing a WebSocket from another origin");
      return respond(http::status::forbidden, "text/plain; charset=utf-8",
                     "cross-origin WebSocket refused\n", false, false, req.version());
    }
    if (!srv->make_room()) {
      ++srv->stats.rejected_full;
      ++srv->stats.http_requests;
      ++srv->stats.http_errors;
      spdlog::warn("web: refusing a client: {} connected already", srv->sessions.size());
      return respond(http::status::service_unavailable, "text/plain; charset=utf-8",
                     "too many clients\n", false, false, req.version());
    }
    finished = true;  // the socket moves on; this session ends
    srv->http_sessions.erase(id);
    srv->upgrade(stream.release_socket(), std::move(req));
    return;
  }
  ++srv->stats.http_requests;
  const bool head = req.method() == http::verb::head;
  if (req.method() != http::verb::get && !head) {
    ++srv->stats.http_errors;
    return respond(http::status::method_not_allowed, "text/plain; charset=utf-8", "GET only\n",
                   false, false, req.version());
  }
  const Asset* asset = find_asset(target);
  if (asset == nullptr) {
    ++srv->stats.http_errors;
    return respond(http::status::not_found, "text/plain; charset=utf-8", "not found\n",
                   req.keep_alive(), head, req.version());
  }
  respond(http::status::ok, asset->content_type, std::string(asset->body), req.keep_alive(), head,
          req.version());
}

void HttpSession::respond(http::status status, std::string_view type, std::string body,
                          bool keep_alive, bool head, unsigned version) {
  response = http::response<http::string_body>{status, version};
  harden(response);
  response.set(http::field::content_type, beast::string_view(type.data(), type.size()));
  response.keep_alive(keep_alive);
  response.body() = std::move(body);
  response.prepare_payload();
  if (head) response.body().clear();
  http::async_write(stream, response,
                    [self = shared_from_this(), keep_alive](const error_code& ec, std::size_t) {
                      if (ec || !keep_alive) return self->finish();
                      self->read();
                    });
}

void HttpSession::finish() {
  if (finished) return;
  finished = true;
  error_code ec;
  stream.socket().shutdown(tcp::socket::shutdown_both, ec);
  stream.socket().close(ec);
  if (auto srv = server.lock()) srv->http_sessions.erase(id);
}

// ---- the server ----

void WebServer::Impl::start_accept() {
  if (closed) return;
  acceptor.async_accept([weak = weak_from_this()](const error_code& ec, tcp::socket socket) {
    if (auto self = weak.lock()) self->on_accept(ec, std::move(socket));
  });
}

void WebServer::Impl::on_accept(const error_code& ec, tcp::socket socket) {
  if (closed || ec == asio::error::operation_aborted) return;
  if (ec) {
    // Out of descriptors (EMFILE) and the like: try again shortly instead of spinning.
    spdlog::warn("web: accept: {}", ec.message());
    accept_retry.expires_after(kAcceptRetry);
    accept_retry.async_wait([weak = weak_from_this()](const error_code& e) {
      if (auto self = weak.lock(); self && !e) self->start_accept();
    });
    return;
  }
  if (http_sessions.size() >= config.max_http_connections) {
    // Full: the oldest connection makes way (held-open connections cannot keep the page
    // from loading; each is a request or a keep-alive wait).
    if (auto oldest = http_sessions.begin()->second.lock()) {
      oldest->finish();
    } else {
      http_sessions.erase(http_sessions.begin());
    }
  }
  {
    error_code ignored;
    socket.set_option(tcp::no_delay(true), ignored);
    const std::uint64_t id = next_id++;
    auto s = std::make_shared<HttpSession>(std::move(socket), id, weak_from_this());
    http_sessions.emplace(id, s);
    s->read();
  }
  start_accept();
}

bool WebServer::Impl::make_room() {
  if (sessions.size() + pending_upgrades < config.max_clients) return true;
  std::shared_ptr<WsSession> oldest;
  for (auto& [id, w] : sessions) {  // by id: the oldest first
    auto s = w.lock();
    if (s && !s->authenticated) {
      oldest = std::move(s);
      break;
    }
  }
  if (!oldest) return false;
  ++stats.evicted;
  spdlog::info("web: client {} closed for a newcomer: {} connected, it never showed the token",
               oldest->id, sessions.size());
  oldest->finish();
  return sessions.size() + pending_upgrades < config.max_clients;
}

void WebServer::Impl::upgrade(tcp::socket socket, http::request<http::string_body> req) {
  auto s = std::make_shared<WsSession>(std::move(socket), next_id++, weak_from_this());
  s->start(std::move(req));
}

void WebServer::Impl::broadcast(const Message& m, bool is_frame) {
  const auto now = SteadyClock::now();
  // Copies first: enqueue may drop a client, which erases it from the table.
  std::vector<std::shared_ptr<WsSession>> live;
  live.reserve(sessions.size());
  for (auto& [id, w] : sessions) {
    if (auto s = w.lock()) live.push_back(std::move(s));
  }
  for (auto& s : live) {
    if (s->stalled(now, config.stall_s)) {
      ++stats.dropped_stalled;
      spdlog::warn("web: client {} dropped: a write pending for over {} s", s->id, config.stall_s);
      s->finish();
      continue;
    }
    s->enqueue(m, is_frame);
  }
}

void WebServer::Impl::close_all() {
  closed = true;
  error_code ec;
  acceptor.close(ec);
  accept_retry.cancel();
  std::vector<std::shared_ptr<WsSession>> ws;
  for (auto& [id, w] : sessions) {
    if (auto s = w.lock()) ws.push_back(std::move(s));
  }
  for (auto& s : ws) s->finish();
  std::vector<std::shared_ptr<HttpSession>> hs;
  for (auto& [id, w] : http_sessions) {
    if (auto s = w.lock()) hs.push_back(std::move(s));
  }
  for (auto& s : hs) s->finish();
  sessions.clear();
  http_sessions.clear();
}

Result<std::unique_ptr<WebServer>> WebServer::open(asio::io_context& io, WebServerConfig config,
                                                   json hello, CommandHandler handler) {
  auto address = parse_listen(config.listen);
  if (!address) return unexpected("web.listen " + address.error());
  error_code ec;
  const auto ip = asio::ip::make_address(address->address, ec);
  if (ec) return unexpected("web.listen \"" + config.listen + "\": " + ec.message());
  auto impl = std::make_shared<Impl>(io, std::move(config), std::move(handler));
  const tcp::endpoint endpoint(ip, address->port);
  impl->acceptor.open(endpoint.protocol(), ec);
  if (!ec) impl->acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) impl->acceptor.bind(endpoint, ec);
  if (!ec) impl->acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return unexpected("web.listen " + impl->config.listen + ": " + ec.message());
  impl->bound = impl->acceptor.local_endpoint(ec);
  std::unique_ptr<WebServer> server(new WebServer(impl));
  server->set_hello(std::move(hello));
  impl->start_accept();
  spdlog::info("web: serving the live view on http://{}/", server->address());
  return server;
}

WebServer::WebServer(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}
WebServer::~WebServer() {
  impl_->close_all();
}

void WebServer::set_handler(CommandHandler handler) {
  impl_->handler = std::move(handler);
}
void WebServer::set_token(std::string token) {
  impl_->config.token = std::move(token);
}

void WebServer::set_hello(json hello) {
  if (!hello.is_object()) hello = json::object();
  hello["type"] = "hello";
  impl_->hello = serialise(hello);
}

void WebServer::publish_frame(json frame) {
  if (impl_->sessions.empty()) return;
  frame["type"] = "frame";
  impl_->broadcast(serialise(frame), true);
}

void WebServer::publish_event(json event) {
  if (impl_->sessions.empty()) return;
  event["type"] = "event";
  impl_->broadcast(serialise(event), false);
}

std::string WebServer::address() const {
  error_code ec;
  const auto ep = impl_->acceptor.local_endpoint(ec);
  if (ec) return impl_->config.listen;
  const auto a = ep.address();
  return (a.is_v6() ? "[" + a.to_string() + "]" : a.to_string()) + ":" + std::to_string(ep.port());
}

const WebServerConfig& WebServer::config() const {
  return impl_->config;
}
WebServer::Stats WebServer::stats() const {
  return impl_->stats;
}

bool token_matches(std::string_view expected, std::string_view given) {
  // The length is not secret (always 32 hex digits); the contents are compared in full.
  if (expected.size() != given.size() || expected.empty()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    diff |= static_cast<unsigned char>(expected[i] ^ given[i]);
  }
  return diff == 0;
}

}  // namespace flockd::web
