#include "crtp/usb_device.hpp"

namespace flockd::crtp {

std::string_view to_string(UsbError e) {
  switch (e) {
    case UsbError::no_device:
      return "no_device";
    case UsbError::timeout:
      return "timeout";
    case UsbError::pipe:
      return "pipe";
    case UsbError::io:
      return "io";
    case UsbError::access:
      return "access";
    case UsbError::busy:
      return "busy";
    case UsbError::overflow:
      return "overflow";
    case UsbError::other:
      return "other";
  }
  return "?";
}

std::string_view to_string(UsbHotplugEvent::Kind k) {
  switch (k) {
    case UsbHotplugEvent::Kind::arrived:
      return "arrived";
    case UsbHotplugEvent::Kind::left:
      return "left";
  }
  return "?";
}

}  // namespace flockd::crtp
