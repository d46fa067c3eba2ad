#include "mocap/plain_udp_source.hpp"

#include "base/listen_address.hpp"

namespace flockd::mocap {

namespace asio = boost::asio;
using asio::ip::udp;

Result<udp::endpoint> parse_endpoint(const std::string& text) {
  auto a = parse_listen(text);
  if (!a) return unexpected(a.error());
  boost::system::error_code bad;
  const auto address = asio::ip::make_address(a->address, bad);
  if (bad) return unexpected("\"" + text + "\": " + bad.message());
  return udp::endpoint(address, a->port);
}

PlainUdpSource::PlainUdpSource(asio::io_context& io, Clock& clock, FrameHandler on_frame)
    : socket_(io), clock_(clock), on_frame_(std::move(on_frame)), buffer_(65536) {}

PlainUdpSource::~PlainUdpSource() {
  *alive_ = false;
  boost::system::error_code ignored;
  socket_.close(ignored);
}

Result<std::unique_ptr<PlainUdpSource>> PlainUdpSource::open(asio::io_context& io,
                                                             const std::string& listen,
                                                             Clock& clock, FrameHandler on_frame) {
  auto at = parse_endpoint(listen);
  if (!at) return unexpected(at.error());
  std::unique_ptr<PlainUdpSource> s(new PlainUdpSource(io, clock, std::move(on_frame)));
  boost::system::error_code ec;
  const bool multicast = at->address().is_multicast();
  const udp::endpoint bind_to =
      multicast ? udp::endpoint(at->address().is_v6() ? udp::v6() : udp::v4(), at->port()) : *at;
  s->socket_.open(bind_to.protocol(), ec);
  if (!ec && multicast) s->socket_.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) s->socket_.bind(bind_to, ec);
  if (!ec && multicast) s->socket_.set_option(asio::ip::multicast::join_group(at->address()), ec);
  if (ec) return unexpected("mocap: cannot listen on " + listen + ": " + ec.message());
  s->receive();
  return s;
}

std::string PlainUdpSource::endpoint() const {
  boost::system::error_code ec;
  const auto e = socket_.local_endpoint(ec);
  if (ec) return "?";
  const auto a = e.address();
  return (a.is_v6() ? "[" + a.to_string() + "]" : a.to_string()) + ":" + std::to_string(e.port());
}

std::uint16_t PlainUdpSource::port() const {
  boost::system::error_code ec;
  const auto e = socket_.local_endpoint(ec);
  return ec ? 0 : e.port();
}

void PlainUdpSource::receive() {
  socket_.async_receive_from(
      asio::buffer(buffer_), sender_,
      [this, alive = alive_](const boost::system::error_code& ec, std::size_t n) {
        if (!*alive || ec == asio::error::operation_aborted) return;
        if (ec) {
          ++stats_.receive_errors;
        } else {
          on_datagram(n);
        }
        receive();
      });
}

void PlainUdpSource::on_datagram(std::size_t n) {
  ++stats_.datagrams;
  auto frame = decode_plain(std::span<const std::uint8_t>(buffer_.data(), n));
  if (!frame) return stats_.count_malformed(frame.error());
  ++stats_.frames;
  if (on_frame_) on_frame_(*frame, clock_.now());
}

}  // namespace flockd::mocap
