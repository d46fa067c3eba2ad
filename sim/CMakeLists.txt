# The simulator: mock Crazyradios on a simulated air, and simulated Crazyflies whose radio
# chip and firmware modules answer the station as a real drone does (docs/mock-radio.md).
# Above crtp: it speaks the codecs and packet types, and plugs into the UsbDevice seam.
add_library(flockd_sim STATIC
  # the air, and the dongle on it
  radio_medium.cpp
  mock_crazyradio.cpp
  # the Crazyflie, one pair per firmware module (each names the sources it models) ...
  radio_chip.cpp
  crtp_services.cpp
  commander.cpp
  high_level_commander.cpp
  onboard_trajectory.cpp
  memory_subsystem.cpp
  supervisor.cpp
  estimator.cpp
  kalman_core.cpp
  power.cpp
  # ... the flight: a rigid body flown by the firmware's controllers (controller/) ...
  dynamics.cpp
  # ... or the real firmware in a process, flown on the same airframe (simulation.firmware:
  # sitl; the firmware is GPL-3.0 and never linked, see docs/mock-radio.md) ...
  sitl_codec.cpp
  sitl_process.cpp
  sitl_firmware.cpp
  # ... and their composition
  simulated_crazyflie.cpp
  # the mock mocap: the drones' truth over the plain pose input
  mock_mocap.cpp)
find_package(Threads REQUIRED)
target_link_libraries(flockd_sim PUBLIC flockd_sim_controller flockd_crtp flockd_mocap_codec
                                        flockd_base Eigen3::Eigen Threads::Threads)

