#pragma once
// The production UsbBackend: libusb-1.0. Enumerates Crazyradios (1915:7777), opens them
// (reset on Linux, configuration 1, interface 0 claimed) and reports hotplug arrivals and
// removals. libusb types stay out of this header so users need no libusb include path.

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <vector>

#include "base/result.hpp"
#include "crtp/usb_device.hpp"

struct libusb_context;
struct libusb_device_handle;

namespace flockd::crtp {

// A libusb error code (LIBUSB_ERROR_*, negative) as a UsbError. Anything without its own
// UsbError (and any non-negative value) is UsbError::other.
UsbError usb_error_from_libusb(int code);

// What changed between two enumerations: removals first, then arrivals. Devices are the
// same when bus, address, vendor, product and bcdDevice match (the serial is not compared:
// reading it can fail once and work the next time).
std::vector<UsbHotplugEvent> diff_usb_device_lists(const std::vector<UsbDeviceInfo>& before,
                                                   const std::vector<UsbDeviceInfo>& after);

// Shared by the backend and every device it opened: handles must be closed before
// libusb_exit, whatever the order in which their owners go away.
using LibusbContextPtr = std::shared_ptr<libusb_context>;

// One opened device. The destructor releases interface 0 and closes the handle.
class LibusbDevice final : public UsbDevice {
 public:
  ~LibusbDevice() override;
  LibusbDevice(const LibusbDevice&) = delete;
  LibusbDevice& operator=(const LibusbDevice&) = delete;

  const UsbDeviceInfo& info() const override { return info_; }
  Result<void, UsbError> control_out(std::uint8_t request, std::uint16_t value, std::uint16_t index,
                                     std::span<const std::uint8_t> data,
                                     UsbTimeout timeout) override;
  Result<std::size_t, UsbError> control_in(std::uint8_t request, std::uint16_t value,
                                           std::uint16_t index, std::span<std::uint8_t> data,
                                           UsbTimeout timeout) override;
  Result<std::size_t, UsbError> bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data,
                                         UsbTimeout timeout) override;
  Result<std::size_t, UsbError> bulk_in(std::uint8_t endpoint, std::span<std::uint8_t> data,
                                        UsbTimeout timeout) override;

 private:
  friend class LibusbBackend;
  struct HandleCloser {
    void operator()(libusb_device_handle* h) const;
  };
  using HandlePtr = std::unique_ptr<libusb_device_handle, HandleCloser>;
  LibusbDevice(LibusbContextPtr context, HandlePtr handle, UsbDeviceInfo info);

  LibusbContextPtr context_;  // declared first: outlives handle_
  HandlePtr handle_;
  UsbDeviceInfo info_;
};

// list/open/poll_hotplug are meant for one thread (the event loop); opened devices may be
// used from other threads (libusb's synchronous API is thread-safe). libusb may run the
// hotplug callback in any thread that handles events (also inside a worker's transfer), so
// the callback only queues, under a mutex.
class LibusbBackend final : public UsbBackend {
 public:
  // Fails only if libusb_init fails.
  static Result<std::unique_ptr<LibusbBackend>, UsbError> create();
  ~LibusbBackend() override;
  LibusbBackend(const LibusbBackend&) = delete;
  LibusbBackend& operator=(const LibusbBackend&) = delete;

  // Devices with these IDs; serial read from the string descriptor (empty on failure,
  // e.g. before udev has set permissions), cached per bus/address. Empty if enumeration
  // fails.
  std::vector<UsbDeviceInfo> list(std::uint16_t vendor_id, std::uint16_t product_id) override;
  // Finds the device by bus+address (or by serial when bus and address are 0), opens it,
  // resets it (Linux; re-opens once if the reset made it re-enumerate), selects
  // configuration 1 if needed and claims interface 0.
  Result<std::unique_ptr<UsbDevice>, UsbError> open(const UsbDeviceInfo& device) override;
  // Crazyradio (1915:7777) arrivals and removals since create() or the last call. With
  // libusb hotplug: events queued by the callback. Without: list() diffed against the last
  // one, at most every kPollInterval (an empty answer in between).
  std::vector<UsbHotplugEvent> poll_hotplug() override;

  bool hotplug_supported() const { return hotplug_registered_; }

  static constexpr std::chrono::milliseconds kPollInterval{500};
  static constexpr std::size_t kMaxQueuedEvents = 256;

  // Called by the libusb hotplug callback only: no I/O, just the queue.
  void queue_event(UsbHotplugEvent event);

 private:
  explicit LibusbBackend(LibusbContextPtr context);

  LibusbContextPtr context_;
  bool hotplug_registered_ = false;
  int hotplug_handle_ = 0;

  std::mutex queue_mutex_;  // guards queue_ and queue_overflowed_
  std::vector<UsbHotplugEvent> queue_;
  bool queue_overflowed_ = false;

  std::vector<UsbDeviceInfo> known_;      // last enumeration (serial cache, "left" details)
  std::vector<UsbDeviceInfo> last_list_;  // without hotplug: what the last poll saw
  std::chrono::steady_clock::time_point last_poll_{};
};

}  // namespace flockd::crtp
