# Hardware-in-the-loop tests (docs/testing.md): the real flockd and flockctl on the mock
# radio, in real time, driven through the control socket. Python 3, standard library only;
# one ctest test per test class, labelled `hil`, so `ctest -L hil` (or `-R hil`) runs them
# alone and `ctest -j2` runs them side by side. Each test uses its own temp dir and socket.
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(WARNING "python3 not found: the HIL tests (tests/hil) are not added "
                  "(scripts/install-deps installs it)")
  return()
endif()

# Sanitized builds run ~3x slower: hil.py stretches its timing thresholds. FLOCKD_HIL_SLOW
# in the environment of ctest overrides this default.
if(FLOCKD_SANITIZE)
  set(_hil_slow 1)
else()
  set(_hil_slow 0)
endif()
# The SITL flights run once, in the unsanitized build (the firmware is the same process
# either way; flockd's own code runs under the sanitizers in every other test).
if(FLOCKD_SANITIZE)
  set(_sitl_cf2 "")
  set(_sitl_skip "sanitized build: the SITL flights run in the g++ build (scripts/check)")
else()
  set(_sitl_cf2 "${FLOCKD_SITL_CF2}")
  set(_sitl_skip "")
endif()

# Triples: ctest name (hil_<name>), script, test class.
set(_hil_tests
    full_flight    test_full_flight.py   FullFlightTest
    drone_dead     test_drone_dead.py    DroneDeadTest
    dongle_unplug  test_dongle_unplug.py DongleUnplugTest
    sigterm_flying test_signals.py       SigtermWhileFlyingTest
    prompt_exit    test_signals.py       PromptExitTest
    socket_abuse   test_socket_abuse.py  SocketAbuseTest
    bad_configs    test_bad_configs.py   BadConfigTest
    scripted_run   test_scripted_run.py  ScriptedRunTest
    events         test_events.py        DocumentedEventsTest
    three_dongles  test_three_dongles.py ThreeDonglesTest
    arena_small    test_arena.py         ArenaTooSmallTest
    arena_pillar   test_arena.py         ArenaPillarTest
    firmware_params test_firmware_params.py FirmwareParamsTest
    mocap_flight   test_mocap.py         MocapFlightTest
    mocap_down     test_mocap.py         MocapDownTest
    mocap_untracked test_mocap.py        UntrackedTakeoffTest
    mocap_flood    test_mocap.py         MalformedFloodTest
    battery_sag    test_battery.py       BatterySagTest
    battery_status test_battery.py       BatteryStatusTest
    preflight      test_preflight.py     PreflightTest
    preflight_dongles test_preflight.py  PreflightThreeDonglesTest
    scan           test_scan.py          ScanTest
    scan_offline   test_scan.py          FlockdScanTest
    sitl_demo      test_sitl.py          SitlDemoTest
    sitl_controllers test_sitl.py        SitlControllersTest
    sitl_udp       test_sitl.py          SitlUdpTest
    sitl_mocap     test_sitl.py          SitlMocapTest
    web_live       test_web.py           WebLiveTest
    web_replay     test_web.py           WebReplayTest
    web_fifty      test_web.py           WebFiftyDronesTest
    web_abuse      test_web_abuse.py     WebAbuseTest)

set(_n 0)
list(LENGTH _hil_tests _count)
while(_n LESS _count)
  list(SUBLIST _hil_tests ${_n} 3 _t)
  list(GET _t 0 _name)
  list(GET _t 1 _script)
  list(GET _t 2 _class)
  math(EXPR _n "${_n} + 3")
  add_test(NAME hil_${_name}
           COMMAND ${CMAKE_COMMAND} -E env
                   FLOCKD_EXE=$<TARGET_FILE:flockd>
                   FLOCKCTL_EXE=$<TARGET_FILE:flockctl>
                   FLOCKD_SITL_TOOL=$<TARGET_FILE:flockd-sitl>
                   FLOCKD_HIL_SLOW_DEFAULT=${_hil_slow}
                   FLOCKD_SITL_CF2=${_sitl_cf2} "FLOCKD_SITL_SKIP=${_sitl_skip}"
                   FLOCKD_VIEW_EXE=$<TARGET_FILE:flockd-view>
                   # what a test keeps for people to look at (the live view's screenshot)
                   FLOCKD_TEST_ARTIFACTS=${CMAKE_CURRENT_BINARY_DIR}/artifacts
                   PYTHONDONTWRITEBYTECODE=1  # no __pycache__ in the source tree
                   ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/${_script} ${_class}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(hil_${_name} PROPERTIES LABELS hil TIMEOUT 120)
endwhile()

# The SITL tier: three cf2 processes take more than a core; alone on the machine (ctest
# runs nothing beside a test that takes every processor), their real-time flights are not
# starved by the other tests.
set_tests_properties(hil_sitl_demo hil_sitl_controllers hil_sitl_udp hil_sitl_mocap PROPERTIES
                     LABELS "hil;sitl" PROCESSORS 2 TIMEOUT 400)

# The live view's abuse test holds the daemon's tick to the 0.5 s floor while 50 clients and
# malformed traffic hit the server: alone on the machine, so what it measures is the server
# (beside the sanitized test_daemon the VM starves the whole process for 0.7 s).
set_tests_properties(hil_web_abuse PROPERTIES PROCESSORS 2)
