#include "crtp/libusb_backend.hpp"

#include <libusb.h>

#include <algorithm>
#include <array>
#include <climits>
#include <string>
#include <utility>

namespace flockd::crtp {

namespace {

// bmRequestType: vendor request to the device, out (0x40) and in (0xC0). libusb's enums
// are distinct types; combine them as integers.
constexpr std::uint8_t kVendorOut = static_cast<std::uint8_t>(
    int{LIBUSB_ENDPOINT_OUT} | int{LIBUSB_REQUEST_TYPE_VENDOR} | int{LIBUSB_RECIPIENT_DEVICE});
constexpr std::uint8_t kVendorIn = static_cast<std::uint8_t>(
    int{LIBUSB_ENDPOINT_IN} | int{LIBUSB_REQUEST_TYPE_VENDOR} | int{LIBUSB_RECIPIENT_DEVICE});
static_assert(kVendorOut == 0x40 && kVendorIn == 0xC0);
constexpr int kConfiguration = 1;
constexpr int kInterface = 0;
constexpr std::size_t kMaxPortDepth = 7;  // USB 3 allows 7 tiers below the root

// libusb takes 0 as "no timeout": never let a computed timeout become that.
unsigned int timeout_ms(UsbTimeout t) {
  if (t.count() <= 0) return 1;
  if (t.count() > static_cast<long long>(UINT_MAX)) return UINT_MAX;
  return static_cast<unsigned int>(t.count());
}

bool same_device(const UsbDeviceInfo& a, const UsbDeviceInfo& b) {
  return a.bus == b.bus && a.address == b.address && a.vendor_id == b.vendor_id &&
         a.product_id == b.product_id && a.bcd_device == b.bcd_device;
}

struct DeviceListFree {
  void operator()(libusb_device** list) const { libusb_free_device_list(list, 1); }
};
using DeviceList = std::unique_ptr<libusb_device*, DeviceListFree>;

// The device list and its length; empty on failure.
std::pair<DeviceList, std::size_t> device_list(libusb_context* ctx) {
  libusb_device** raw = nullptr;
  const ssize_t n = libusb_get_device_list(ctx, &raw);
  if (n < 0) return {DeviceList(), 0};
  return {DeviceList(raw), static_cast<std::size_t>(n)};
}

// Descriptor data only: no I/O (libusb caches device descriptors), so this is safe in the
// hotplug callback too.
bool describe(libusb_device* dev, UsbDeviceInfo& out, std::uint8_t* serial_index = nullptr) {
  libusb_device_descriptor d{};
  if (libusb_get_device_descriptor(dev, &d) != 0) return false;
  out.vendor_id = d.idVendor;
  out.product_id = d.idProduct;
  out.bcd_device = d.bcdDevice;
  out.bus = libusb_get_bus_number(dev);
  out.address = libusb_get_device_address(dev);
  if (serial_index) *serial_index = d.iSerialNumber;
  return true;
}

// Opens the device briefly; empty if there is no serial or it cannot be read.
std::string read_serial(libusb_device* dev, std::uint8_t index) {
  if (index == 0) return {};
  libusb_device_handle* h = nullptr;
  if (libusb_open(dev, &h) != 0) return {};
  std::array<unsigned char, 128> buf{};
  const int n = libusb_get_string_descriptor_ascii(h, index, buf.data(), buf.size());
  libusb_close(h);
  if (n <= 0) return {};
  return std::string(reinterpret_cast<const char*>(buf.data()), static_cast<std::size_t>(n));
}

// The serial from an earlier enumeration of the same device, else read now.
std::string cached_serial(const std::vector<UsbDeviceInfo>& known, libusb_device* dev,
                          const UsbDeviceInfo& info, std::uint8_t index) {
  const auto it = std::find_if(known.begin(), known.end(), [&](const UsbDeviceInfo& k) {
    return same_device(k, info) && !k.serial.empty();
  });
  return it != known.end() ? it->serial : read_serial(dev, index);
}

std::vector<std::uint8_t> port_path(libusb_device* dev) {
  std::array<std::uint8_t, kMaxPortDepth> ports{};
  const int n = libusb_get_port_numbers(dev, ports.data(), static_cast<int>(ports.size()));
  if (n <= 0) return {};
  return {ports.begin(), ports.begin() + n};
}

int LIBUSB_CALL on_hotplug(libusb_context*, libusb_device* dev, libusb_hotplug_event event,
                           void* user) {
  UsbHotplugEvent e;
  e.kind = event == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED ? UsbHotplugEvent::Kind::arrived
                                                        : UsbHotplugEvent::Kind::left;
  describe(dev, e.device);
  try {
    static_cast<LibusbBackend*>(user)->queue_event(std::move(e));
  } catch (...) {
    // Out of memory or a broken mutex inside a C callback: nothing sensible to do here;
    // an exception must not unwind through libusb.
  }
  return 0;  // stay registered
}

}  // namespace

UsbError usb_error_from_libusb(int code) {
  switch (code) {
    case LIBUSB_ERROR_NO_DEVICE:
      return UsbError::no_device;
    case LIBUSB_ERROR_TIMEOUT:
      return UsbError::timeout;
    case LIBUSB_ERROR_PIPE:
      return UsbError::pipe;
    case LIBUSB_ERROR_IO:
      return UsbError::io;
    case LIBUSB_ERROR_ACCESS:
      return UsbError::access;
    case LIBUSB_ERROR_BUSY:
      return UsbError::busy;
    case LIBUSB_ERROR_OVERFLOW:
      return UsbError::overflow;
    default:
      return UsbError::other;
  }
}

std::vector<UsbHotplugEvent> diff_usb_device_lists(const std::vector<UsbDeviceInfo>& before,
                                                   const std::vector<UsbDeviceInfo>& after) {
  std::vector<UsbHotplugEvent> events;
  auto contains = [](const std::vector<UsbDeviceInfo>& v, const UsbDeviceInfo& d) {
    return std::any_of(v.begin(), v.end(),
                       [&](const UsbDeviceInfo& x) { return same_device(x, d); });
  };
  for (const auto& d : before) {
    if (!contains(after, d)) events.push_back({UsbHotplugEvent::Kind::left, d});
  }
  for (const auto& d : after) {
    if (!contains(before, d)) events.push_back({UsbHotplugEvent::Kind::arrived, d});
  }
  return events;
}

// --- LibusbDevice ---------------------------------------------------------------------

void LibusbDevice::HandleCloser::operator()(libusb_device_handle* h) const {
  libusb_close(h);
}

LibusbDevice::LibusbDevice(LibusbContextPtr context, HandlePtr handle, UsbDeviceInfo info)
    : context_(std::move(context)), handle_(std::move(handle)), info_(std::move(info)) {}

LibusbDevice::~LibusbDevice() {
  // Releasing cleanly matters: a dongle left mid-exchange can hang until replugged. Fails
  // harmlessly (NO_DEVICE) when it was unplugged.
  if (handle_) libusb_release_interface(handle_.get(), kInterface);
}

Result<void, UsbError> LibusbDevice::control_out(std::uint8_t request, std::uint16_t value,
                                                 std::uint16_t index,
                                                 std::span<const std::uint8_t> data,
                                                 UsbTimeout timeout) {
  if (data.size() > 0xFFFF) return unexpected(UsbError::other);
  // libusb does not write through the pointer of an OUT transfer.
  auto* bytes = const_cast<unsigned char*>(data.data());
  const int r =
      libusb_control_transfer(handle_.get(), kVendorOut, request, value, index, bytes,
                              static_cast<std::uint16_t>(data.size()), timeout_ms(timeout));
  if (r < 0) return unexpected(usb_error_from_libusb(r));
  if (static_cast<std::size_t>(r) != data.size()) return unexpected(UsbError::io);
  return {};
}

Result<std::size_t, UsbError> LibusbDevice::control_in(std::uint8_t request, std::uint16_t value,
                                                       std::uint16_t index,
                                                       std::span<std::uint8_t> data,
                                                       UsbTimeout timeout) {
  if (data.size() > 0xFFFF) return unexpected(UsbError::other);
  const int r =
      libusb_control_transfer(handle_.get(), kVendorIn, request, value, index, data.data(),
                              static_cast<std::uint16_t>(data.size()), timeout_ms(timeout));
  if (r < 0) return unexpected(usb_error_from_libusb(r));
  return static_cast<std::size_t>(r);
}

Result<std::size_t, UsbError> LibusbDevice::bulk_out(std::uint8_t endpoint,
                                                     std::span<const std::uint8_t> data,
                                                     UsbTimeout timeout) {
  if (data.size() > static_cast<std::size_t>(INT_MAX)) return unexpected(UsbError::other);
  int transferred = 0;
  auto* bytes = const_cast<unsigned char*>(data.data());
  const int r = libusb_bulk_transfer(handle_.get(), endpoint, bytes, static_cast<int>(data.size()),
                                     &transferred, timeout_ms(timeout));
  if (r < 0) return unexpected(usb_error_from_libusb(r));
  return static_cast<std::size_t>(transferred);
}

Result<std::size_t, UsbError> LibusbDevice::bulk_in(std::uint8_t endpoint,
                                                    std::span<std::uint8_t> data,
                                                    UsbTimeout timeout) {
  if (data.size() > static_cast<std::size_t>(INT_MAX)) return unexpected(UsbError::other);
  int transferred = 0;
  const int r =
      libusb_bulk_transfer(handle_.get(), endpoint, data.data(), static_cast<int>(data.size()),
                           &transferred, timeout_ms(timeout));
  if (r < 0) return unexpected(usb_error_from_libusb(r));
  return static_cast<std::size_t>(transferred);
}

// --- LibusbBackend --------------------------------------------------------------------

Result<std::unique_ptr<LibusbBackend>, UsbError> LibusbBackend::create() {
  libusb_context* raw = nullptr;
  const int r = libusb_init(&raw);
  if (r < 0) return unexpected(usb_error_from_libusb(r));
  LibusbContextPtr context(raw, [](libusb_context* c) { libusb_exit(c); });
  return std::unique_ptr<LibusbBackend>(new LibusbBackend(std::move(context)));
}

LibusbBackend::LibusbBackend(LibusbContextPtr context) : context_(std::move(context)) {
  if (libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) {
    libusb_hotplug_callback_handle handle = 0;
    const int r = libusb_hotplug_register_callback(
        context_.get(),
        static_cast<libusb_hotplug_event>(LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED |
                                          LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT),
        LIBUSB_HOTPLUG_NO_FLAGS, kCrazyradioVendorId, kCrazyradioProductId,
        LIBUSB_HOTPLUG_MATCH_ANY, on_hotplug, this, &handle);
    if (r == LIBUSB_SUCCESS) {
      hotplug_registered_ = true;
      hotplug_handle_ = handle;
    }
  }
  // Changes are reported relative to what is present now.
  last_list_ = list(kCrazyradioVendorId, kCrazyradioProductId);
  last_poll_ = std::chrono::steady_clock::now();
}

LibusbBackend::~LibusbBackend() {
  // After this returns libusb no longer calls on_hotplug with `this`.
  if (hotplug_registered_) libusb_hotplug_deregister_callback(context_.get(), hotplug_handle_);
}

void LibusbBackend::queue_event(UsbHotplugEvent event) {
  std::lock_guard lock(queue_mutex_);
  if (queue_.size() >= kMaxQueuedEvents) {
    queue_overflowed_ = true;  // poll_hotplug resynchronises from a fresh enumeration
    return;
  }
  queue_.push_back(std::move(event));
}

std::vector<UsbDeviceInfo> LibusbBackend::list(std::uint16_t vendor_id, std::uint16_t product_id) {
  std::vector<UsbDeviceInfo> out;
  auto [devices, n] = device_list(context_.get());
  for (std::size_t i = 0; i < n; ++i) {
    libusb_device* dev = devices.get()[i];
    UsbDeviceInfo info;
    std::uint8_t serial_index = 0;
    if (!describe(dev, info, &serial_index)) continue;
    if (info.vendor_id != vendor_id || info.product_id != product_id) continue;
    info.serial = cached_serial(known_, dev, info, serial_index);
    out.push_back(std::move(info));
  }
  // Refresh the cache for these IDs; keep what other IDs left there.
  std::erase_if(known_, [&](const UsbDeviceInfo& k) {
    return k.vendor_id == vendor_id && k.product_id == product_id;
  });
  known_.insert(known_.end(), out.begin(), out.end());
  return out;
}

Result<std::unique_ptr<UsbDevice>, UsbError> LibusbBackend::open(const UsbDeviceInfo& wanted) {
  const bool by_location = wanted.bus != 0 || wanted.address != 0;
  if (!by_location && wanted.serial.empty()) return unexpected(UsbError::other);

  libusb_device_handle* raw = nullptr;
  UsbDeviceInfo info;
  std::vector<std::uint8_t> ports;
  {
    auto [devices, n] = device_list(context_.get());
    libusb_device* found = nullptr;
    for (std::size_t i = 0; i < n && !found; ++i) {
      libusb_device* dev = devices.get()[i];
      UsbDeviceInfo d;
      std::uint8_t serial_index = 0;
      if (!describe(dev, d, &serial_index)) continue;
      if (wanted.vendor_id != 0 &&
          (d.vendor_id != wanted.vendor_id || d.product_id != wanted.product_id)) {
        continue;
      }
      if (by_location) {
        if (d.bus != wanted.bus || d.address != wanted.address) continue;
        d.serial = cached_serial(known_, dev, d, serial_index);
        // A replugged dongle gets a new address, but be sure it is the one asked for.
        if (!wanted.serial.empty() && !d.serial.empty() && d.serial != wanted.serial) continue;
        if (d.serial.empty()) d.serial = wanted.serial;
      } else {
        d.serial = cached_serial(known_, dev, d, serial_index);
        if (d.serial != wanted.serial) continue;
      }
      found = dev;
      info = d;
    }
    if (!found) return unexpected(UsbError::no_device);
    ports = port_path(found);
    if (const int r = libusb_open(found, &raw); r < 0) {
      return unexpected(usb_error_from_libusb(r));
    }
  }
  LibusbDevice::HandlePtr handle(raw);

#ifdef __linux__
  // A dongle reused without a reset can time out (cflib does the same on Linux).
  bool reenumerated = false;
  if (const int r = libusb_reset_device(handle.get()); r == LIBUSB_ERROR_NOT_FOUND) {
    reenumerated = true;
  } else if (r < 0) {
    return unexpected(usb_error_from_libusb(r));
  } else {
    int config = 0;
    const int c = libusb_get_configuration(handle.get(), &config);
    reenumerated = c == LIBUSB_ERROR_NO_DEVICE || c == LIBUSB_ERROR_NOT_FOUND;
  }
  if (reenumerated) {
    // The old handle is dead; the device came back at a new address on the same port.
    handle.reset();
    auto [devices, n] = device_list(context_.get());
    libusb_device* found = nullptr;
    for (std::size_t i = 0; i < n && !found; ++i) {
      libusb_device* dev = devices.get()[i];
      UsbDeviceInfo d;
      if (!describe(dev, d)) continue;
      if (d.bus != info.bus || d.vendor_id != info.vendor_id || d.product_id != info.product_id ||
          ports.empty() || port_path(dev) != ports) {
        continue;
      }
      found = dev;
      d.serial = info.serial;
      info = d;
    }
    if (!found) return unexpected(UsbError::no_device);  // not back yet: caller retries later
    if (const int r = libusb_open(found, &raw); r < 0) {
      return unexpected(usb_error_from_libusb(r));
    }
    handle.reset(raw);
  }
#endif

  int config = 0;
  if (const int r = libusb_get_configuration(handle.get(), &config); r < 0) {
    return unexpected(usb_error_from_libusb(r));
  }
  if (config != kConfiguration) {
    if (const int r = libusb_set_configuration(handle.get(), kConfiguration); r < 0) {
      return unexpected(usb_error_from_libusb(r));
    }
  }
  if (const int r = libusb_claim_interface(handle.get(), kInterface); r < 0) {
    return unexpected(usb_error_from_libusb(r));
  }
  return std::unique_ptr<UsbDevice>(new LibusbDevice(context_, std::move(handle), std::move(info)));
}

std::vector<UsbHotplugEvent> LibusbBackend::poll_hotplug() {
  if (!hotplug_registered_) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_poll_ < kPollInterval) return {};
    last_poll_ = now;
    auto current = list(kCrazyradioVendorId, kCrazyradioProductId);
    auto events = diff_usb_device_lists(last_list_, current);
    last_list_ = std::move(current);
    return events;
  }

  // Zero timeout: runs callbacks for what is already pending, never waits.
  timeval zero{0, 0};
  libusb_handle_events_timeout_completed(context_.get(), &zero, nullptr);

  std::vector<UsbHotplugEvent> events;
  bool overflowed = false;
  {
    std::lock_guard lock(queue_mutex_);
    events.swap(queue_);
    std::swap(overflowed, queue_overflowed_);
  }
  if (overflowed) {
    auto current = list(kCrazyradioVendorId, kCrazyradioProductId);
    events = diff_usb_device_lists(last_list_, current);
    last_list_ = std::move(current);
    return events;
  }
  if (events.empty()) return events;

  // Serials: arrivals from a fresh enumeration (the callback may not do I/O), removals from
  // what was known before.
  const auto before = known_;
  auto current = list(kCrazyradioVendorId, kCrazyradioProductId);
  for (auto& e : events) {
    const auto& source = e.kind == UsbHotplugEvent::Kind::arrived ? current : before;
    const auto it = std::find_if(source.begin(), source.end(),
                                 [&](const UsbDeviceInfo& d) { return same_device(d, e.device); });
    if (it != source.end()) e.device.serial = it->serial;
  }
  last_list_ = std::move(current);
  return events;
}

}  // namespace flockd::crtp
