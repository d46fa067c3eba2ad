// Trajectories on the air: the simulated Crazyflie's memory subsystem (port 4) takes an
// upload into its trajectory memory, and its high-level commander defines and plays it
// (port 8), as crtp_mem.c, mem.c and crtp_commander_high_level.c do (firmware 2026.08).
// What is checked is what the drone does: the planner's setpoint and the vehicle's truth.

#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "crtp/high_level_codec.hpp"
#include "crtp/mem_codec.hpp"
#include "sim_test_support.hpp"
#include "trajectory/compressed_format.hpp"
#include "trajectory/poly4d_format.hpp"

namespace {

using namespace flockd;
using namespace flockd::crtp;
using namespace flockd::sim;
using namespace flockd::sim::test;
using flockd::trajectory::Poly4dPiece;

constexpr std::uint8_t kTrajectoryMemId = 1;  // after the EEPROM (see memory_subsystem.hpp)
constexpr std::uint8_t kEnoexec = 8;

MemWriteReply write(World& w, std::uint32_t address, std::span<const std::uint8_t> data,
                    std::uint8_t id = kTrajectoryMemId) {
  const auto req = encode_mem_write_request({id, address, *SmallBytes<kMemMaxWrite>::from(data)});
  REQUIRE(req);
  return decode_mem_write_reply(w.request(*req, Port::mem, kMemWriteChannel)).value();
}

void upload(World& w, const std::vector<std::uint8_t>& bytes, std::uint32_t at) {
  for (std::size_t i = 0; i < bytes.size(); i += kMemMaxWrite) {
    const auto n = std::min(kMemMaxWrite, bytes.size() - i);
    const auto r = write(w, at + static_cast<std::uint32_t>(i), std::span(bytes).subspan(i, n));
    REQUIRE(r.status == kMemStatusOk);
  }
}

std::uint8_t hl(World& w, const Result<CrtpPacket>& p) {
  REQUIRE(p);
  return decode_hl_reply(w.request(*p, Port::setpoint_hl, kHighLevelChannel)).value().result;
}

std::uint8_t hl(World& w, const CrtpPacket& p) {
  return hl(w, Result<CrtpPacket>(p));
}

// From the hover at (0, 0, 1): x = t over 2 s, then x = 2 + 0.5 t over 2 s; z = 1.
std::vector<Poly4dPiece> along_x() {
  Poly4dPiece a;
  a.coeffs[0][1] = 1.0f;
  a.coeffs[2][0] = 1.0f;
  a.duration = 2.0f;
  Poly4dPiece b;
  b.coeffs[0][0] = 2.0f;
  b.coeffs[0][1] = 0.5f;
  b.coeffs[2][0] = 1.0f;
  b.duration = 2.0f;
  return {a, b};
}

HlStartTrajectory start_of(std::uint8_t id) {
  HlStartTrajectory s;
  s.trajectory_id = id;
  return s;
}

}  // namespace

TEST_SUITE("simulated crazyflie: trajectory memory and playback") {
  TEST_CASE("four memories in registration order: the trajectory memory is id 1") {
    World w;
    CHECK(decode_mem_count_reply(w.request(encode_mem_count_request(), Port::mem, kMemInfoChannel))
              .value() == 4);
    const std::vector<std::pair<MemType, std::uint32_t>> want{{MemType::eeprom, 0x1FFF},
                                                              {MemType::trajectory, 4096},
                                                              {MemType::tester, 0x1000},
                                                              {MemType::deck, 0x50000000u}};
    for (std::uint8_t id = 0; id < 4; ++id) {
      CAPTURE(int(id));
      const auto r =
          decode_mem_info_reply(w.request(encode_mem_info_request(id), Port::mem, kMemInfoChannel))
              .value();
      REQUIRE(r.info);
      CHECK(r.id == id);
      CHECK(r.info->type == want[id].first);
      CHECK(r.info->size == want[id].second);
      CHECK(r.info->serial_size == 8);
    }
  }

  TEST_CASE("writes land in the trajectory memory and read back; past its end, refused whole") {
    World w;
    const Bytes data = bytes({1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11, 12, 13,
                              14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25});
    CHECK(write(w, 4071, data).status == kMemStatusOk);  // ends exactly at 4096
    const auto past = write(w, 4072, data);
    CHECK(past.status == kMemStatusIoError);
    CHECK(past.address == 4072);
    const auto mem = w.cf.trajectory_memory();
    CHECK(mem[4071] == 1);
    CHECK(mem[4095] == 25);
    const auto rd =
        decode_mem_read_reply(w.request(*encode_mem_read_request({kTrajectoryMemId, 4072, 24}),
                                        Port::mem, kMemReadChannel))
            .value();
    REQUIRE(rd.status == kMemStatusOk);
    CHECK(to_bytes(rd.data.span()) == Bytes(data.begin() + 1, data.end()));
    const auto rd_past =
        decode_mem_read_reply(w.request(*encode_mem_read_request({kTrajectoryMemId, 4073, 24}),
                                        Port::mem, kMemReadChannel))
            .value();
    CHECK(rd_past.status == kMemStatusIoError);
    CHECK(w.cf.snapshot().counters.trajectory_writes == 1);
    // The EEPROM is not modelled: EIO (see memory_subsystem.hpp).
    CHECK(write(w, 0, std::span(data).first(4), 0).status == kMemStatusIoError);
  }

  TEST_CASE("a memory id at or above the count fails the firmware's ASSERT: it resets") {
    World w;
    REQUIRE(w.cf.snapshot().boots == 1);
    w.link.send(encode_mem_info_request(4));
    w.fly_for(100ms);
    auto s = w.cf.snapshot();
    CHECK(s.halted);
    CHECK(s.counters.firmware_resets == 1);
    w.fly_for(2s);
    CHECK(w.cf.snapshot().boots == 2);
  }

  TEST_CASE("a poly4d trajectory uploaded, defined and started: the drone flies it") {
    World w;
    w.take_off(1.0f);
    const auto bytes = trajectory::encode_poly4d(along_x());
    upload(w, bytes, 264);
    CHECK(w.cf.trajectory_memory()[264 + 4 + 3] == 0x3F);  // 1.0f, x p[1]: 0x3F800000
    CHECK(hl(w, encode_hl_define_trajectory({3, TrajectoryType::poly4d, 264, 2})) == 0);
    CHECK(hl(w, encode_hl_start_trajectory(start_of(3))) == 0);
    const Nanos t0 = w.clock.now();
    auto s = w.cf.snapshot();
    CHECK(s.high_level == HighLevelState::flying);
    CHECK(s.high_level_plan == PlanType::poly4d);
    // The planner's setpoint, 1 s and 3 s in (the start is when the command was handled,
    // a few ms before t0).
    const HighLevelEval at1 = w.cf.high_level_eval(t0 + 1s);
    CHECK(at1.pos.x() == doctest::Approx(1.0).epsilon(0.02));
    CHECK(at1.vel.x() == doctest::Approx(1.0).epsilon(1e-4));
    const HighLevelEval at3 = w.cf.high_level_eval(t0 + 3s);
    CHECK(at3.pos.x() == doctest::Approx(2.5).epsilon(0.01));
    CHECK(at3.vel.x() == doctest::Approx(0.5).epsilon(1e-4));
    w.fly_for(6s);
    s = w.cf.snapshot();
    CHECK(std::abs(s.vehicle.position.x() - 3.0) < 0.05);  // the drone, not the plan
    CHECK(std::abs(s.vehicle.position.z() - 1.0) < 0.05);
    CHECK(s.high_level == HighLevelState::flying);  // holding the end
  }

  TEST_CASE("relative: the same pieces shifted to start where the drone hovers") {
    World w;
    w.take_off(1.0f);
    // Away from the origin first.
    CHECK(hl(w, encode_hl_go_to({kAllGroups, false, false, 0.5f, -0.5f, 1.2f, 0.0f, 2.0f})) == 0);
    w.fly_for(3s);
    upload(w, trajectory::encode_poly4d(along_x()), 0);
    CHECK(hl(w, encode_hl_define_trajectory({0, TrajectoryType::poly4d, 0, 2})) == 0);
    auto st = start_of(0);
    st.relative_position = true;
    CHECK(hl(w, encode_hl_start_trajectory(st)) == 0);
    const Nanos t0 = w.clock.now();
    const HighLevelEval at3 = w.cf.high_level_eval(t0 + 3s);
    CHECK(at3.pos.x() == doctest::Approx(3.0).epsilon(0.01));  // 0.5 + 2.5
    CHECK(at3.pos.y() == doctest::Approx(-0.5).epsilon(0.01));
    CHECK(at3.pos.z() == doctest::Approx(1.2).epsilon(0.01));  // 1 + the 0.2 it started above
  }

  TEST_CASE("compressed: played forward at timescale 1 only; ENOEXEC otherwise") {
    World w;
    w.take_off(1.0f);
    trajectory::CompressedTrajectory t;
    t.start = {0, 0, 1000, 0};
    trajectory::CompressedPiece a;
    a.duration_ms = 2000;
    a.axes[1] = {trajectory::CompressedCurve::cubic, {0, 1000, 1000}};  // y: 0 -> 1 m
    t.pieces = {a};
    upload(w, *trajectory::encode_compressed(t), 1000);
    CHECK(hl(w, encode_hl_define_trajectory({1, TrajectoryType::poly4d_compressed, 1000, 0})) == 0);
    auto st = start_of(1);
    st.timescale = 2.0f;
    CHECK(hl(w, encode_hl_start_trajectory(st)) == kEnoexec);
    st.timescale = 1.0f;
    st.reversed = true;
    CHECK(hl(w, encode_hl_start_trajectory(st)) == kEnoexec);
    CHECK(w.cf.snapshot().high_level_plan == PlanType::move);  // still the takeoff's hover
    CHECK(hl(w, encode_hl_start_trajectory(start_of(1))) == 0);
    CHECK(w.cf.snapshot().high_level_plan == PlanType::compressed);
    w.fly_for(4s);
    const auto s = w.cf.snapshot();
    CHECK(std::abs(s.vehicle.position.y() - 1.0) < 0.05);
    CHECK(std::abs(s.vehicle.position.z() - 1.0) < 0.05);
  }

  TEST_CASE("an id never defined plays nothing; an id past the table is refused") {
    World w;
    w.take_off(1.0f);
    CHECK(hl(w, encode_hl_start_trajectory(start_of(4))) == 0);
    CHECK(w.cf.snapshot().high_level_plan == PlanType::move);
    CHECK(hl(w, encode_hl_define_trajectory({10, TrajectoryType::poly4d, 0, 1})) == kEnoexec);
  }

  TEST_CASE("pieces past the memory disable the planner; an unaligned offset resets the drone") {
    SUBCASE("past the memory") {
      World w;
      w.take_off(1.0f);
      CHECK(hl(w, encode_hl_define_trajectory({2, TrajectoryType::poly4d, 4096 - 132, 2})) == 0);
      CHECK(hl(w, encode_hl_start_trajectory(start_of(2))) == 0);
      w.fly_for(2100ms);  // into the piece that is not there
      CHECK(w.cf.snapshot().high_level == HighLevelState::disabled);
    }
    SUBCASE("unaligned") {
      World w;
      w.take_off(1.0f);
      CHECK(hl(w, encode_hl_define_trajectory({2, TrajectoryType::poly4d, 2, 1})) == 0);
      w.link.send(encode_hl_start_trajectory(start_of(2)).value());
      w.fly_for(100ms);
      const auto s = w.cf.snapshot();
      CHECK(s.counters.firmware_resets == 1);
      CHECK(s.halted);
      CHECK(s.vehicle.motors_on == false);
    }
  }

  TEST_CASE("the firmware reads the pieces live: a rewrite during playback changes the flight") {
    World w;
    w.take_off(1.0f);
    upload(w, trajectory::encode_poly4d(along_x()), 0);
    CHECK(hl(w, encode_hl_define_trajectory({0, TrajectoryType::poly4d, 0, 2})) == 0);
    CHECK(hl(w, encode_hl_start_trajectory(start_of(0))) == 0);
    const Nanos t0 = w.clock.now();
    // Piece 1's constant x term (offset 132) rewritten from 2 to 5 m while piece 0 plays.
    const auto five = trajectory::encode_poly4d(std::vector<Poly4dPiece>{[] {
      Poly4dPiece p;
      p.coeffs[0][0] = 5.0f;
      return p;
    }()});
    upload(w, std::vector<std::uint8_t>(five.begin(), five.begin() + 4), 132);
    CHECK(w.cf.high_level_eval(t0 + 3s).pos.x() == doctest::Approx(5.5).epsilon(0.01));
  }
}
