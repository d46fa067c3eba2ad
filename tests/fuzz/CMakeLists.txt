# libFuzzer harnesses, built only with -DFLOCKD_FUZZ=ON and clang. Each harness is a ctest
# that fuzzes for 20 s, starting from a copy of its committed seed corpus
# (tests/fuzz/corpus/<harness>/) in the build tree, so runs never modify the sources.
#
# To add a harness:
#   flockd_fuzz_library(<lib>)   # once per library: <lib>_fuzz, built with coverage
#   flockd_fuzz_target(<name> SOURCES <name>.cpp LIBS <lib>_fuzz)
# and commit a few seed inputs under corpus/<name>/.

if(NOT FLOCKD_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "FLOCKD_FUZZ needs clang for libFuzzer (-DCMAKE_CXX_COMPILER=clang++)")
endif()

set(FLOCKD_FUZZ_SANITIZERS address,undefined)
set(FLOCKD_FUZZ_TIME_S 20)

# With FLOCKD_FUZZ the whole tree is compiled with libFuzzer's coverage hooks (root
# CMakeLists.txt), so a harness links the regular library; <lib>_fuzz names it.
function(flockd_fuzz_library lib)
  add_library(${lib}_fuzz ALIAS ${lib})
endfunction()

# flockd_fuzz_target(<name> SOURCES <files...> LIBS <targets...> [INCLUDES <dirs...>])
function(flockd_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;INCLUDES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE
    -fsanitize=fuzzer,${FLOCKD_FUZZ_SANITIZERS} -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,${FLOCKD_FUZZ_SANITIZERS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  if(ARG_INCLUDES)
    target_include_directories(${name} PRIVATE ${ARG_INCLUDES})
  endif()

  set(seeds "${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}")
  set(corpus "${CMAKE_CURRENT_BINARY_DIR}/corpus/${name}")
  # Refresh the build-tree corpus from the seeds before every run (a ctest fixture).
  add_test(NAME ${name}_seed_corpus
           COMMAND ${CMAKE_COMMAND} -E copy_directory "${seeds}" "${corpus}")
  set_tests_properties(${name}_seed_corpus PROPERTIES FIXTURES_SETUP ${name}_corpus)
  add_test(NAME ${name}
           COMMAND ${name} -max_total_time=${FLOCKD_FUZZ_TIME_S} -rss_limit_mb=2048 "${corpus}")
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED ${name}_corpus LABELS fuzz
                                          TIMEOUT 120)
endfunction()

flockd_fuzz_library(flockd_crtp)

flockd_fuzz_target(fuzz_crtp_decoders
  SOURCES fuzz_crtp_decoders.cpp
  LIBS flockd_crtp_fuzz
  INCLUDES ${PROJECT_SOURCE_DIR}/tests/crtp)  # all_decoders.hpp

flockd_fuzz_target(fuzz_uri
  SOURCES fuzz_uri.cpp
  LIBS flockd_crtp_fuzz)

flockd_fuzz_library(flockd_config)

flockd_fuzz_target(fuzz_config
  SOURCES fuzz_config.cpp
  LIBS flockd_config_fuzz)

flockd_fuzz_library(flockd_daemon)

# The control protocol: the socket's line parser and reply writer and Station::command on a
# simulated station (its flight: fuzz_control.yaml).
flockd_fuzz_target(fuzz_control
  SOURCES fuzz_control.cpp
  LIBS flockd_daemon_fuzz)
target_compile_definitions(fuzz_control PRIVATE
  FLOCKD_FUZZ_CONTROL_CONFIG="${CMAKE_CURRENT_SOURCE_DIR}/fuzz_control.yaml")

flockd_fuzz_library(flockd_mocap_codec)
# The plain pose input: any datagram decodes or is refused; what decodes encodes back.
flockd_fuzz_target(fuzz_mocap_plain
  SOURCES fuzz_mocap_plain.cpp
  LIBS flockd_mocap_codec_fuzz)
# NatNet: any datagram in any version decodes or is refused; a frame encodes back.
flockd_fuzz_target(fuzz_mocap_natnet
  SOURCES fuzz_mocap_natnet.cpp
  LIBS flockd_mocap_codec_fuzz)

flockd_fuzz_target(fuzz_mocap_qtm
  SOURCES fuzz_mocap_qtm.cpp
  LIBS flockd_mocap_codec_fuzz)

flockd_fuzz_library(flockd_trajectory)
flockd_fuzz_library(flockd_sim)
# The trajectory memory formats, and the simulated firmware playing any memory image.
flockd_fuzz_target(fuzz_trajectory
  SOURCES fuzz_trajectory.cpp
  LIBS flockd_trajectory_fuzz flockd_sim_fuzz)
