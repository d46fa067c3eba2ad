# CRTP: link URIs and the pure packet codecs (no I/O, no threads, no clock); the Crazyradio
# driver over the UsbDevice seam and its libusb backend; links and the radio scheduler. The
# mock Crazyradio and the simulated Crazyflies behind the same seam are the layer above
# (sim/, flockd_sim): nothing here knows them.

# Codecs and URIs.
set(crtp_codec_sources
  uri.cpp
  packet.cpp
  quaternion.cpp
  setpoint_codec.cpp
  high_level_codec.cpp
  supervisor_codec.cpp
  localization_codec.cpp
  param_log_codec.cpp
  platform_codec.cpp
  mem_codec.cpp)

# Crazyradio driver and the libusb backend.
set(crtp_driver_sources
  usb_device.cpp
  crazyradio.cpp
  libusb_backend.cpp
  udp_radio.cpp)  # udp:// links (CrazySim) as a virtual dongle

# Links, radio scheduler, capture.
set(crtp_link_sources
  link_health.cpp
  link.cpp
  radio_scheduler.cpp
  capture.cpp
  telemetry.cpp
  param_session.cpp
  trajectory_upload.cpp)

add_library(flockd_crtp STATIC
  ${crtp_codec_sources} ${crtp_driver_sources} ${crtp_link_sources})
target_link_libraries(flockd_crtp PUBLIC flockd_base Eigen3::Eigen PRIVATE PkgConfig::LIBUSB)
# The capture's JSON lines (crtp/capture.cpp only).
target_link_libraries(flockd_crtp PRIVATE nlohmann_json::nlohmann_json)
