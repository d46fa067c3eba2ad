// The real libusb code path (LibusbBackend, LibusbDevice and the Crazyradio driver on top)
// against emulated Crazyradios: umockdev fakes sysfs and the usbfs device nodes and replays a
// usbmon capture that this test writes by hand from the protocol reference. The replay is
// strict and in order: a control request or bulk OUT whose bytes differ from the capture
// never completes (the transfer times out), so the checks below fail on any wrong byte.
//
// The test re-runs this binary under `umockdev-run` (it needs its LD_PRELOAD library); the
// child part is the "libusb child" case (one linear case: each dongle's capture is replayed
// once, so no SUBCASE re-runs), which does nothing unless FLOCKD_UMOCKDEV_DIR is set. Without
// umockdev-run installed (Debian: umockdev) the parent case fails.

#include <doctest/doctest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "crtp/crazyradio.hpp"
#include "crtp/libusb_backend.hpp"

extern char** environ;

namespace flockd::crtp {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

constexpr const char* kChildDirVar = "FLOCKD_UMOCKDEV_DIR";

// One emulated dongle: where it sits and what it is.
struct Dongle {
  const char* port;  // sysfs name under usb1
  std::uint8_t devnum;
  std::uint16_t bcd;
  const char* serial;
};
constexpr Dongle kPa{"1-1", 2, 0x9955, "PA0000000001"};
constexpr Dongle kCr2{"1-2", 3, 0x0504, "CR20000000001"};
constexpr Dongle kCr2Stall{"1-3", 4, 0x0504, "CR20000000002"};  // SET_INLINE_MODE stalls

std::string sysfs_path(const Dongle& d) {
  return std::string("/sys/devices/pci0000:00/0000:00:14.0/usb1/") + d.port;
}

std::string hex(const Bytes& b) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (auto v : b) {
    out += kHex[v >> 4];
    out += kHex[v & 0xF];
  }
  return out;
}

// Device descriptor, then configuration 1: interface 0 (vendor class) with bulk EP 0x81
// and 0x01, 64 bytes (crazyflie-protocol.md 1.1). iSerialNumber = 3.
Bytes descriptors(std::uint16_t bcd) {
  return {0x12, 0x01, 0x00, 0x02, 0x00, 0x00, 0x00, 0x40, 0x15, 0x19, 0x77, 0x77,
          static_cast<std::uint8_t>(bcd & 0xFF), static_cast<std::uint8_t>(bcd >> 8), 0x01, 0x02,
          0x03, 0x01,
          // configuration
          0x09, 0x02, 0x20, 0x00, 0x01, 0x01, 0x00, 0x80, 0x32,
          // interface 0
          0x09, 0x04, 0x00, 0x00, 0x02, 0xFF, 0x00, 0x00, 0x00,
          // endpoints
          0x07, 0x05, 0x81, 0x02, 0x40, 0x00, 0x00, 0x07, 0x05, 0x01, 0x02, 0x40, 0x00, 0x00};
}

std::string device_description(const Dongle& d) {
  char busdev[32];
  std::snprintf(busdev, sizeof busdev, "bus/usb/001/%03u", d.devnum);
  char bcd[8];
  std::snprintf(bcd, sizeof bcd, "%04x", d.bcd);
  std::string s;
  s += "P: " + sysfs_path(d).substr(4) + "\n";
  s += std::string("N: ") + busdev + "\n";
  s += std::string("E: DEVNAME=/dev/") + busdev + "\n";
  s += "E: DEVTYPE=usb_device\nE: DRIVER=usb\nE: SUBSYSTEM=usb\n";
  s += std::string("E: PRODUCT=1915/7777/") + bcd + "\n";
  s += "E: BUSNUM=001\n";
  s += "E: DEVNUM=" + std::string(busdev + 12) + "\n";
  s += "A: bConfigurationValue=1\nA: bNumConfigurations=1\nA: busnum=1\n";
  s += "A: devnum=" + std::to_string(d.devnum) + "\n";
  s += "A: idVendor=1915\nA: idProduct=7777\n";
  s += std::string("A: bcdDevice=") + bcd + "\n";
  s += "A: speed=12\n";
  s += std::string("A: serial=") + d.serial + "\n";
  s += "H: descriptors=" + hex(descriptors(d.bcd)) + "\n\n";
  return s;
}

// A usbmon capture (pcap, LINKTYPE_USB_LINUX_MMAPPED) of what the host should do, with the
// device's answers. Sizes follow usbmon: urb_len of a control submit is wLength.
class UsbmonCapture {
 public:
  explicit UsbmonCapture(std::uint8_t devnum) : devnum_(devnum) {}

  void control_out(std::uint8_t request, std::uint16_t value, const Bytes& data = {},
                   int status = 0) {
    const Bytes setup =
        setup_packet(0x40, request, value, 0, static_cast<std::uint16_t>(data.size()));
    record('S', 2, 0x00, static_cast<std::uint32_t>(data.size()), data, setup, 0);
    record('C', 2, 0x00, status == 0 ? static_cast<std::uint32_t>(data.size()) : 0, {}, {}, status);
    ++id_;
  }
  void control_in(std::uint8_t type, std::uint8_t request, std::uint16_t value, std::uint16_t index,
                  std::uint16_t length, const Bytes& answer) {
    record('S', 2, 0x00, length, {}, setup_packet(type, request, value, index, length), 0);
    record('C', 2, 0x00, static_cast<std::uint32_t>(answer.size()), answer, {}, 0);
    ++id_;
  }
  // What list() does once per dongle: language IDs, then the serial string (index 3).
  void serial_read(const std::string& serial) {
    control_in(0x80, 6, 0x0300, 0, 4, {0x04, 0x03, 0x09, 0x04});
    Bytes desc{static_cast<std::uint8_t>(2 + 2 * serial.size()), 0x03};
    for (char c : serial) {
      desc.push_back(static_cast<std::uint8_t>(c));
      desc.push_back(0);
    }
    control_in(0x80, 6, 0x0303, 0x0409, 255, desc);
  }
  void bulk_out(const Bytes& data, int status = 0) {
    record('S', 3, 0x01, static_cast<std::uint32_t>(data.size()), data, {}, 0);
    record('C', 3, 0x01, status == 0 ? static_cast<std::uint32_t>(data.size()) : 0, {}, {}, status);
    ++id_;
  }
  // nullopt: the device never answers (the host's IN times out).
  void bulk_in(std::uint32_t size, const std::optional<Bytes>& answer) {
    record('S', 3, 0x81, size, {}, {}, 0);
    if (answer) record('C', 3, 0x81, static_cast<std::uint32_t>(answer->size()), *answer, {}, 0);
    ++id_;
  }

  void write(const fs::path& file) const {
    std::ofstream out(file, std::ios::binary);
    Bytes header;
    put(header, std::uint32_t{0xA1B2C3D4});
    put(header, std::uint16_t{2});
    put(header, std::uint16_t{4});
    put(header, std::uint32_t{0});
    put(header, std::uint32_t{0});
    put(header, std::uint32_t{65535});
    put(header, std::uint32_t{220});  // LINKTYPE_USB_LINUX_MMAPPED
    out.write(reinterpret_cast<const char*>(header.data()), static_cast<long>(header.size()));
    out.write(reinterpret_cast<const char*>(records_.data()), static_cast<long>(records_.size()));
  }

 private:
  static Bytes setup_packet(std::uint8_t type, std::uint8_t request, std::uint16_t value,
                            std::uint16_t index, std::uint16_t length) {
    Bytes s{type, request};
    put(s, value);
    put(s, index);
    put(s, length);
    return s;
  }
  template <class T>
  static void put(Bytes& b, T v) {
    for (std::size_t i = 0; i < sizeof(T); ++i) {
      b.push_back(static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i)));
    }
  }
  void record(char kind, std::uint8_t xfer, std::uint8_t ep, std::uint32_t urb_len,
              const Bytes& data, const Bytes& setup, int status) {
    ++tick_;
    Bytes h;  // struct usbmon_packet, 64 bytes
    put(h, id_);
    h.push_back(static_cast<std::uint8_t>(kind));
    h.push_back(xfer);
    h.push_back(ep);
    h.push_back(devnum_);
    put(h, std::uint16_t{1});  // bus
    h.push_back(setup.empty() ? '-' : 0);
    h.push_back(data.empty() ? '<' : 0);
    put(h, std::int64_t{1000});
    put(h, static_cast<std::int32_t>(tick_));
    put(h, static_cast<std::int32_t>(status));
    put(h, urb_len);
    put(h, static_cast<std::uint32_t>(data.size()));
    Bytes s = setup;
    s.resize(8, 0);
    h.insert(h.end(), s.begin(), s.end());
    put(h, std::int32_t{0});   // interval
    put(h, std::int32_t{0});   // start frame
    put(h, std::uint32_t{0});  // transfer flags
    put(h, std::uint32_t{0});  // iso descriptors
    REQUIRE(h.size() == 64);
    h.insert(h.end(), data.begin(), data.end());
    put(records_, std::uint32_t{1000});
    put(records_, static_cast<std::uint32_t>(tick_));
    put(records_, static_cast<std::uint32_t>(h.size()));
    put(records_, static_cast<std::uint32_t>(h.size()));
    records_.insert(records_.end(), h.begin(), h.end());
  }

  std::uint8_t devnum_;
  std::uint64_t id_ = 0x1000;
  std::uint32_t tick_ = 0;
  Bytes records_;
};

constexpr int kEnodev = -19;
constexpr int kEpipe = -32;

const Bytes kE7{0xE7, 0xE7, 0xE7, 0xE7, 0xE7};
const Bytes kDrone1Address{0xE7, 0xE7, 0xE7, 0xE7, 0x01};
const Bytes kBroadcast{0xFF, 0xE7, 0xE7, 0xE7, 0xE7};

void legacy_init(UsbmonCapture& c) {
  c.control_out(0x03, 2);
  c.control_out(0x01, 2);
  c.control_out(0x20, 0);
  c.control_out(0x02, 0, kE7);
  c.control_out(0x04, 3);
  c.control_out(0x06, 3);
  c.control_out(0x05, 0xA0);
  c.control_out(0x10, 1);
}

Bytes repeated(std::size_t n, std::uint8_t v) {
  return Bytes(n, v);
}
Bytes concat(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// What each emulated dongle expects, in order, and answers.
UsbmonCapture pa_capture() {
  UsbmonCapture c(kPa.devnum);
  c.serial_read(kPa.serial);
  legacy_init(c);
  // send to drone 1: channel and address change once, then the exchange.
  c.control_out(0x01, 80);
  c.control_out(0x02, 0, kDrone1Address);
  c.bulk_out({0xFF});
  c.bulk_in(64, Bytes{0x31, 0xAA, 0xBB});
  c.bulk_out({0xFF});
  c.bulk_in(64, Bytes{0x00});
  // Two 20-byte broadcasts in one transfer.
  c.control_out(0x02, 0, kBroadcast);
  c.control_out(0x10, 0);
  c.bulk_out(concat(repeated(20, 0xA1), repeated(20, 0xB2)));
  // Back to drone 1; the answer never comes.
  c.control_out(0x02, 0, kDrone1Address);
  c.control_out(0x10, 1);
  c.bulk_out({0xFF});
  c.bulk_in(64, std::nullopt);
  // The late answer, swallowed by the drain read; then the real exchange.
  c.bulk_in(64, Bytes{0x01});
  c.bulk_out({0xFF});
  c.bulk_in(64, Bytes{0x11});
  return c;
}

UsbmonCapture cr2_capture() {
  UsbmonCapture c(kCr2.devnum);
  c.serial_read(kCr2.serial);
  legacy_init(c);
  c.control_out(0x23, 2);  // inline mode with RSSI (5.3 and later)
  c.bulk_out({0x0B, 0x12, 0x50, 0xE7, 0xE7, 0xE7, 0xE7, 0x01, 0x30, 0x01, 0x02});
  c.bulk_in(64, Bytes{0x05, 0x21, 0x2D, 0xAA, 0xBB});  // acked at -45 dBm
  c.bulk_out({0x09, 0x02, 0x50, 0xFF, 0xE7, 0xE7, 0xE7, 0xE7, 0xFF});
  c.bulk_in(64, Bytes{0x03, 0x00, 0x00});
  return c;
}

UsbmonCapture cr2_stall_capture() {
  UsbmonCapture c(kCr2Stall.devnum);
  c.serial_read(kCr2Stall.serial);
  legacy_init(c);
  c.control_out(0x23, 2, {}, kEpipe);  // STALL: no inline mode after all, neither 2 ...
  c.control_out(0x23, 1, {}, kEpipe);  // ... nor 1
  c.control_out(0x01, 80);
  c.control_out(0x02, 0, kDrone1Address);
  c.bulk_out({0xFF});
  c.bulk_in(64, Bytes{0x01});
  c.bulk_out({0xFF}, kEnodev);  // unplugged
  return c;
}

std::optional<std::string> find_in_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const auto end = dirs.find(':', start);
    const auto dir = dirs.substr(start, end == std::string::npos ? std::string::npos : end - start);
    const auto candidate = (dir.empty() ? std::string(".") : dir) + "/" + name;
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return std::nullopt;
}

TEST_CASE("libusb path on emulated Crazyradios (umockdev)") {
  if (std::getenv(kChildDirVar)) return;  // we are the child
  const auto runner = find_in_path("umockdev-run");
  // scripts/install-deps installs it: without it this test must not pass silently.
  REQUIRE_MESSAGE(runner.has_value(),
                  "umockdev-run not installed (Debian: umockdev; scripts/install-deps)");

  const fs::path dir = fs::temp_directory_path() / ("flockd-umockdev-" + std::to_string(getpid()));
  fs::create_directories(dir);
  {
    std::ofstream devices(dir / "radios.umockdev");
    for (const auto* d : {&kPa, &kCr2, &kCr2Stall}) devices << device_description(*d);
  }
  pa_capture().write(dir / "pa.pcap");
  cr2_capture().write(dir / "cr2.pcap");
  cr2_stall_capture().write(dir / "cr2_stall.pcap");

  const std::string self = fs::read_symlink("/proc/self/exe").string();
  std::vector<std::string> args = {
      *runner,
      "--device=" + (dir / "radios.umockdev").string(),
      "--pcap=" + sysfs_path(kPa) + "=" + (dir / "pa.pcap").string(),
      "--pcap=" + sysfs_path(kCr2) + "=" + (dir / "cr2.pcap").string(),
      "--pcap=" + sysfs_path(kCr2Stall) + "=" + (dir / "cr2_stall.pcap").string(),
      "--",
      self,
      "--test-case=libusb child*",
      "--no-version=true",
  };
  std::vector<std::string> env_strings;
  for (char** e = environ; *e; ++e) {
    const std::string entry = *e;
    if (entry.rfind("ASAN_OPTIONS=", 0) == 0 || entry.rfind(kChildDirVar, 0) == 0) continue;
    env_strings.push_back(entry);
  }
  env_strings.push_back(std::string(kChildDirVar) + "=" + dir.string());
  // The preload library comes before the sanitizer runtime; that is fine for this test.
  const char* asan = std::getenv("ASAN_OPTIONS");
  env_strings.push_back(std::string("ASAN_OPTIONS=") + (asan ? std::string(asan) + ":" : "") +
                        "verify_asan_link_order=0");

  std::vector<char*> argv, envp;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (auto& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);

  pid_t pid = 0;
  REQUIRE(posix_spawn(&pid, runner->c_str(), nullptr, nullptr, argv.data(), envp.data()) == 0);
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);
  fs::remove_all(dir);
  REQUIRE(WIFEXITED(status));
  CHECK_MESSAGE(WEXITSTATUS(status) == 0, "the child (run under umockdev) failed; see above");
}

TEST_CASE("libusb child: driver over LibusbBackend on emulated dongles") {
  if (!std::getenv(kChildDirVar)) return;  // only under umockdev-run, started above

  auto created = LibusbBackend::create();
  REQUIRE(created.has_value());
  auto& backend = **created;
  const auto radios = backend.list(kCrazyradioVendorId, kCrazyradioProductId);
  REQUIRE(radios.size() == 3);
  auto find = [&](const Dongle& d) {
    for (const auto& r : radios) {
      if (r.address == d.devnum) return r;
    }
    FAIL("dongle not listed");
    return UsbDeviceInfo{};
  };
  const auto pa_info = find(kPa);
  CHECK(pa_info.bus == 1);
  CHECK(pa_info.bcd_device == 0x9955);
  CHECK(pa_info.serial == kPa.serial);
  CHECK(find(kCr2).serial == kCr2.serial);
  CHECK(backend.poll_hotplug().empty());
  // Listing again uses the cached serials: the capture has no second serial read.
  CHECK(backend.list(kCrazyradioVendorId, kCrazyradioProductId) == radios);

  // The emulation answers through a socket to another thread: give every answer plenty of
  // time, so only the transfer scripted to go unanswered times out (and the drain read
  // reliably finds the late answer).
  CrazyradioTimeouts slack;
  slack.bulk_in_base = UsbTimeout(300);
  slack.drain = UsbTimeout(300);
  const RadioTarget drone1{80, DataRate::rate_2m, 0xE7E7E7E701};
  const RadioTarget bc{80, DataRate::rate_2m, kBroadcastAddress};
  const Bytes null_packet{0xFF};

  {
    INFO("Crazyradio PA 99.55: legacy mode");
    auto device = backend.open(pa_info);
    REQUIRE(device.has_value());
    CHECK((*device)->info() == pa_info);
    Crazyradio radio(std::move(*device), slack);
    CHECK(radio.firmware().model == RadioModel::crazyradio_pa);
    REQUIRE(radio.init().has_value());
    CHECK_FALSE(radio.inline_active());

    auto ack = radio.send(drone1, null_packet);
    REQUIRE(ack.has_value());
    CHECK(ack->acked);
    CHECK(ack->retries == 3);
    CHECK(ack->payload.size() == 2);
    CHECK(ack->payload[1] == 0xBB);
    ack = radio.send(drone1, null_packet);
    REQUIRE(ack.has_value());
    CHECK_FALSE(ack->acked);

    REQUIRE(radio.broadcast(bc, repeated(20, 0xA1), repeated(20, 0xB2)).has_value());

    ack = radio.send(drone1, null_packet);  // IN timeout through libusb
    REQUIRE(ack.has_value());
    CHECK_FALSE(ack->acked);
    CHECK(radio.stats().in_timeouts == 1);
    ack = radio.send(drone1, null_packet);
    REQUIRE(ack.has_value());
    CHECK(ack->acked);
    CHECK(ack->retries == 1);
    CHECK(radio.stats().stale_answers == 1);
    CHECK(radio.stats().errors == 0);
  }

  {
    INFO("Crazyradio 2.0 5.4: inline mode");
    auto device = backend.open(find(kCr2));
    REQUIRE(device.has_value());
    Crazyradio radio(std::move(*device), slack);
    REQUIRE(radio.init().has_value());
    CHECK(radio.inline_active());
    auto ack = radio.send(drone1, Bytes{0x30, 0x01, 0x02});
    REQUIRE(ack.has_value());
    CHECK(ack->acked);
    CHECK(ack->retries == 2);
    CHECK(ack->rssi_dbm == -45);
    CHECK(ack->payload.size() == 2);
    REQUIRE(radio.broadcast(bc, null_packet).has_value());
    CHECK(radio.stats().errors == 0);
  }

  {
    INFO("Crazyradio 2.0 whose SET_INLINE_MODE stalls, then is unplugged");
    UsbDeviceInfo by_serial;  // open by serial this time
    by_serial.vendor_id = kCrazyradioVendorId;
    by_serial.product_id = kCrazyradioProductId;
    by_serial.serial = kCr2Stall.serial;
    auto device = backend.open(by_serial);
    REQUIRE(device.has_value());
    CHECK((*device)->info().address == kCr2Stall.devnum);
    Crazyradio radio(std::move(*device), slack);
    REQUIRE(radio.init().has_value());  // the libusb PIPE error became the fallback
    CHECK_FALSE(radio.inline_active());
    auto ack = radio.send(drone1, null_packet);
    REQUIRE(ack.has_value());
    CHECK(ack->acked);
    auto gone = radio.send(drone1, null_packet);
    REQUIRE_FALSE(gone.has_value());
    CHECK(gone.error() == UsbError::no_device);
    CHECK(radio.device_lost());
  }
}

}  // namespace
}  // namespace flockd::crtp
