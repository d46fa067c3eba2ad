#pragma once
// Packet capture (docs/capture.md): one JSON object per line for every radio exchange the
// schedulers make (unicast with its ack, or broadcast), and a pretty-printer that decodes
// each line's packets with the CRTP codecs into one human line.
//
//   {"t":1.234567,"dt":0.0007,"radio":0,"link":"cf1","channel":80,"rate":"2M",
//    "address":"E7E7E7E701","ack":true,"tx":"7C07...","acked":true,"retries":0,"rx":"F3"}
//
// t is seconds since the capture's epoch at the start of the exchange; tx and rx are the
// radio payloads in upper-case hex, CRTP header (with its safelink bits) first. Optional
// fields: dt, link, tx2 (second packet of a two-packet broadcast transfer), error (the
// UsbError of a failed exchange).

#include <cstdint>
#include <fstream>
#include <iosfwd>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "crtp/uri.hpp"

namespace flockd::crtp {

struct CaptureRecord {
  double t = 0.0;    // s since the capture's epoch, start of the exchange
  double dt = 0.0;   // s the USB exchange took (0: not recorded)
  int radio = 0;     // the dongle's index
  std::string link;  // link name, "broadcast", or empty
  int channel = kDefaultChannel;
  DataRate rate = DataRate::rate_2m;
  std::uint64_t address = kDefaultAddress;
  bool ack = true;  // ack requested (false for broadcasts)
  std::vector<std::uint8_t> tx;
  std::vector<std::uint8_t> tx2;  // second packet in the same transfer, or empty
  bool acked = false;
  int retries = 0;
  std::vector<std::uint8_t> rx;  // ack payload
  std::string error;             // to_string(UsbError) if the exchange failed
  bool operator==(const CaptureRecord&) const = default;
};

// Upper-case hex without separators, and back (either case; odd length or a non-hex
// character is an error).
std::string to_hex(std::span<const std::uint8_t> bytes);
Result<std::vector<std::uint8_t>> from_hex(std::string_view hex);
// 10 upper-case hex digits.
std::string address_hex(std::uint64_t address);

// One line, no newline. Fields in the order of the example above.
std::string to_json_line(const CaptureRecord& r);
// Checks every required field and its type; the error names the field.
Result<CaptureRecord> parse_capture_line(std::string_view line);

// Writes lines to a file or a stream. Thread-safe: several dongle workers share one.
// Write errors are counted, never thrown (a full disk must not stop the radio).
class CaptureWriter {
 public:
  // Truncates the file. `epoch` is the clock time written as t = 0.
  static Result<std::unique_ptr<CaptureWriter>> open(const std::string& path, Nanos epoch);
  // `out` must outlive the writer.
  CaptureWriter(std::ostream& out, Nanos epoch);
  CaptureWriter(const CaptureWriter&) = delete;
  CaptureWriter& operator=(const CaptureWriter&) = delete;

  Nanos epoch() const { return epoch_; }
  double seconds(Nanos t) const { return to_seconds(t - epoch_); }
  void write(const CaptureRecord& r);
  void flush();
  std::uint64_t lines() const;
  std::uint64_t write_errors() const;

 private:
  CaptureWriter(std::unique_ptr<std::ofstream> file, Nanos epoch);

  std::unique_ptr<std::ofstream> file_;
  std::ostream* out_;
  const Nanos epoch_;
  mutable std::mutex mutex_;
  std::uint64_t lines_ = 0;
  std::uint64_t errors_ = 0;
};

// One radio payload in words: "7:0 setpoint position (1.000, 2.000, 0.500) yaw 90.0 deg".
// `uplink` picks the request or the reply decoder where a port has both. Never fails:
// what does not decode is shown as port:channel and hex with the decoder's complaint.
std::string describe_radio_packet(std::span<const std::uint8_t> wire, bool uplink);
// One capture record as one line: time, radio, link, target, what went out, what came back.
std::string describe_record(const CaptureRecord& r);

struct PrettyPrintSummary {
  std::uint64_t lines = 0;
  std::uint64_t bad_lines = 0;  // not a capture record: printed as "line N: <error>"
};
// Every line of `in` to `out`, described; blank lines are skipped.
PrettyPrintSummary pretty_print_capture(std::istream& in, std::ostream& out);

}  // namespace flockd::crtp
