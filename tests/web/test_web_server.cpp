// The live view's server on a real loopback socket: the page, the upgrade's checks, the
// token, and the bounds that keep a browser from ever holding up the daemon's loop. The
// clients are Beast's own, blocking, on a thread of their own; the server runs on the test
// thread's io_context, as it runs on the daemon's.

#include <doctest/doctest.h>

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <future>
#include <string>
#include <thread>

#include "web/web_assets.hpp"
#include "web/web_server.hpp"

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using json = nlohmann::json;
using namespace flockd;

constexpr const char* kToken = "0123456789abcdef0123456789abcdef";

struct Fixture {
  asio::io_context io;
  std::unique_ptr<web::WebServer> server;
  std::vector<json> handled;  // what the handler was given
  std::uint16_t port = 0;

  explicit Fixture(web::WebServerConfig c = {}) {
    c.listen = "127.0.0.1:0";
    if (c.token.empty()) c.token = kToken;
    auto s = web::WebServer::open(io, c, json{{"mode", "live"}, {"scene", {{"drones", 3}}}},
                                  [this](const json& request) {
                                    handled.push_back(request);
                                    return json{{"type", "reply"},
                                                {"id", request.value("id", json())},
                                                {"ok", true},
                                                {"result", {{"echo", request["cmd"]}}}}
                                        .dump();
                                  });
    REQUIRE(s.has_value());
    server = std::move(*s);
    const std::string a = server->address();
    port = static_cast<std::uint16_t>(std::stoi(a.substr(a.rfind(':') + 1)));
  }

  // Runs the server's loop until `done` is ready (or 10 s pass: a failure, not a hang).
  template <class T>
  T run_until(std::future<T>& done) {
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (done.wait_for(std::chrono::seconds(0)) != std::future_status::ready) {
      io.run_for(std::chrono::milliseconds(5));
      REQUIRE(std::chrono::steady_clock::now() < give_up);
    }
    return done.get();
  }
  // Runs the loop while `cond` holds (at most 10 s: a failure, not a hang).
  template <class F>
  void run_while(F cond) {
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (cond()) {
      io.run_for(std::chrono::milliseconds(5));
      REQUIRE(std::chrono::steady_clock::now() < give_up);
    }
  }
  void run_for(double s) {
    io.run_for(
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::duration<double>(s)));
  }
};

struct HttpAnswer {
  unsigned status = 0;
  std::string body;
  std::string content_type, csp;
};

HttpAnswer http_request(std::uint16_t port, http::verb verb, const std::string& target,
                        std::size_t extra_header_bytes = 0, std::string host = "") {
  asio::io_context io;
  beast::tcp_stream stream(io);
  stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::empty_body> req{verb, target, 11};
  req.set(http::field::host, host.empty() ? "127.0.0.1:" + std::to_string(port) : host);
  if (extra_header_bytes > 0) req.set("X-Padding", std::string(extra_header_bytes, 'a'));
  http::write(stream, req);
  beast::flat_buffer buffer;
  http::response<http::string_body> res;
  beast::error_code ec;
  http::read(stream, buffer, res, ec);
  HttpAnswer a;
  if (ec) return a;
  a.status = res.result_int();
  a.body = res.body();
  a.content_type = std::string(res[http::field::content_type]);
  a.csp = std::string(res["Content-Security-Policy"]);
  return a;
}

// A WebSocket client; `origin` empty: none sent (not a browser).
struct Client {
  asio::io_context io;
  websocket::stream<beast::tcp_stream> ws{io};
  beast::flat_buffer buffer;

  beast::error_code connect(std::uint16_t port, const std::string& target = "/ws",
                            const std::string& origin = "") {
    beast::error_code ec;
    beast::get_lowest_layer(ws).connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port),
                                        ec);
    if (ec) return ec;
    ws.set_option(websocket::stream_base::decorator([origin](websocket::request_type& r) {
      if (!origin.empty()) r.set(http::field::origin, origin);
    }));
    ws.handshake("127.0.0.1:" + std::to_string(port), target, ec);
    return ec;
  }
  json read(beast::error_code* error = nullptr) {
    buffer.clear();
    beast::error_code ec;
    // A message that never comes is a failure, not a hang (the test's thread is joined).
    beast::get_lowest_layer(ws).expires_after(std::chrono::seconds(5));
    ws.read(buffer, ec);
    if (error) *error = ec;
    if (ec) return json();
    return json::parse(beast::buffers_to_string(buffer.data()));
  }
  // The next message of `type`, skipping others (frames arrive at any time).
  json read_type(const std::string& type) {
    for (int i = 0; i < 1000; ++i) {
      beast::error_code ec;
      json m = read(&ec);
      if (ec) return json();
      if (m.value("type", "") == type) return m;
    }
    return json();
  }
  void send(const std::string& text) { ws.write(asio::buffer(text)); }
};

}  // namespace

TEST_CASE("the page is built in, and loads nothing from the network") {
  REQUIRE(web::find_asset("/") != nullptr);
  CHECK(web::find_asset("/")->path == "/index.html");
  CHECK(web::find_asset("/app.js?v=2") == web::find_asset("/app.js"));
  CHECK(web::find_asset("/style.css")->content_type == "text/css; charset=utf-8");
  CHECK(web::find_asset("/../etc/passwd") == nullptr);
  CHECK(web::find_asset("/index.html/") == nullptr);
  const std::string index(web::find_asset("/index.html")->body);
  CHECK(index.find("app.js") != std::string::npos);
  CHECK(index.find("style.css") != std::string::npos);
  for (const auto& a : web::assets()) {
    CAPTURE(a.path);
    CHECK(!a.body.empty());
    // A script, stylesheet, font or image from elsewhere would fail offline (and leak).
    for (const char* remote : {"src=\"http", "href=\"http", "url(http", "src='http", "href='http",
                               "@import", "//cdn", "fonts.googleapis"}) {
      CHECK(a.body.find(remote) == std::string_view::npos);
    }
  }
}

TEST_CASE("token comparison") {
  CHECK(web::token_matches(kToken, kToken));
  CHECK_FALSE(web::token_matches(kToken, "0123456789abcdef0123456789abcdee"));
  CHECK_FALSE(web::token_matches(kToken, "0123456789abcdef"));
  CHECK_FALSE(web::token_matches(kToken, ""));
  CHECK_FALSE(web::token_matches("", ""));  // no token configured never matches
}

TEST_CASE("HTTP: assets with their hardening, errors for the rest") {
  Fixture f;
  auto get = [&](http::verb v, std::string target, std::size_t pad = 0) {
    auto done = std::async(std::launch::async,
                           [&f, v, target, pad] { return http_request(f.port, v, target, pad); });
    return f.run_until(done);
  };
  const auto index = get(http::verb::get, "/");
  CHECK(index.status == 200);
  CHECK(index.content_type == "text/html; charset=utf-8");
  CHECK(index.body == web::find_asset("/")->body);
  CHECK(index.csp.find("default-src 'self'") != std::string::npos);
  CHECK(index.csp.find("connect-src 'self';") != std::string::npos);  // no other host
  CHECK(get(http::verb::get, "/app.js").body == web::find_asset("/app.js")->body);
  CHECK(get(http::verb::get, "/secret").status == 404);
  CHECK(get(http::verb::post, "/").status == 405);
  CHECK(get(http::verb::get, "/", 32 * 1024).status == 431);
  CHECK(f.server->stats().http_errors == 3);
  // DNS rebinding: a page that reached 127.0.0.1 through another name says so in Host.
  auto as = [&](std::string host) {
    auto done = std::async(std::launch::async, [&f, host] {
      return http_request(f.port, http::verb::get, "/", 0, host);
    });
    return f.run_until(done).status;
  };
  const std::string port = std::to_string(f.port);
  CHECK(as("evil.example:" + port) == 403);
  CHECK(as("127.0.0.1:1") == 403);
  CHECK(as("localhost:" + port) == 200);
  CHECK(as("127.0.0.1:" + port) == 200);
}

TEST_CASE("WebSocket: hello first, frames, and the upgrade's checks") {
  Fixture f;
  SUBCASE("hello, then frames and events as published") {
    Client c;
    auto done = std::async(std::launch::async, [&] {
      if (c.connect(f.port)) return std::vector<json>{};
      std::vector<json> got{c.read(), json(), json()};
      // A frame waiting to be coalesced may go after an event queued later: either order.
      for (int i = 0; i < 100 && (got[1].is_null() || got[2].is_null()); ++i) {
        beast::error_code ec;
        json m = c.read(&ec);
        if (ec) break;
        if (m.value("type", "") == "frame" && got[1].is_null()) got[1] = m;
        if (m.value("type", "") == "event" && got[2].is_null()) got[2] = m;
      }
      return got;
    });
    f.run_while([&] { return f.server->stats().clients == 0; });
    f.server->publish_frame({{"t", 1.5}});
    f.server->publish_event({{"kind", "link"}});
    const auto got = f.run_until(done);
    REQUIRE(got.size() == 3);
    CHECK(got[0]["type"] == "hello");
    CHECK(got[0]["scene"]["drones"] == 3);
    CHECK(got[1]["t"] == 1.5);
    CHECK(got[2]["kind"] == "link");
  }
  SUBCASE("another path, another origin") {
    Client a, b, same;
    auto done = std::async(std::launch::async, [&] {
      return std::vector<bool>{static_cast<bool>(a.connect(f.port, "/other")),
                               static_cast<bool>(b.connect(f.port, "/ws", "http://evil.example")),
                               static_cast<bool>(same.connect(
                                   f.port, "/ws", "http://127.0.0.1:" + std::to_string(f.port)))};
    });
    const auto refused = f.run_until(done);
    CHECK(refused[0]);        // 404
    CHECK(refused[1]);        // 403: another site's page in the operator's browser
    CHECK_FALSE(refused[2]);  // the page itself
  }
  SUBCASE("full: a newcomer closes the oldest client without the token, never one with it") {
    web::WebServerConfig c;
    c.max_clients = 2;
    Fixture small(c);
    Client x, y, z, w;
    auto connect = [&](Client& k, bool auth) {
      auto done = std::async(std::launch::async, [&k, &small, auth] {
        if (k.connect(small.port)) return false;
        k.read();  // hello
        if (auth) {
          k.send(std::string(R"({"id":"auth","cmd":"auth","token":")") + kToken + "\"}");
          return k.read_type("reply").value("ok", false);
        }
        return true;
      });
      return small.run_until(done);
    };
    CHECK(connect(x, false));  // read-only
    CHECK(connect(y, true));   // the operator's page
    CHECK(connect(z, false));  // x makes way
    CHECK(small.server->stats().evicted == 1);
    CHECK(small.server->stats().clients == 2);
    CHECK(connect(w, false));  // z makes way; y never does
    CHECK(small.server->stats().evicted == 2);
    // y still answers commands.
    auto still = std::async(std::launch::async, [&] {
      y.send(std::string(R"({"id":9,"cmd":"land","token":")") + kToken + "\"}");
      return y.read_type("reply");
    });
    CHECK(small.run_until(still)["ok"] == true);
    // Two clients with the token: the next is refused.
    Client v, u;
    CHECK(connect(v, true));  // w makes way
    CHECK_FALSE(connect(u, false));
    CHECK(small.server->stats().rejected_full == 1);
  }
}

TEST_CASE("commands: the token, the handler's reply, bad messages") {
  Fixture f;
  Client c;
  auto done = std::async(std::launch::async, [&] {
    std::vector<json> replies;
    if (c.connect(f.port)) return replies;
    c.send(R"({"id":1,"cmd":"land"})");
    replies.push_back(c.read_type("reply"));
    c.send(R"({"id":2,"cmd":"land","token":"0123456789abcdef0123456789abcdee"})");
    replies.push_back(c.read_type("reply"));
    c.send(std::string(R"({"id":3,"cmd":"land","drone":"cf2","token":")") + kToken + "\"}");
    replies.push_back(c.read_type("reply"));
    c.send("not json");
    replies.push_back(c.read_type("reply"));
    c.send(R"({"id":5,"token":"x"})");
    replies.push_back(c.read_type("reply"));
    c.ws.binary(true);
    c.send(R"({"id":6,"cmd":"land"})");
    replies.push_back(c.read_type("reply"));
    c.ws.text(true);
    // An id nested 20000 deep would be copied and dumped recursively into the reply.
    c.send("{\"cmd\":\"land\",\"id\":" + std::string(20000, '[') + std::string(20000, ']') + "}");
    replies.push_back(c.read_type("reply"));
    return replies;
  });
  const auto r = f.run_until(done);
  REQUIRE(r.size() == 7);
  CHECK(r[6]["error"]["code"] == "bad_request");
  CHECK(r[6]["id"].is_null());
  CHECK(r[0]["error"]["code"] == "forbidden");
  CHECK(r[0]["id"] == 1);
  CHECK(r[1]["error"]["code"] == "forbidden");
  CHECK(r[2]["ok"] == true);
  CHECK(r[2]["result"]["echo"] == "land");
  CHECK(r[3]["error"]["code"] == "bad_request");
  CHECK(r[4]["error"]["code"] == "bad_request");
  CHECK(r[4]["id"] == 5);
  CHECK(r[5]["error"]["code"] == "bad_request");
  // Only the command with the token reached the handler, and without its token.
  REQUIRE(f.handled.size() == 1);
  CHECK(f.handled[0]["drone"] == "cf2");
  CHECK_FALSE(f.handled[0].contains("token"));
  CHECK(f.server->stats().forbidden == 2);
}

TEST_CASE("an oversized message closes the connection, unread") {
  web::WebServerConfig cfg;
  cfg.max_message_bytes = 1024;
  Fixture f(cfg);
  Client c;
  auto done = std::async(std::launch::async, [&] {
    if (c.connect(f.port)) return std::string("no connection");
    c.read();  // hello
    beast::error_code ec;
    c.ws.write(asio::buffer(std::string(4096, 'x')), ec);
    for (int i = 0; i < 100 && !ec; ++i) c.read(&ec);
    return ec.message() + " " + std::to_string(c.ws.reason().code);
  });
  const std::string closed = f.run_until(done);
  CAPTURE(closed);
  CHECK(closed.find(std::to_string(static_cast<int>(websocket::close_code::too_big))) !=
        std::string::npos);
  CHECK(f.server->stats().closed_on_error == 1);
  CHECK(f.server->stats().clients == 0);
}

TEST_CASE("a client that does not read: frames coalesce, events overflow, writes stall") {
  web::WebServerConfig cfg;
  cfg.max_queue_bytes = 256 * 1024;
  cfg.stall_s = 2.0;  // long enough that the events' case overflows first
  Fixture f(cfg);
  // A raw socket that upgrades and then never reads a byte.
  asio::io_context cio;
  tcp::socket raw(cio);
  raw.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), f.port));
  const std::string upgrade =
      "GET /ws HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(f.port) +
      "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
  asio::write(raw, asio::buffer(upgrade));
  f.run_while([&] { return f.server->stats().clients == 0; });
  const std::string big(64 * 1024, 'y');

  SUBCASE("frames: the queue holds one, however many are published") {
    // 25 MB of frames: far beyond the kernel's buffers, yet the server holds one.
    for (int i = 0; i < 400; ++i) {
      f.server->publish_frame({{"pad", big}, {"i", i}});
      f.io.poll();
      CHECK(f.server->stats().queued_bytes <= big.size() + 64);
      if (f.server->stats().clients == 0) break;  // stalled: dropped, below
    }
    CHECK(f.server->stats().frames_coalesced > 0);
    CHECK(f.server->stats().dropped_slow == 0);
    // Its write has been pending: the next frame after stall_s drops it.
    f.run_for(2.1);
    f.server->publish_frame({{"i", -1}});
    CHECK(f.server->stats().dropped_stalled == 1);
    CHECK(f.server->stats().clients == 0);
    CHECK(f.server->stats().queued_bytes == 0);
  }
  SUBCASE("events: queued up to the bound, then the client is dropped") {
    for (int i = 0; i < 2000 && f.server->stats().clients > 0; ++i) {
      f.server->publish_event({{"pad", big}});
      f.io.poll();
    }
    CHECK(f.server->stats().dropped_slow == 1);
    CHECK(f.server->stats().clients == 0);
    CHECK(f.server->stats().queued_bytes == 0);
  }
}

TEST_CASE("a listen address that is not numeric, or taken, is an error") {
  asio::io_context io;
  web::WebServerConfig c;
  c.listen = "example.org:80";
  CHECK_FALSE(web::WebServer::open(io, c, json::object(), nullptr).has_value());
  c.listen = "127.0.0.1:0";
  auto first = web::WebServer::open(io, c, json::object(), nullptr);
  REQUIRE(first.has_value());
  c.listen = (*first)->address();
  auto second = web::WebServer::open(io, c, json::object(), nullptr);
  REQUIRE_FALSE(second.has_value());
  CHECK(second.error().find("web.listen") != std::string::npos);
}
