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

# A copy of <lib> compiled with libFuzzer coverage (the regular target is not instrumented
# unless FLOCKD_SANITIZE is on, and even then lacks the coverage hooks).
function(flockd_fuzz_library lib)
  get_target_property(sources ${lib} SOURCES)
  get_target_property(source_dir ${lib} SOURCE_DIR)
  get_target_property(deps ${lib} LINK_LIBRARIES)
  set(absolute)
  foreach(src IN LISTS sources)
    if(IS_ABSOLUTE "${src}")
      list(APPEND absolute "${src}")
    else()
      list(APPEND absolute "${source_dir}/${src}")
    endif()
  endforeach()
  add_library(${lib}_fuzz STATIC ${absolute})
  target_compile_options(${lib}_fuzz PRIVATE
    -fsanitize=fuzzer-no-link,${FLOCKD_FUZZ_SANITIZERS} -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  if(deps)
    target_link_libraries(${lib}_fuzz PUBLIC ${deps})
  endif()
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
