#include "config/flight_config.hpp"

namespace flockd::config {

std::string_view to_string(SetpointKind k) {
  switch (k) {
    case SetpointKind::full_state:
      return "full_state";
    case SetpointKind::position:
      return "position";
  }
  return "?";
}

std::string_view to_string(RadioDriver d) {
  switch (d) {
    case RadioDriver::crazyradio:
      return "crazyradio";
    case RadioDriver::mock:
      return "mock";
  }
  return "?";
}

std::string_view to_string(LostPolicy p) {
  switch (p) {
    case LostPolicy::land:
      return "land";
    case LostPolicy::stop:
      return "stop";
  }
  return "?";
}

}  // namespace flockd::config
