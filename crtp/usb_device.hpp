#pragma once
// The UsbDevice seam: control and bulk transfers with timeouts and classified errors.
// libusb in production (crtp/libusb_backend.hpp); the mock Crazyradio in tests and the demo
// plugs in from the simulator layer above (sim/mock_crazyradio.hpp). The Crazyradio driver
// is the same code over both.

#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"

namespace flockd::crtp {

enum class UsbError {
  no_device,  // unplugged (LIBUSB_ERROR_NO_DEVICE)
  timeout,    // the transfer did not complete in time
  pipe,       // endpoint stalled / request not supported
  io,         // I/O error on the bus
  access,     // permission denied (udev rules)
  busy,       // claimed by another process
  overflow,   // the device sent more than asked for
  other,
};
std::string_view to_string(UsbError e);

struct UsbDeviceInfo {
  std::uint16_t vendor_id = 0;
  std::uint16_t product_id = 0;
  std::uint16_t bcd_device = 0;  // firmware version on a Crazyradio
  std::string serial;            // empty if it could not be read
  std::uint8_t bus = 0;
  std::uint8_t address = 0;
  bool operator==(const UsbDeviceInfo&) const = default;
};

using UsbTimeout = std::chrono::milliseconds;

// One opened device; closing is the destructor's job.
class UsbDevice {
 public:
  virtual ~UsbDevice() = default;
  virtual const UsbDeviceInfo& info() const = 0;
  // Vendor request, host to device (bmRequestType 0x40).
  virtual Result<void, UsbError> control_out(std::uint8_t request, std::uint16_t value,
                                             std::uint16_t index,
                                             std::span<const std::uint8_t> data,
                                             UsbTimeout timeout) = 0;
  // Vendor request, device to host (bmRequestType 0xC0). Returns the bytes received.
  virtual Result<std::size_t, UsbError> control_in(std::uint8_t request, std::uint16_t value,
                                                   std::uint16_t index,
                                                   std::span<std::uint8_t> data,
                                                   UsbTimeout timeout) = 0;
  virtual Result<std::size_t, UsbError> bulk_out(std::uint8_t endpoint,
                                                 std::span<const std::uint8_t> data,
                                                 UsbTimeout timeout) = 0;
  virtual Result<std::size_t, UsbError> bulk_in(std::uint8_t endpoint, std::span<std::uint8_t> data,
                                                UsbTimeout timeout) = 0;
};

struct UsbHotplugEvent {
  enum class Kind { arrived, left };
  Kind kind = Kind::arrived;
  UsbDeviceInfo device;
};
std::string_view to_string(UsbHotplugEvent::Kind k);

// Finds, opens and watches devices.
class UsbBackend {
 public:
  virtual ~UsbBackend() = default;
  virtual std::vector<UsbDeviceInfo> list(std::uint16_t vendor_id, std::uint16_t product_id) = 0;
  virtual Result<std::unique_ptr<UsbDevice>, UsbError> open(const UsbDeviceInfo& device) = 0;
  // Arrivals and removals since the last call; never blocks.
  virtual std::vector<UsbHotplugEvent> poll_hotplug() = 0;
};

inline constexpr std::uint16_t kCrazyradioVendorId = 0x1915;
inline constexpr std::uint16_t kCrazyradioProductId = 0x7777;
inline constexpr std::uint8_t kCrazyradioBulkOut = 0x01;
inline constexpr std::uint8_t kCrazyradioBulkIn = 0x81;

}  // namespace flockd::crtp
