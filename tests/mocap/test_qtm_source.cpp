// The Qualisys client against a QTM RT server on loopback made of the codec's encoders: it
// waits for the welcome, sets the version, asks the 6D parameters, starts the stream (UDP to
// its own port, or on the TCP connection), names the bodies by their order, converts
// millimetres and the column-major rotation, flags untracked bodies, asks the parameters
// again for a body it cannot name, reconnects after a refusal or a closed connection, and
// counts and drops what is malformed.
#include <doctest/doctest.h>

#include <utility>  // before Asio

#include <boost/asio.hpp>
#include <cmath>
#include <limits>
#include <thread>

#include "mocap/qtm_source.hpp"

namespace {

using namespace std::chrono_literals;
using namespace flockd::mocap;
using boost::asio::ip::tcp;
using boost::asio::ip::udp;
using flockd::Nanos;
using flockd::SimulatedClock;

struct Server {
  boost::asio::io_context io;  // the server's own, polled by hand
  tcp::acceptor acceptor{io, tcp::endpoint(boost::asio::ip::make_address("127.0.0.1"), 0)};
  std::optional<tcp::socket> client;
  udp::socket datagrams{io, udp::endpoint(udp::v4(), 0)};
  std::vector<std::uint8_t> in;
  std::vector<std::string> commands;
  std::vector<std::string> bodies{"cf1", "cf2"};
  std::optional<std::uint16_t> udp_port;  // from StreamFrames ... UDP:port
  bool streaming_tcp = false;
  bool refuse_version = false;
  bool silent = false;      // accepts, then says nothing
  int parameters_held = 0;  // GetParameters asked and not answered yet (hold_parameters)
  bool hold_parameters = false;
  int accepts = 0;

  std::uint16_t port() const { return acceptor.local_endpoint().port(); }
  void write(const std::vector<std::uint8_t>& d) {
    if (client) boost::asio::write(*client, boost::asio::buffer(d));
  }
  void serve() {
    if (!client) {
      acceptor.non_blocking(true);
      boost::system::error_code ec;
      tcp::socket s(io);
      acceptor.accept(s, ec);
      if (ec) return;
      ++accepts;
      s.set_option(tcp::no_delay(true));  // each write its own segment
      client.emplace(std::move(s));
      if (silent) return;
      write(encode_qtm_text(QtmPacketType::command, "QTM RT Interface connected"));
    }
    boost::system::error_code ec;
    while (client && client->available(ec) > 0) {
      std::vector<std::uint8_t> buf(client->available(ec));
      const std::size_t n = client->read_some(boost::asio::buffer(buf), ec);
      in.insert(in.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
    }
    for (;;) {
      const auto p = decode_qtm_packet(std::span<const std::uint8_t>(in.data(), in.size()));
      if (!p || !p->has_value()) break;
      const std::string cmd = decode_qtm_text((*p)->payload).value();
      in.erase(in.begin(), in.begin() + static_cast<std::ptrdiff_t>((*p)->size));
      commands.push_back(cmd);
      if (cmd.rfind("Version ", 0) == 0) {
        write(refuse_version
                  ? encode_qtm_text(QtmPacketType::error, "Version NOT supported")
                  : encode_qtm_text(QtmPacketType::command, "Version set to " + cmd.substr(8)));
      } else if (cmd == "GetParameters 6D") {
        if (hold_parameters) {
          ++parameters_held;
        } else {
          write(encode_qtm_text(QtmPacketType::xml, encode_qtm_6d_parameters(bodies)));
        }
      } else if (cmd.rfind("StreamFrames", 0) == 0) {
        const auto at = cmd.find("UDP:");
        if (at != std::string::npos) {
          udp_port = static_cast<std::uint16_t>(std::stoi(cmd.substr(at + 4)));
        } else {
          streaming_tcp = true;
        }
      }
    }
  }
  void answer_held() {
    for (; parameters_held > 0; --parameters_held)
      write(encode_qtm_text(QtmPacketType::xml, encode_qtm_6d_parameters(bodies)));
  }
  void close() {
    client.reset();
    in.clear();
    udp_port.reset();
    streaming_tcp = false;
  }
  void send_frame(const QtmFrame& f) {
    const auto d = encode_qtm_packet(QtmPacketType::data, encode_qtm_data(f, true));
    if (streaming_tcp) {
      write(d);
    } else if (udp_port) {
      datagrams.send_to(boost::asio::buffer(d),
                        udp::endpoint(boost::asio::ip::make_address("127.0.0.1"), *udp_port));
    }
  }
};

// Cf. the codec's test: cf1 at (1000, -500, 250) mm turned +90 degrees about z, and cf2
// untracked.
QtmFrame two_bodies(std::uint32_t frame) {
  QtmFrame f;
  f.frame_number = frame;
  f.has_6d = true;
  QtmBody a;
  a.position_mm = {1000.0f, -500.0f, 250.0f};
  a.rotation = {0, 1, 0, -1, 0, 0, 0, 0, 1};
  a.residual = 0.5f;
  QtmBody b;
  b.position_mm.fill(std::numeric_limits<float>::quiet_NaN());
  b.rotation.fill(std::numeric_limits<float>::quiet_NaN());
  f.bodies = {a, b};
  return f;
}

struct Rig {
  Server server;
  boost::asio::io_context io;
  SimulatedClock clock{Nanos(5s)};
  std::vector<PoseFrame> got;
  std::unique_ptr<QtmSource> source;

  explicit Rig(QtmStream stream = QtmStream::udp, UpAxis up = UpAxis::z, bool markers = false) {
    QtmSourceConfig c;
    c.server = "127.0.0.1:" + std::to_string(server.port());
    c.stream = stream;
    c.up_axis = up;
    c.read_markers = markers;
    auto s = QtmSource::open(io, c, clock, [this](const PoseFrame& f, Nanos) { got.push_back(f); });
    REQUIRE_MESSAGE(s.has_value(), (s ? std::string() : s.error()));
    source = std::move(*s);
  }
  // Runs both sides until `done` or 3 s of real time (a reconnect waits 1 s).
  template <class F>
  bool until(F done) {
    for (int i = 0; i < 3000; ++i) {
      server.serve();
      io.poll();
      if (done()) return true;
      std::this_thread::sleep_for(1ms);
    }
    return false;
  }
  bool streaming() {
    return until([&] {
      return source->state() == QtmState::streaming &&
             (server.udp_port.has_value() || server.streaming_tcp);
    });
  }
};

void check_two_bodies(const PoseFrame& f) {
  REQUIRE(f.bodies.size() == 2);
  CHECK(f.bodies[0].name == "cf1");
  CHECK(f.bodies[0].tracked);
  CHECK(f.bodies[0].position.isApprox(Eigen::Vector3d(1.0, -0.5, 0.25)));
  REQUIRE(f.bodies[0].attitude.has_value());
  // +90 degrees about z: w = z = sqrt(1/2) (either sign of the whole quaternion).
  const Eigen::Quaterniond want(std::sqrt(0.5), 0, 0, std::sqrt(0.5));
  CHECK(std::abs(f.bodies[0].attitude->dot(want)) == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(f.bodies[1].name == "cf2");
  CHECK_FALSE(f.bodies[1].tracked);
  CHECK_FALSE(f.bodies[1].attitude.has_value());
  CHECK(f.latency_us == 0);  // the RT stream carries none
}

}  // namespace

TEST_SUITE("qtm source") {
  TEST_CASE("the handshake in order, then 6D with residuals over UDP to its own port") {
    Rig r;
    REQUIRE(r.streaming());
    CHECK(r.server.commands ==
          std::vector<std::string>{
              "Version 1.19", "GetParameters 6D",
              "StreamFrames AllFrames UDP:" + std::to_string(r.source->udp_port()) + " 6DRes"});
    CHECK(r.source->known_bodies() == 2);
    r.server.send_frame(two_bodies(42));
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    CHECK(r.got[0].sequence == 42);
    check_two_bodies(r.got[0]);
  }

  TEST_CASE("single markers: no 6D parameters, 3D without labels, points in metres") {
    Rig r(QtmStream::udp, UpAxis::y, true);
    REQUIRE(r.streaming());
    CHECK(r.server.commands ==
          std::vector<std::string>{
              "Version 1.19", "StreamFrames AllFrames UDP:" + std::to_string(r.source->udp_port()) +
                                  " 3DNoLabels"});
    QtmFrame f;
    f.frame_number = 11;
    f.has_6d = true;  // a 6D component too (another client's): not read
    f.bodies = two_bodies(11).bodies;
    f.has_markers = true;
    QtmMarker a;
    a.position_mm = {500.0f, 1250.0f, 2000.0f};  // y up: 1.25 m up, 2 m along QTM's z
    QtmMarker lost;
    lost.position_mm = {std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f};
    QtmMarker b;
    b.position_mm = {-100.0f, 300.0f, 0.0f};
    f.markers = {a, lost, b};
    r.server.send_frame(f);
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    const PoseFrame& got = r.got[0];
    CHECK(got.sequence == 11);
    CHECK(got.bodies.empty());
    REQUIRE(got.markers.size() == 2);  // the NaN point dropped
    // y up, +90 degrees about x: (x, y, z) -> (x, -z, y).
    CHECK(got.markers[0].isApprox(Eigen::Vector3d(0.5, -2.0, 1.25)));
    CHECK((got.markers[1] - Eigen::Vector3d(-0.1, 0.0, 0.3)).norm() < 1e-9);
    // A settings change holds nothing: points have no names to wait for.
    r.server.write(encode_qtm_packet(
        QtmPacketType::event,
        std::vector<std::uint8_t>{static_cast<std::uint8_t>(QtmEvent::camera_settings_changed)}));
    f.frame_number = 12;
    r.server.send_frame(f);
    REQUIRE(r.until([&] { return r.got.size() == 2; }));
    CHECK(r.got[1].sequence == 12);
    CHECK(r.source->held_frames() == 0);
    CHECK(r.server.commands.size() == 2);  // no GetParameters
  }

  TEST_CASE("streamed on the TCP connection, one byte at a time") {
    Rig r(QtmStream::tcp);
    REQUIRE(r.streaming());
    CHECK(r.server.commands.back() == "StreamFrames AllFrames 6DRes");
    const auto d = encode_qtm_packet(QtmPacketType::data, encode_qtm_data(two_bodies(5), true));
    for (const std::uint8_t byte : d) {
      r.server.write({byte});
      r.server.io.poll();
      r.io.poll();
    }
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    check_two_bodies(r.got[0]);
    CHECK(r.source->stats().malformed == 0);
  }

  TEST_CASE("QTM set up y up: turned into flockd's z up") {
    Rig r(QtmStream::udp, UpAxis::y);
    REQUIRE(r.streaming());
    QtmFrame f;
    f.has_6d = true;
    QtmBody b;
    b.position_mm = {500.0f, 1250.0f, 2000.0f};  // 1.25 m up (y), 2 m along z
    f.bodies = {b};
    r.server.send_frame(f);
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    // +90 degrees about x: (x, y, z) -> (x, -z, y).
    CHECK(r.got[0].bodies[0].position.isApprox(Eigen::Vector3d(0.5, -2.0, 1.25)));
  }

  TEST_CASE("a body it cannot name: counted, the parameters asked again, then named") {
    Rig r;
    r.server.bodies = {"cf1"};
    REQUIRE(r.streaming());
    r.server.send_frame(two_bodies(1));
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    CHECK(r.got[0].bodies.size() == 1);
    CHECK(r.source->unknown_bodies() == 1);
    r.server.bodies = {"cf1", "cf2"};
    // At its next tick, a second after it last asked, it asks again.
    REQUIRE(r.until([&] { return r.source->known_bodies() == 2; }));
    CHECK(std::count(r.server.commands.begin(), r.server.commands.end(), "GetParameters 6D") == 2);
    r.server.send_frame(two_bodies(2));
    REQUIRE(r.until([&] { return r.got.size() == 2; }));
    check_two_bodies(r.got[1]);
  }

  TEST_CASE("QTM's settings changed: frames are held until the names come again") {
    Rig r;
    REQUIRE(r.streaming());
    // cf0 added in front: every body after it moves one place.
    r.server.bodies = {"cf0", "cf1", "cf2"};
    r.server.hold_parameters = true;
    r.server.write(encode_qtm_packet(QtmPacketType::event, std::vector<std::uint8_t>{11}));
    // Asked again at once, not at the next tick.
    REQUIRE(r.until([&] { return r.server.parameters_held == 1; }));
    QtmFrame shifted = two_bodies(3);
    QtmBody cf0;
    cf0.position_mm = {0.0f, 0.0f, 100.0f};
    shifted.bodies.insert(shifted.bodies.begin(), cf0);
    // Before the names come: held, not handed on with cf0's pose named cf1.
    r.server.send_frame(shifted);
    REQUIRE(r.until([&] { return r.source->held_frames() == 1; }));
    CHECK(r.got.empty());
    r.server.hold_parameters = false;
    r.server.answer_held();
    REQUIRE(r.until([&] { return r.source->known_bodies() == 3; }));
    r.server.send_frame(shifted);
    REQUIRE(r.until([&] { return !r.got.empty() && r.got.back().sequence == 3; }));
    const PoseFrame& f = r.got.back();
    REQUIRE(f.bodies.size() == 3);
    CHECK(f.bodies[0].name == "cf0");
    CHECK(f.bodies[1].name == "cf1");
    CHECK(f.bodies[1].position.isApprox(Eigen::Vector3d(1.0, -0.5, 0.25)));
  }

  TEST_CASE("a datagram from another address is not QTM's: dropped and counted") {
    Rig r;
    REQUIRE(r.streaming());
    udp::socket stranger(r.server.io, udp::endpoint(boost::asio::ip::make_address("127.0.0.2"), 0));
    const auto d = encode_qtm_packet(QtmPacketType::data, encode_qtm_data(two_bodies(4), true));
    stranger.send_to(boost::asio::buffer(d),
                     udp::endpoint(boost::asio::ip::make_address("127.0.0.1"), *r.server.udp_port));
    REQUIRE(r.until([&] { return r.source->foreign_datagrams() == 1; }));
    CHECK(r.got.empty());
    r.server.send_frame(two_bodies(5));
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    CHECK(r.got[0].sequence == 5);
  }

  TEST_CASE("a server that accepts and never speaks: dropped after 3 s, tried again") {
    Rig r;
    r.server.silent = true;
    REQUIRE(r.until([&] { return r.server.accepts == 1; }));
    const auto t0 = std::chrono::steady_clock::now();
    bool dropped = false;
    for (int i = 0; i < 6000 && !dropped; ++i) {
      r.server.serve();
      r.io.poll();
      dropped = r.source->state() == QtmState::connecting;
      std::this_thread::sleep_for(1ms);
    }
    REQUIRE(dropped);
    const double waited =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(waited >= 2.0);  // its 3 s deadline, on a tick a second apart
    CHECK(r.source->stats().last_error.find("within 3 s") != std::string::npos);
    r.server.close();
    r.server.silent = false;
    REQUIRE(r.streaming());
  }

  TEST_CASE("a refused version: the connection closes, the error says why, it tries again") {
    Rig r;
    r.server.refuse_version = true;
    REQUIRE(
        r.until([&] { return r.server.accepts == 1 && !r.source->stats().last_error.empty(); }));
    CHECK(r.source->stats().last_error.find("Version NOT supported") != std::string::npos);
    CHECK(r.source->state() == QtmState::connecting);
    r.server.close();
    r.server.refuse_version = false;
    REQUIRE(r.streaming());
    CHECK(r.server.accepts == 2);
  }

  TEST_CASE("QTM closes the connection: it reconnects and streams again") {
    Rig r;
    REQUIRE(r.streaming());
    r.server.close();
    REQUIRE(r.until([&] { return r.source->state() == QtmState::connecting; }));
    CHECK(r.source->stats().last_error.find("closed") != std::string::npos);
    REQUIRE(r.streaming());
    CHECK(r.source->connects() == 2);
    r.server.send_frame(two_bodies(9));
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    check_two_bodies(r.got[0]);
  }

  TEST_CASE("malformed datagrams and a broken TCP stream are counted; the source goes on") {
    Rig r;
    REQUIRE(r.streaming());
    udp::socket junk(r.server.io, udp::endpoint(udp::v4(), 0));
    const udp::endpoint to(boost::asio::ip::make_address("127.0.0.1"), *r.server.udp_port);
    auto data = encode_qtm_packet(QtmPacketType::data, encode_qtm_data(two_bodies(3), true));
    auto cut = data;
    cut.resize(cut.size() - 4);  // the header says 4 bytes more than came
    junk.send_to(boost::asio::buffer(cut), to);
    junk.send_to(boost::asio::buffer(std::vector<std::uint8_t>{1, 2, 3}), to);
    auto bad_body = data;
    bad_body[8 + 24] = 0xFF;  // the body count's low byte: 255 bodies in 2 bodies' bytes
    junk.send_to(boost::asio::buffer(bad_body), to);
    junk.send_to(boost::asio::buffer(data), to);
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    CHECK(r.source->stats().malformed == 3);
    CHECK(r.got.size() == 1);
    check_two_bodies(r.got[0]);
    // A TCP header that no packet has: the connection is dropped and made again.
    r.server.write({0x03, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00});
    REQUIRE(r.until([&] { return r.source->state() == QtmState::connecting; }));
    CHECK(r.source->stats().malformed == 4);
    r.server.close();
    REQUIRE(r.streaming());
  }
}
