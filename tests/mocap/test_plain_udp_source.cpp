// The plain input on a real loopback UDP socket: what is sent arrives as frames, what is
// malformed is counted by kind and dropped, and the source goes on.
#include <doctest/doctest.h>

#include <utility>  // before Asio

#include <boost/asio.hpp>

#include "mocap/plain_udp_source.hpp"

namespace {

using namespace std::chrono_literals;
using boost::asio::ip::udp;
using flockd::Nanos;
using flockd::SimulatedClock;
using flockd::mocap::BodyPose;
using flockd::mocap::PlainError;
using flockd::mocap::PlainUdpSource;
using flockd::mocap::PoseFrame;

struct Rig {
  boost::asio::io_context io;
  SimulatedClock clock{Nanos(5s)};
  std::vector<std::pair<PoseFrame, Nanos>> got;
  std::unique_ptr<PlainUdpSource> source;
  udp::socket sender{io};
  udp::endpoint to;

  Rig() {
    auto s = PlainUdpSource::open(io, "127.0.0.1:0", clock,
                                  [this](const PoseFrame& f, Nanos t) { got.emplace_back(f, t); });
    REQUIRE(s);
    source = std::move(*s);
    to = udp::endpoint(boost::asio::ip::make_address("127.0.0.1"), source->port());
    sender.open(udp::v4());
  }
  void send(const std::vector<std::uint8_t>& d) { sender.send_to(boost::asio::buffer(d), to); }
  // Loopback delivers at once; poll until the source has seen `n` datagrams in all.
  void settle(std::uint64_t n) {
    for (int i = 0; i < 1000 && source->stats().datagrams < n; ++i) {
      io.poll();
      if (source->stats().datagrams < n) std::this_thread::sleep_for(1ms);
    }
  }
};

TEST_CASE("plain udp source: frames arrive with the clock's time of receipt") {
  Rig r;
  PoseFrame f;
  f.sequence = 3;
  f.latency_us = 2000;
  f.bodies.push_back({"cf1", true, Eigen::Vector3d(0.5, 0.25, 1.0), std::nullopt});
  r.send(*flockd::mocap::encode_plain(f));
  r.settle(1);
  REQUIRE(r.got.size() == 1);
  CHECK(r.got[0].first.sequence == 3);
  CHECK(r.got[0].first.bodies[0].position == Eigen::Vector3d(0.5, 0.25, 1.0));
  CHECK(r.got[0].second == Nanos(5s));
  CHECK(r.source->stats().frames == 1);
  CHECK(r.source->endpoint().rfind("127.0.0.1:", 0) == 0);
}

TEST_CASE("plain udp source: 10 000 malformed datagrams are counted and dropped, then it goes on") {
  Rig r;
  const std::vector<std::uint8_t> junk{'n', 'o', 'p', 'e'};
  const std::vector<std::uint8_t> json_junk{'{', 'x'};
  std::uint64_t sent = 0;
  for (int i = 0; i < 10000; ++i) {
    r.send(i % 2 ? junk : json_junk);
    ++sent;
    if (i % 100 == 99) r.settle(sent);  // stay within the socket's buffer
  }
  r.settle(sent);
  PoseFrame f;
  f.bodies.push_back({"cf2", true, Eigen::Vector3d::Zero(), std::nullopt});
  r.send(*flockd::mocap::encode_plain(f));
  r.settle(sent + 1);
  const auto& s = r.source->stats();
  CHECK(s.malformed == 10000);
  CHECK(s.malformed_by_kind[static_cast<std::size_t>(PlainError::truncated)] == 5000);
  CHECK(s.malformed_by_kind[static_cast<std::size_t>(PlainError::bad_json)] == 5000);
  CHECK(s.last_error.rfind("truncated", 0) == 0);  // the last was "nope"
  REQUIRE(r.got.size() == 1);
  CHECK(r.got[0].first.bodies[0].name == "cf2");
}

TEST_CASE("plain udp source: endpoints as a config spells them") {
  using flockd::mocap::parse_endpoint;
  CHECK(parse_endpoint("0.0.0.0:5005")->port() == 5005);
  CHECK(parse_endpoint("[::1]:7")->address().is_v6());
  CHECK(parse_endpoint("239.255.42.99:1511")->address().is_multicast());
  CHECK_FALSE(parse_endpoint("localhost:5005"));  // an address, not a name
  CHECK_FALSE(parse_endpoint("1.2.3.4"));
  CHECK_FALSE(parse_endpoint("1.2.3.4:65536"));
  CHECK_FALSE(parse_endpoint("1.2.3.4:x"));
  CHECK_FALSE(parse_endpoint("[::1]5005"));
}

}  // namespace
