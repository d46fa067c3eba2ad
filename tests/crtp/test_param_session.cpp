// ParamSession's value rules: a setting as a value of its TOC type, and how values print
// in reasons. (The session on the air is flown by tests/daemon/test_station.cpp.)
#include <doctest/doctest.h>

#include <array>
#include <cstdint>
#include <limits>

#include "crtp/param_session.hpp"

using namespace flockd::crtp;

TEST_CASE("to_param_value: whole numbers in range for integers, float32 rounded") {
  CHECK(to_param_value(ParamType::uint8, 2).value() == ParamValue{std::uint8_t{2}});
  CHECK(to_param_value(ParamType::uint8, 255).value() == ParamValue{std::uint8_t{255}});
  CHECK(to_param_value(ParamType::int8, -128).value() == ParamValue{std::int8_t{-128}});
  CHECK(to_param_value(ParamType::uint8, 1.5).error() ==
        "1.5 is not a whole number (the parameter is uint8)");
  CHECK(to_param_value(ParamType::uint8, 256).error() == "256 is out of range for uint8 [0, 255]");
  CHECK(to_param_value(ParamType::uint8, -1).error() == "-1 is out of range for uint8 [0, 255]");
  CHECK(to_param_value(ParamType::int16, 32768).error() ==
        "32768 is out of range for int16 [-32768, 32767]");
  CHECK(to_param_value(ParamType::uint32, 4294967295.0).value() ==
        ParamValue{std::uint32_t{4294967295u}});
  // 2^64 is what uint64's maximum rounds to as a double: it does not fit.
  CHECK_FALSE(to_param_value(ParamType::uint64, 18446744073709551616.0).has_value());
  CHECK_FALSE(to_param_value(ParamType::int64, 9223372036854775808.0).has_value());
  CHECK(to_param_value(ParamType::int64, -9223372036854775808.0).value() ==
        ParamValue{std::numeric_limits<std::int64_t>::min()});
  // 0.001 goes as the nearest float, 0x3A83126F.
  CHECK(to_param_value(ParamType::float32, 0.001).value() == ParamValue{0.001f});
  CHECK(encode_param_value(to_param_value(ParamType::float32, 0.001).value()) ==
        *SmallBytes<8>::from(std::array<std::uint8_t, 4>{0x6F, 0x12, 0x83, 0x3A}));
  CHECK(to_param_value(ParamType::float32, 1e39).error() == "1e+39 is out of range for float32");
  CHECK(to_param_value(ParamType::float64, 0.001).value() == ParamValue{0.001});
  CHECK(to_param_value(ParamType::fp16, 1).error() ==
        "an fp16 parameter: flockd does not write fp16");
}

TEST_CASE("format_param_value: integers as integers, floats with the digits that read back") {
  CHECK(format_param_value(std::uint8_t{7}) == "7");
  CHECK(format_param_value(std::int16_t{-3}) == "-3");
  CHECK(format_param_value(0.001f) == "0.001");
  CHECK(format_param_value(0.45f) == "0.45");
  CHECK(format_param_value(0.1) == "0.1");
  CHECK(to_double(ParamValue{0.45f}) == 0.44999998807907104);
}

TEST_CASE("ParamSessionConfig: names are group.name, once each") {
  ParamSessionConfig c;
  CHECK(validate(c).empty());
  c.settings = {{"stabilizer.controller", 2}, {"ctrlMel.mass", 0.03}};
  CHECK(validate(c).empty());
  c.settings.push_back({"stabilizer.controller", 1});
  CHECK(validate(c) == "parameter stabilizer.controller is listed twice");
  c.settings = {{"controller", 2}};
  CHECK(validate(c) == "parameter \"controller\" is not group.name");
}
