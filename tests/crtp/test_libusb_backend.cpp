// The libusb backend without hardware: context creation, enumeration on a machine with no
// Crazyradio, open failures, the error mapping and the enumeration diff behind the
// hotplug fallback. (No USB device exists here; docs/radio-driver.md lists what was not run.)

#include <doctest/doctest.h>
#include <libusb-1.0/libusb.h>

#include <vector>

#include "crtp/libusb_backend.hpp"

namespace flockd::crtp {
namespace {

TEST_CASE("usb_error_from_libusb maps every libusb error code") {
  struct Row {
    int code;
    UsbError error;
  };
  const Row rows[] = {
      {LIBUSB_ERROR_NO_DEVICE, UsbError::no_device},
      {LIBUSB_ERROR_TIMEOUT, UsbError::timeout},
      {LIBUSB_ERROR_PIPE, UsbError::pipe},
      {LIBUSB_ERROR_IO, UsbError::io},
      {LIBUSB_ERROR_ACCESS, UsbError::access},
      {LIBUSB_ERROR_BUSY, UsbError::busy},
      {LIBUSB_ERROR_OVERFLOW, UsbError::overflow},
      {LIBUSB_ERROR_INVALID_PARAM, UsbError::other},
      {LIBUSB_ERROR_NOT_FOUND, UsbError::other},
      {LIBUSB_ERROR_INTERRUPTED, UsbError::other},
      {LIBUSB_ERROR_NO_MEM, UsbError::other},
      {LIBUSB_ERROR_NOT_SUPPORTED, UsbError::other},
      {LIBUSB_ERROR_OTHER, UsbError::other},
      {0, UsbError::other},
      {7, UsbError::other},
  };
  for (const auto& row : rows) {
    CAPTURE(row.code);
    CHECK(usb_error_from_libusb(row.code) == row.error);
  }
  // The numbers are libusb's ABI; pin a few so a mapping by value would be caught.
  CHECK(usb_error_from_libusb(-4) == UsbError::no_device);
  CHECK(usb_error_from_libusb(-7) == UsbError::timeout);
  CHECK(usb_error_from_libusb(-9) == UsbError::pipe);
}

UsbDeviceInfo radio(std::uint8_t bus, std::uint8_t address, std::uint16_t bcd,
                    std::string serial = {}) {
  UsbDeviceInfo d;
  d.vendor_id = kCrazyradioVendorId;
  d.product_id = kCrazyradioProductId;
  d.bcd_device = bcd;
  d.serial = std::move(serial);
  d.bus = bus;
  d.address = address;
  return d;
}

TEST_CASE("diff_usb_device_lists: removals first, then arrivals; serial not compared") {
  const auto a = radio(1, 4, 0x9955, "A");
  const auto b = radio(1, 5, 0x0504, "B");
  const auto b_moved = radio(1, 9, 0x0504, "B");  // replugged: new address
  using K = UsbHotplugEvent::Kind;

  CHECK(diff_usb_device_lists({}, {}).empty());
  CHECK(diff_usb_device_lists({a, b}, {b, a}).empty());
  // The serial could not be read once: still the same device.
  CHECK(diff_usb_device_lists({radio(1, 4, 0x9955)}, {a}).empty());

  auto e = diff_usb_device_lists({}, {a});
  REQUIRE(e.size() == 1);
  CHECK(e[0].kind == K::arrived);
  CHECK(e[0].device == a);

  e = diff_usb_device_lists({a, b}, {a});
  REQUIRE(e.size() == 1);
  CHECK(e[0].kind == K::left);
  CHECK(e[0].device == b);

  e = diff_usb_device_lists({a, b}, {a, b_moved});
  REQUIRE(e.size() == 2);
  CHECK(e[0].kind == K::left);
  CHECK(e[0].device == b);
  CHECK(e[1].kind == K::arrived);
  CHECK(e[1].device == b_moved);

  // A firmware update changes bcdDevice: a different device for the driver.
  e = diff_usb_device_lists({a}, {radio(1, 4, 0x9956, "A")});
  REQUIRE(e.size() == 2);
  CHECK(e[0].kind == K::left);
  CHECK(e[1].kind == K::arrived);
}

TEST_CASE("LibusbBackend on a machine without Crazyradios") {
  auto backend = LibusbBackend::create();
  REQUIRE_MESSAGE(backend.has_value(), to_string(backend.error()));
  auto& b = **backend;
  CHECK(b.list(kCrazyradioVendorId, kCrazyradioProductId).empty());
  CHECK(b.poll_hotplug().empty());
  CHECK(b.poll_hotplug().empty());

  // Nothing to open: by location, by serial; and a request naming neither is refused.
  auto r = b.open(radio(1, 4, 0x9955));
  REQUIRE_FALSE(r.has_value());
  CHECK(r.error() == UsbError::no_device);
  UsbDeviceInfo by_serial;
  by_serial.vendor_id = kCrazyradioVendorId;
  by_serial.product_id = kCrazyradioProductId;
  by_serial.serial = "E7E7E7E7E7";
  r = b.open(by_serial);
  REQUIRE_FALSE(r.has_value());
  CHECK(r.error() == UsbError::no_device);
  r = b.open(UsbDeviceInfo{});
  REQUIRE_FALSE(r.has_value());
  CHECK(r.error() == UsbError::other);
}

TEST_CASE("LibusbBackend: several backends (contexts) coexist and close cleanly") {
  auto first = LibusbBackend::create();
  auto second = LibusbBackend::create();
  REQUIRE(first.has_value());
  REQUIRE(second.has_value());
  CHECK((*first)->list(kCrazyradioVendorId, kCrazyradioProductId).empty());
  first = unexpected(UsbError::other);  // destroys the first backend
  CHECK((*second)->poll_hotplug().empty());
}

}  // namespace
}  // namespace flockd::crtp
