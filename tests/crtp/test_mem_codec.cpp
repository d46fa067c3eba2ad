// The memory subsystem's packets (port 4), byte for byte as crtp_mem.c reads and writes
// them: the expected bytes are written out by hand from memSettingsProcess,
// createInfoResponse, memReadProcess and memWriteProcess (headers 0x40, 0x41, 0x42: port 4,
// channels 0 to 2; integers little-endian).
#include <doctest/doctest.h>

#include <vector>

#include "crtp/mem_codec.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

SmallBytes<kMemMaxWrite> write_data(const Bytes& b) {
  return *SmallBytes<kMemMaxWrite>::from(b);
}

}  // namespace

TEST_CASE("memory encoders: exact bytes") {
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    Bytes wire;
  };
  MemInfo traj{MemType::trajectory, kTrajectoryMemorySize, {}};
  MemInfo one_wire{MemType::one_wire, 112, {1, 2, 3, 4, 5, 6, 7, 8}};
  MemInfo deck_ctrl{MemType::deckctrl, 256, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}, 12};
  MemReadReply read_ok{2, 0x100, kMemStatusOk, *SmallBytes<kMemMaxRead>::from(bytes({0xAA, 0xBB}))};
  const std::vector<Row> rows = {
      {"count request 4:0 [GET_NBR]", encode_mem_count_request(), bytes({0x40, 0x01})},
      {"count reply, 3 memories", encode_mem_count_reply(3), bytes({0x40, 0x01, 0x03})},
      {"info request, id 2", encode_mem_info_request(2), bytes({0x40, 0x02, 0x02})},
      {"info reply: the trajectory memory, 4096 bytes, no serial", encode_mem_info_reply({2, traj}),
       cat(bytes({0x40, 0x02, 0x02, 0x12, 0x00, 0x10, 0x00, 0x00}), Bytes(8, 0))},
      {"info reply: a one-wire memory with its serial", encode_mem_info_reply({4, one_wire}),
       bytes({0x40, 0x02, 0x04, 0x01, 0x70, 0x00, 0x00, 0x00, 1, 2, 3, 4, 5, 6, 7, 8})},
      {"info reply: a 12-byte serial (MEMORY_SERIAL_LENGTH from 2026)",
       encode_mem_info_reply({5, deck_ctrl}),
       bytes({0x40, 0x02, 0x05, 0x21, 0x00, 0x01, 0x00, 0x00, 1,  2,
              3,    4,    5,    6,    7,    8,    9,    10,   11, 12})},
      {"info reply: no such memory", encode_mem_info_reply({9, std::nullopt}),
       bytes({0x40, 0x02, 0x09})},
      {"read request: 24 bytes of memory 2 at 0x100", encode_mem_read_request({2, 0x100, 24}),
       bytes({0x41, 0x02, 0x00, 0x01, 0x00, 0x00, 0x18})},
      {"read reply with its data", encode_mem_read_reply(read_ok),
       bytes({0x41, 0x02, 0x00, 0x01, 0x00, 0x00, 0x00, 0xAA, 0xBB})},
      {"read reply: EIO, no data", encode_mem_read_reply({2, 0x100, kMemStatusIoError, {}}),
       bytes({0x41, 0x02, 0x00, 0x01, 0x00, 0x00, 0x05})},
      {"write request: 8 bytes at 0xFF8",
       encode_mem_write_request({2, 0xFF8, write_data(bytes({1, 2, 3, 4, 5, 6, 7, 8}))}),
       bytes({0x42, 0x02, 0xF8, 0x0F, 0x00, 0x00, 1, 2, 3, 4, 5, 6, 7, 8})},
      {"write request: 25 bytes, the most",
       encode_mem_write_request({2, 0, write_data(Bytes(25, 7))}),
       cat(bytes({0x42, 0x02, 0x00, 0x00, 0x00, 0x00}), Bytes(25, 7))},
      {"write reply: the first five bytes kept, the status", encode_mem_write_reply({2, 0xFF8, 0}),
       bytes({0x42, 0x02, 0xF8, 0x0F, 0x00, 0x00, 0x00})},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
  SUBCASE("what the firmware cannot take") {
    // A read of more than 24 bytes would run past the firmware's 30-byte reply.
    CHECK_FALSE(encode_mem_read_request({2, 0, 25}).has_value());
    CHECK_FALSE(encode_mem_read_request({2, 0, 0}).has_value());
    CHECK_FALSE(encode_mem_write_request({2, 0, {}}).has_value());
    CHECK_FALSE(
        encode_mem_read_reply({2, 0, kMemStatusIoError, *SmallBytes<kMemMaxRead>::from(bytes({1}))})
            .has_value());
  }
}

TEST_CASE("memory decoders: round trips, and what a malformed packet gets") {
  CHECK(decode_mem_count_request(encode_mem_count_request()).has_value());
  CHECK(decode_mem_count_reply(encode_mem_count_reply(7)).value() == 7);
  CHECK(decode_mem_info_request(encode_mem_info_request(5)).value() == 5);
  const MemInfoReply info{2, MemInfo{MemType::trajectory, 4096, {}}};
  CHECK(decode_mem_info_reply(encode_mem_info_reply(info)).value() == info);
  CHECK(decode_mem_info_reply(encode_mem_info_reply({9, std::nullopt})).value() ==
        MemInfoReply{9, std::nullopt});
  const MemReadRequest rq{3, 0xDEADBEEF, 20};
  CHECK(decode_mem_read_request(*encode_mem_read_request(rq)).value() == rq);
  const MemReadReply rr{3, 0xDEADBEEF, 0, *SmallBytes<kMemMaxRead>::from(Bytes(24, 0x5A))};
  CHECK(decode_mem_read_reply(*encode_mem_read_reply(rr)).value() == rr);
  const MemWriteRequest wq{3, 0x10, write_data(Bytes(25, 1))};
  CHECK(decode_mem_write_request(*encode_mem_write_request(wq)).value() == wq);
  const MemWriteReply wr{3, 0x10, kMemStatusIoError};
  CHECK(decode_mem_write_reply(encode_mem_write_reply(wr)).value() == wr);

  const MemInfoReply twelve{5,
                            MemInfo{MemType::deck, 64, {9, 8, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2}, 12}};
  CHECK(decode_mem_info_reply(encode_mem_info_reply(twelve)).value() == twelve);
  CHECK(decode_mem_info_reply(
            packet(cat(bytes({0x40, 0x02, 0x01, 0x12, 0x00, 0x10, 0x00, 0x00}), Bytes(10, 0))))
            ->info->serial_size == 10);
  CHECK_FALSE(decode_mem_info_reply(
      packet(cat(bytes({0x40, 0x02, 0x01, 0x12, 0x00, 0x10, 0x00, 0x00}), Bytes(13, 0)))));

  // A type this firmware list does not name is kept, and named "unknown".
  auto odd = decode_mem_info_reply(
      packet(cat(bytes({0x40, 0x02, 0x01, 0x7F, 0x20, 0x00, 0x00, 0x00}), Bytes(8, 0))));
  REQUIRE(odd.has_value());
  CHECK(static_cast<int>(odd->info->type) == 0x7F);
  CHECK(to_string(odd->info->type) == "unknown");
  CHECK(to_string(MemType::trajectory) == "trajectory");
  CHECK(to_string(MemType::deck) == "deck");
  CHECK(to_string(MemType::deckctrl) == "deckctrl");

  // Malformed: each names what it is.
  auto e = decode_mem_info_reply(packet(bytes({0x40, 0x02, 0x01, 0x12, 0x00})));
  REQUIRE_FALSE(e.has_value());
  CHECK(e.error().find("memory info reply") == 0);
  CHECK_FALSE(decode_mem_count_reply(packet(bytes({0x40, 0x02, 0x03}))).has_value());  // info
  CHECK_FALSE(decode_mem_count_reply(packet(bytes({0x40, 0x01, 0x03, 0x00}))).has_value());
  CHECK_FALSE(decode_mem_count_reply(packet(bytes({0x41, 0x01, 0x03}))).has_value());  // ch 1
  CHECK_FALSE(decode_mem_read_request(packet(bytes({0x41, 0x02, 0, 0, 0, 0}))).has_value());
  CHECK_FALSE(
      decode_mem_read_reply(packet(bytes({0x41, 0x02, 0, 0, 0, 0, 0x05, 0xAA}))).has_value());
  CHECK_FALSE(decode_mem_read_reply(packet(bytes({0x41, 0x02, 0, 0, 0, 0}))).has_value());
  CHECK_FALSE(decode_mem_write_request(packet(bytes({0x42, 0x02, 0, 0, 0, 0}))).has_value());
  CHECK_FALSE(decode_mem_write_reply(packet(bytes({0x42, 0x02, 0, 0, 0, 0}))).has_value());
  CHECK_FALSE(decode_mem_write_reply(packet(bytes({0x32, 0x02, 0, 0, 0, 0, 0}))).has_value());
}
