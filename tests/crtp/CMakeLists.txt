set(crtp_test_sources
  test_uri.cpp
  test_packet.cpp
  test_setpoint_codec.cpp
  test_high_level_codec.cpp
  test_supervisor_codec.cpp
  test_localization_codec.cpp
  test_param_log_codec.cpp
  test_platform_codec.cpp
  test_mem_codec.cpp
  test_decoder_robustness.cpp)
set(crtp_test_libs flockd_crtp)
# The allocation counter lives in tests/support (shared); use it when it is there.
if(TARGET flockd_alloc_counter)
  list(APPEND crtp_test_sources test_no_allocation.cpp)
  list(APPEND crtp_test_libs flockd_alloc_counter)
endif()

flockd_unit_test(test_crtp SOURCES ${crtp_test_sources} LIBS ${crtp_test_libs})

# Crazyradio driver and libusb backend tests.
set(radio_test_sources
  test_crazyradio.cpp
  test_libusb_backend.cpp
  test_libusb_umockdev.cpp
  test_udp_radio.cpp)
# Links, scheduler and capture tests (on the mock radio, simulated clock: they fly the
# simulated swarm of the layer above, so they link flockd_sim too).
set(link_test_sources
  test_link.cpp
  test_radio_scheduler.cpp
  test_capture.cpp
  test_swarm_end_to_end.cpp
  test_telemetry.cpp
  test_trajectory_upload.cpp
  test_param_session.cpp)

if(radio_test_sources)
  flockd_unit_test(test_radio SOURCES ${radio_test_sources} LIBS flockd_crtp)
endif()
if(link_test_sources)
  flockd_unit_test(test_link SOURCES ${link_test_sources} LIBS flockd_crtp flockd_sim
                   flockd_trajectory)
endif()
