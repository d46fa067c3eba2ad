cmake_minimum_required(VERSION 3.25)
project(flockd VERSION 0.1.0 DESCRIPTION "Crazyflie swarm ground-station daemon" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# -O2 for Release: GCC 12's -O3 raises false -Wrestrict/-Wstringop-overflow warnings inside
# libstdc++ (GCC bugs 105329, 106199), which -Werror would turn into failures.
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "" FORCE)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(FLOCKD_WERROR "Treat compiler warnings as errors" ON)
option(FLOCKD_SANITIZE "Build everything with AddressSanitizer and UBSan" OFF)
option(FLOCKD_FUZZ "Build the libFuzzer harnesses (needs clang)" OFF)
option(FLOCKD_BENCH "Build the Google Benchmark executables" ON)

add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align
                    -Wimplicit-fallthrough)
if(FLOCKD_WERROR)
  add_compile_options(-Werror)
endif()
if(FLOCKD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    # UBSan is kept out of Eigen's internals only (the file says why).
    add_compile_options(
      -fsanitize-ignorelist=${PROJECT_SOURCE_DIR}/tests/sanitizer-ignorelist.txt)
  endif()
endif()
if(FLOCKD_FUZZ)
  # Coverage hooks everywhere, so the fuzz harnesses link the same libraries as the tests
  # instead of instrumented copies (half the sanitizer build's time).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(doctest REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
if(FLOCKD_BENCH)
  find_package(benchmark REQUIRED)
endif()

# One library per layer; arrows point down only (docs/architecture.md).
add_subdirectory(base)
add_subdirectory(formation)
add_subdirectory(crtp)
add_subdirectory(trajectory)
add_subdirectory(mocap)
add_subdirectory(sim)
# The firmware's controllers (docs/controllers.md); not flown by the simulator yet.
add_subdirectory(sim/controller)
add_subdirectory(config)
add_subdirectory(web)
add_subdirectory(daemon)
add_subdirectory(systemd)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
