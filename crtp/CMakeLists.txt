# CRTP: link URIs and the pure packet codecs (no I/O, no threads, no clock).
add_library(flockd_crtp STATIC
  uri.cpp
  packet.cpp
  quaternion.cpp
  setpoint_codec.cpp
  high_level_codec.cpp
  supervisor_codec.cpp
  localization_codec.cpp
  param_log_codec.cpp
  platform_codec.cpp)
target_link_libraries(flockd_crtp PUBLIC flockd_base)
