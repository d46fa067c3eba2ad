// The NatNet client against a NatNet server on loopback made of the codec's encoders: it
// connects, asks for the models, streams in unicast after its keep-alive (or reads frames
// that come to its command socket), names the bodies, converts Motive's y-up frame, takes
// the latency from the server's clock, asks the models again for an unknown id, and counts
// and drops what is malformed.
#include <doctest/doctest.h>

#include <utility>  // before Asio

#include <boost/asio.hpp>
#include <cmath>
#include <thread>

#include "mocap/natnet_source.hpp"

namespace {

using namespace std::chrono_literals;
using namespace flockd::mocap;
using boost::asio::ip::udp;
using flockd::Nanos;
using flockd::SimulatedClock;

struct Server {
  boost::asio::io_context io;  // the server's own, polled by hand
  udp::socket socket{io, udp::endpoint(boost::asio::ip::make_address("127.0.0.1"), 0)};
  NatNetVersion version{4, 1};
  std::optional<udp::endpoint> command_client, data_client;
  int connects = 0, model_requests = 0, keep_alives = 0;
  std::vector<NatNetRigidBodyDef> models{{3, "cf1"}, {8, "cf2"}};

  std::uint16_t port() const { return socket.local_endpoint().port(); }
  // Answers whatever has come.
  void serve() {
    std::vector<std::uint8_t> buf(65536);
    while (socket.available() > 0) {
      udp::endpoint from;
      const std::size_t n = socket.receive_from(boost::asio::buffer(buf), from);
      const auto p = decode_natnet_packet(std::span<const std::uint8_t>(buf.data(), n));
      if (!p) continue;
      switch (static_cast<NatNetMessage>(p->id)) {
        case NatNetMessage::connect: {
          ++connects;
          command_client = from;
          NatNetServerInfo info;
          info.app_name = "Motive";
          info.natnet_version = {static_cast<std::uint8_t>(version.major),
                                 static_cast<std::uint8_t>(version.minor), 0, 0};
          info.clock_hz = 1000000;
          info.multicast = false;
          socket.send_to(boost::asio::buffer(encode_server_info(info)), from);
          break;
        }
        case NatNetMessage::request_model_def:
          ++model_requests;
          socket.send_to(boost::asio::buffer(encode_model_def(models, version)), from);
          break;
        case NatNetMessage::keep_alive:
          ++keep_alives;
          data_client = from;
          break;
        default:
          break;
      }
    }
  }
  void send(const std::vector<std::uint8_t>& d, const udp::endpoint& to) {
    socket.send_to(boost::asio::buffer(d), to);
  }
};

struct Rig {
  Server server;
  boost::asio::io_context io;
  SimulatedClock clock{Nanos(5s)};
  std::vector<PoseFrame> got;
  std::unique_ptr<NatNetSource> source;

  explicit Rig(UpAxis up = UpAxis::z, bool markers = false) {
    NatNetSourceConfig c;
    c.server = "127.0.0.1:" + std::to_string(server.port());
    c.up_axis = up;
    c.read_markers = markers;
    auto s =
        NatNetSource::open(io, c, clock, [this](const PoseFrame& f, Nanos) { got.push_back(f); });
    REQUIRE_MESSAGE(s.has_value(), (s ? std::string() : s.error()));
    source = std::move(*s);
  }
  // Runs both sides until `done` or 2 s of real time.
  template <class F>
  bool until(F done) {
    for (int i = 0; i < 2000; ++i) {
      server.serve();
      io.poll();
      if (done()) return true;
      std::this_thread::sleep_for(1ms);
    }
    return false;
  }
  NatNetFrame frame(std::int32_t id, float x, float y, float z) const {
    NatNetFrame f;
    f.frame_number = 11;
    f.mid_exposure = 1000;
    f.transmit = 4500;  // 3.5 ms at 1 MHz
    NatNetRigidBody b;
    b.id = id;
    b.position = {x, y, z};
    b.tracked = true;
    f.bodies = {b};
    return f;
  }
};

}  // namespace

TEST_SUITE("natnet source") {
  TEST_CASE("connects, learns the models, and streams in unicast to its data socket") {
    Rig r;
    REQUIRE(
        r.until([&] { return r.server.data_client.has_value() && r.source->known_bodies() == 2; }));
    CHECK(r.server.connects == 1);
    CHECK(r.source->server_info()->app_name == "Motive");
    r.server.send(encode_frame(r.frame(8, 0.5f, -1.0f, 1.25f), r.server.version),
                  *r.server.data_client);
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    REQUIRE(r.got[0].bodies.size() == 1);
    CHECK(r.got[0].bodies[0].name == "cf2");
    CHECK(r.got[0].bodies[0].position.isApprox(Eigen::Vector3d(0.5, -1.0, 1.25)));
    CHECK(r.got[0].sequence == 11);
    CHECK(r.got[0].latency_us == 3500);
    // A frame to the command socket (a server that streams unicast there) is read too.
    r.server.send(encode_frame(r.frame(3, 0.0f, 0.0f, 1.0f), r.server.version),
                  *r.server.command_client);
    REQUIRE(r.until([&] { return r.got.size() == 2; }));
    CHECK(r.got[1].bodies[0].name == "cf1");
  }

  TEST_CASE("Motive's y up: rotated into flockd's z up, attitude too") {
    Rig r(UpAxis::y);
    REQUIRE(
        r.until([&] { return r.server.data_client.has_value() && r.source->known_bodies() == 2; }));
    // In Motive's y-up frame: 1.25 m up (y), 0.5 m along x, 2 m along z (towards the
    // viewer). In flockd's: x 0.5, y -2, z 1.25. A body yawed 90 degrees about Motive's y
    // (its up) is yawed 90 degrees about flockd's z.
    NatNetFrame f = r.frame(3, 0.5f, 1.25f, 2.0f);
    f.bodies[0].quaternion = {0.0f, 0.70710677f, 0.0f, 0.70710677f};
    r.server.send(encode_frame(f, r.server.version), *r.server.data_client);
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    const auto& b = r.got[0].bodies[0];
    CHECK(b.position.isApprox(Eigen::Vector3d(0.5, -2.0, 1.25), 1e-6));
    REQUIRE(b.attitude.has_value());
    const Eigen::Vector3d x_axis = *b.attitude * Eigen::Vector3d::UnitX();
    CHECK(x_axis.isApprox(Eigen::Vector3d(0.0, 1.0, 0.0), 1e-6));
  }

  TEST_CASE("single markers: the labeled list's unlabelled points once, else other markers") {
    Rig r(UpAxis::y, true);
    REQUIRE(
        r.until([&] { return r.server.data_client.has_value() && r.source->known_bodies() == 2; }));
    NatNetFrame f = r.frame(3, 0.0f, 1.0f, 0.0f);
    const auto marker = [](std::int32_t id, std::uint16_t params, float x) {
      NatNetMarker m;
      m.id = id;
      m.position = {x, 1.0f, 2.0f};  // y up: 1 m up
      m.params = params;
      return m;
    };
    f.labeled_markers = {
        marker(1, NatNetMarker::kUnlabeled, 0.5f),  // an unlabelled point
        marker(2, 0, 0.75f),                        // model 0: no asset, read
        marker((3 << 16) | 1, 0, 9.0f),             // cf1's own marker: not read
        marker(4, NatNetMarker::kUnlabeled | NatNetMarker::kOccluded, 9.0f),  // occluded
        marker((5 << 16) | 2, NatNetMarker::kUnlabeled, 1.5f),  // flagged unlabelled: read
    };
    f.other_markers = {{0.5f, 1.0f, 2.0f}, {0.75f, 1.0f, 2.0f}};  // the same points again
    r.server.send(encode_frame(f, r.server.version), *r.server.data_client);
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    REQUIRE(r.got[0].bodies.size() == 1);  // the bodies still read
    REQUIRE(r.got[0].markers.size() == 3);
    // y up: (x, y, z) -> (x, -z, y).
    CHECK(r.got[0].markers[0].isApprox(Eigen::Vector3d(0.5, -2.0, 1.0)));
    CHECK(r.got[0].markers[1].isApprox(Eigen::Vector3d(0.75, -2.0, 1.0)));
    CHECK(r.got[0].markers[2].isApprox(Eigen::Vector3d(1.5, -2.0, 1.0)));
    // A server with no labeled list: the other markers, a NaN one dropped.
    f.labeled_markers.clear();
    f.other_markers = {{0.25f, 1.0f, 2.0f}, {std::nanf(""), 0.0f, 0.0f}};
    r.server.send(encode_frame(f, r.server.version), *r.server.data_client);
    REQUIRE(r.until([&] { return r.got.size() == 2; }));
    REQUIRE(r.got[1].markers.size() == 1);
    CHECK(r.got[1].markers[0].isApprox(Eigen::Vector3d(0.25, -2.0, 1.0)));
  }

  TEST_CASE("without single markers, no points are read") {
    Rig r;
    REQUIRE(
        r.until([&] { return r.server.data_client.has_value() && r.source->known_bodies() == 2; }));
    NatNetFrame f = r.frame(3, 0.0f, 0.0f, 1.0f);
    f.other_markers = {{0.25f, 1.0f, 2.0f}};
    r.server.send(encode_frame(f, r.server.version), *r.server.data_client);
    REQUIRE(r.until([&] { return !r.got.empty(); }));
    CHECK(r.got[0].markers.empty());
  }

  TEST_CASE("an unknown id asks the models again; malformed datagrams are counted") {
    Rig r;
    REQUIRE(
        r.until([&] { return r.server.data_client.has_value() && r.source->known_bodies() == 2; }));
    const int asked = r.server.model_requests;
    r.server.models.push_back({12, "cf3"});
    r.server.send(encode_frame(r.frame(12, 1.0f, 1.0f, 1.0f), r.server.version),
                  *r.server.data_client);
    REQUIRE(r.until([&] { return r.source->unknown_ids() == 1; }));
    // Within the next second it asks again, and learns cf3.
    REQUIRE(r.until([&] { return r.source->known_bodies() == 3; }));
    CHECK(r.server.model_requests == asked + 1);
    const std::vector<std::uint8_t> junk = {0x07, 0x00, 0x10, 0x00, 0x01};
    r.server.send(junk, *r.server.data_client);
    REQUIRE(r.until([&] { return r.source->stats().malformed == 1; }));
    CHECK(r.source->stats().malformed_by_kind[static_cast<std::size_t>(PlainError::truncated)] ==
          1);
  }
}
