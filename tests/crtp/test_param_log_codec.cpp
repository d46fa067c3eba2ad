#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "crtp/param_log_codec.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

}  // namespace

TEST_CASE("TOC v2 requests and replies: exact bytes") {
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    Bytes wire;
  };
  const std::vector<Row> rows = {
      {"param get info", encode_toc_info_request(TocKind::param), bytes({0x20, 0x03})},
      {"log get info", encode_toc_info_request(TocKind::log), bytes({0x50, 0x03})},
      {"param get item 0x0102", encode_toc_item_request(TocKind::param, 0x0102),
       bytes({0x20, 0x02, 0x02, 0x01})},
      {"log get item 7", encode_toc_item_request(TocKind::log, 7), bytes({0x50, 0x02, 0x07, 0x00})},
      {"param info reply: count 0x1234, crc 0x12345678",
       encode_toc_info_reply(TocKind::param, {0x1234, 0x12345678, 0, 0}),
       bytes({0x20, 0x03, 0x34, 0x12, 0x78, 0x56, 0x34, 0x12})},
      {"log info reply: 16 vars, crc DEADBEEF, 16 blocks, 128 ops",
       encode_toc_info_reply(TocKind::log, {16, 0xDEADBEEF, 16, 128}),
       bytes({0x50, 0x03, 0x10, 0x00, 0xEF, 0xBE, 0xAD, 0xDE, 0x10, 0x80})},
      {"param item reply stabilizer.estimator u8",
       encode_toc_item_reply(TocKind::param, {5, 0x08, "stabilizer", "estimator"}),
       cat(bytes({0x20, 0x02, 0x05, 0x00, 0x08}), text("stabilizer", true),
           text("estimator", true))},
      {"log item reply pm.vbat float", encode_toc_item_reply(TocKind::log, {3, 7, "pm", "vbat"}),
       cat(bytes({0x50, 0x02, 0x03, 0x00, 0x07}), text("pm", true), text("vbat", true))},
      {"item past the end", encode_toc_item_end_reply(TocKind::param), bytes({0x20, 0x02})},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
}

TEST_CASE("TOC v2 decoders") {
  SUBCASE("requests") {
    CHECK(decode_toc_request(TocKind::log, packet(bytes({0x50, 0x03}))).value() ==
          TocRequest{TocCommand::get_info_v2, 0});
    CHECK(decode_toc_request(TocKind::param, packet(bytes({0x20, 0x02, 0x02, 0x01}))).value() ==
          TocRequest{TocCommand::get_item_v2, 0x0102});
    CHECK_FALSE(decode_toc_request(TocKind::param, packet(bytes({0x20, 0x01}))).has_value());
    CHECK_FALSE(decode_toc_request(TocKind::param, packet(bytes({0x20, 0x02, 0x02}))).has_value());
    CHECK_FALSE(decode_toc_request(TocKind::param, packet(bytes({0x20, 0x03, 0x00}))).has_value());
    CHECK_FALSE(decode_toc_request(TocKind::param, packet(bytes({0x50, 0x03}))).has_value());
    CHECK_FALSE(decode_toc_request(TocKind::log, packet(bytes({0x50}))).has_value());
  }
  SUBCASE("info replies") {
    auto p = decode_toc_info_reply(TocKind::param,
                                   packet(bytes({0x20, 0x03, 0x34, 0x12, 0x78, 0x56, 0x34, 0x12})));
    REQUIRE(p.has_value());
    CHECK(*p == TocInfo{0x1234, 0x12345678, 0, 0});
    auto l = decode_toc_info_reply(
        TocKind::log, packet(bytes({0x50, 0x03, 0x10, 0x00, 0xEF, 0xBE, 0xAD, 0xDE, 0x10, 0x80})));
    REQUIRE(l.has_value());
    CHECK(*l == TocInfo{16, 0xDEADBEEF, 16, 128});
    // A param-sized reply on the log port is short, and the reverse is long.
    CHECK_FALSE(decode_toc_info_reply(
                    TocKind::log, packet(bytes({0x50, 0x03, 0x34, 0x12, 0x78, 0x56, 0x34, 0x12})))
                    .has_value());
    CHECK_FALSE(decode_toc_info_reply(TocKind::param, packet(bytes({0x20, 0x03, 0x10, 0x00, 0xEF,
                                                                    0xBE, 0xAD, 0xDE, 0x10, 0x80})))
                    .has_value());
    CHECK_FALSE(decode_toc_info_reply(
                    TocKind::param, packet(bytes({0x20, 0x02, 0x34, 0x12, 0x78, 0x56, 0x34, 0x12})))
                    .has_value());
  }
  SUBCASE("item replies") {
    auto item = decode_toc_item_reply(
        TocKind::param, packet(cat(bytes({0x20, 0x02, 0x05, 0x00, 0x48}), text("stabilizer", true),
                                   text("estimator", true))));
    REQUIRE_MESSAGE(item.has_value(), item.error());
    REQUIRE(item->has_value());
    CHECK(**item == TocItem{5, 0x48, "stabilizer", "estimator"});
    auto info = param_type_info((*item)->type);
    REQUIRE(info.has_value());
    CHECK(*info == ParamTypeInfo{ParamType::uint8, false, false, true});

    auto end = decode_toc_item_reply(TocKind::log, packet(bytes({0x50, 0x02})));
    REQUIRE(end.has_value());
    CHECK_FALSE(end->has_value());
  }
  SUBCASE("malformed item replies") {
    struct Row {
      const char* legend;
      TocKind kind;
      Bytes wire;
      const char* message_part;
    };
    const std::vector<Row> rows = {
        {"name not terminated", TocKind::log,
         cat(bytes({0x50, 0x02, 0x03, 0x00, 0x07}), text("pm", true), text("vbat")),
         "not both NUL-terminated"},
        {"trailing garbage", TocKind::log,
         cat(bytes({0x50, 0x02, 0x03, 0x00, 0x07}), text("pm", true), text("vbat", true),
             bytes({0x41})),
         "1 bytes after the name terminator"},
        {"empty name", TocKind::log,
         cat(bytes({0x50, 0x02, 0x03, 0x00, 0x07}), text("pm", true), bytes({0x00})), "empty name"},
        {"unknown log type", TocKind::log,
         cat(bytes({0x50, 0x02, 0x03, 0x00, 0x09}), text("pm", true), text("vbat", true)),
         "unknown type code"},
        {"unknown param type 0x04", TocKind::param,
         cat(bytes({0x20, 0x02, 0x03, 0x00, 0x04}), text("pm", true), text("vbat", true)),
         "unknown type code"},
        {"param group bit", TocKind::param,
         cat(bytes({0x20, 0x02, 0x03, 0x00, 0x88}), text("pm", true), text("vbat", true)),
         "group bit"},
        {"too short", TocKind::param, bytes({0x20, 0x02, 0x03, 0x00}), "too short"},
        {"wrong command", TocKind::param, bytes({0x20, 0x03}), "expected 0x02"},
        {"empty", TocKind::param, bytes({0x20}), "empty"},
    };
    for (const auto& row : rows) {
      SUBCASE(row.legend) {
        auto d = decode_toc_item_reply(row.kind, packet(row.wire));
        REQUIRE_FALSE(d.has_value());
        INFO(d.error());
        CHECK(d.error().find(row.message_part) != std::string::npos);
      }
    }
  }
  SUBCASE("item reply encoder checks the fit and the names") {
    CHECK_FALSE(encode_toc_item_reply(TocKind::param,
                                      {1, 0x08, "a_very_long_group_name", "and_a_long_name"})
                    .has_value());
    CHECK_FALSE(encode_toc_item_reply(TocKind::param, {1, 0x08, "g", ""}).has_value());
    CHECK_FALSE(
        encode_toc_item_reply(TocKind::param, {1, 0x08, "g", std::string("a\0b", 3)}).has_value());
    CHECK_FALSE(encode_toc_item_reply(TocKind::log, {1, 0x00, "g", "n"}).has_value());
  }
}

TEST_CASE("parameter values") {
  SUBCASE("type info from the TOC type byte") {
    CHECK(param_type_info(0x06).value() == ParamTypeInfo{ParamType::float32, false, false, false});
    CHECK(param_type_info(0x79).value() == ParamTypeInfo{ParamType::uint16, true, true, true});
    CHECK_FALSE(param_type_info(0x0C).has_value());
  }
  SUBCASE("sizes") {
    CHECK(param_type_size(ParamType::int8) == 1);
    CHECK(param_type_size(ParamType::fp16) == 2);
    CHECK(param_type_size(ParamType::float32) == 4);
    CHECK(param_type_size(ParamType::uint64) == 8);
  }
  SUBCASE("encode and decode every type") {
    const std::vector<ParamValue> values = {
        std::uint8_t{200},
        std::uint16_t{0xBEEF},
        std::uint32_t{0xDEADBEEF},
        std::uint64_t{1} << 40,
        std::int8_t{-5},
        std::int16_t{-300},
        std::int32_t{-70000},
        std::int64_t{-(1LL << 40)},
        1.5f,
        -2.25,
    };
    for (const auto& v : values) {
      const auto b = encode_param_value(v);
      CHECK(b.size() == param_type_size(param_type_of(v)));
      auto d = decode_param_value(param_type_of(v), b.span());
      REQUIRE(d.has_value());
      CHECK(*d == v);
    }
    const auto u16 = encode_param_value(std::uint16_t{0xBEEF});
    CHECK(hex(Bytes(u16.span().begin(), u16.span().end())) == "EF BE");
    const auto f = encode_param_value(1.5f);
    CHECK(hex(Bytes(f.span().begin(), f.span().end())) == hex(f32_1_5));
  }
  SUBCASE("fp16 decodes to float") {
    auto d = decode_param_value(ParamType::fp16, bytes({0x00, 0x3C}));  // 0x3C00 = 1.0
    REQUIRE(d.has_value());
    CHECK(std::get<float>(*d) == 1.0f);
  }
  SUBCASE("wrong size") {
    CHECK_FALSE(decode_param_value(ParamType::uint32, bytes({1, 2, 3})).has_value());
  }
}

TEST_CASE("parameter access: exact bytes") {
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    Bytes wire;
  };
  const std::vector<Row> rows = {
      {"read id 5", encode_param_read_request(5), bytes({0x21, 0x05, 0x00})},
      {"read reply ok, u8 2", encode_param_read_reply({5, 0, *SmallBytes<8>::from(bytes({2}))}),
       bytes({0x21, 0x05, 0x00, 0x00, 0x02})},
      {"read reply ENOENT", encode_param_read_reply({5, 2, {}}), bytes({0x21, 0x05, 0x00, 0x02})},
      {"write u8 2 to id 5", encode_param_write(5, std::uint8_t{2}),
       bytes({0x22, 0x05, 0x00, 0x02})},
      {"write float 1.5 to id 0x100", encode_param_write(0x100, 1.5f),
       cat(bytes({0x22, 0x00, 0x01}), f32_1_5)},
      {"raw write of 2 bytes", encode_param_write_raw(7, bytes({0x00, 0x3C})),
       bytes({0x22, 0x07, 0x00, 0x00, 0x3C})},
      {"set stabilizer.estimator = 2 (u8) by name",
       encode_param_set_by_name("stabilizer", "estimator", std::uint8_t{2}),
       cat(bytes({0x23, 0x00}), text("stabilizer", true), text("estimator", true),
           bytes({0x08, 0x02}))},
      {"set by name reply ok", encode_param_set_by_name_reply({"stabilizer", "estimator", 0}),
       cat(bytes({0x23, 0x00}), text("stabilizer", true), text("estimator", true), bytes({0x00}))},
      {"value updated id 5 = 2", encode_param_value_updated({5, *SmallBytes<8>::from(bytes({2}))}),
       bytes({0x23, 0x01, 0x05, 0x00, 0x02})},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
}

TEST_CASE("parameter access decoders") {
  SUBCASE("read request") {
    CHECK(decode_param_read_request(packet(bytes({0x21, 0x05, 0x00}))).value() == 5);
    CHECK_FALSE(decode_param_read_request(packet(bytes({0x21, 0x05}))).has_value());
    CHECK_FALSE(decode_param_read_request(packet(bytes({0x21, 0x05, 0x00, 0x00}))).has_value());
  }
  SUBCASE("read reply") {
    auto ok = decode_param_read_reply(packet(cat(bytes({0x21, 0x05, 0x00, 0x00}), f32_1)));
    REQUIRE(ok.has_value());
    CHECK(ok->id == 5);
    CHECK(ok->status == 0);
    CHECK(hex(Bytes(ok->value.span().begin(), ok->value.span().end())) == hex(f32_1));
    auto missing = decode_param_read_reply(packet(bytes({0x21, 0x05, 0x00, 0x02})));
    REQUIRE(missing.has_value());
    CHECK(missing->status == 2);
    CHECK(missing->value.empty());
    CHECK_FALSE(decode_param_read_reply(packet(bytes({0x21, 0x05, 0x00}))).has_value());
    CHECK_FALSE(decode_param_read_reply(packet(bytes({0x21, 0x05, 0x00, 0x00, 1, 2, 3})))
                    .has_value());  // 3-byte value
    CHECK_FALSE(decode_param_read_reply(packet(bytes({0x21, 0x05, 0x00, 0x02, 0x01})))
                    .has_value());  // error status with a value
    CHECK_FALSE(decode_param_read_reply(packet(cat(bytes({0x21, 0x05, 0x00, 0x00}), Bytes(9, 0))))
                    .has_value());
  }
  SUBCASE("write") {
    auto w = decode_param_write(packet(cat(bytes({0x22, 0x00, 0x01}), f32_1_5)));
    REQUIRE(w.has_value());
    CHECK(w->id == 0x100);
    CHECK(decode_param_value(ParamType::float32, w->value.span()).value() == ParamValue(1.5f));
    CHECK_FALSE(decode_param_write(packet(bytes({0x22, 0x05, 0x00}))).has_value());
    CHECK_FALSE(decode_param_write(packet(bytes({0x22, 0x05, 0x00, 1, 2, 3}))).has_value());
    CHECK_FALSE(encode_param_write_raw(1, bytes({1, 2, 3})).has_value());
  }
  SUBCASE("set by name") {
    auto s = decode_param_set_by_name(packet(cat(bytes({0x23, 0x00}), text("stabilizer", true),
                                                 text("estimator", true), bytes({0x08, 0x02}))));
    REQUIRE_MESSAGE(s.has_value(), s.error());
    CHECK(s->group == "stabilizer");
    CHECK(s->name == "estimator");
    CHECK(s->type == ParamType::uint8);
    CHECK(s->value.size() == 1);
    CHECK(s->value[0] == 2);
    // Value size must match the type: u16 type with one byte.
    CHECK_FALSE(decode_param_set_by_name(packet(cat(bytes({0x23, 0x00}), text("g", true),
                                                    text("n", true), bytes({0x09, 0x02}))))
                    .has_value());
    CHECK_FALSE(
        decode_param_set_by_name(packet(cat(bytes({0x23, 0x00}), text("g", true), text("n", true))))
            .has_value());
    CHECK_FALSE(
        decode_param_set_by_name(packet(cat(bytes({0x23, 0x00}), text("g", true), text("n"))))
            .has_value());
    CHECK_FALSE(encode_param_set_by_name("", "n", std::uint8_t{1}).has_value());
    CHECK_FALSE(encode_param_set_by_name("a_rather_long_group", "and_long_name", 1.0).has_value());
  }
  SUBCASE("set by name reply") {
    auto r = decode_param_set_by_name_reply(packet(cat(
        bytes({0x23, 0x00}), text("stabilizer", true), text("estimator", true), bytes({0x16}))));
    REQUIRE(r.has_value());
    CHECK(*r == ParamSetByNameReply{"stabilizer", "estimator", 22});  // EINVAL
    CHECK_FALSE(decode_param_set_by_name_reply(
                    packet(cat(bytes({0x23, 0x00}), text("g", true), text("n", true))))
                    .has_value());
    CHECK_FALSE(decode_param_set_by_name_reply(packet(cat(bytes({0x23, 0x00}), text("g", true),
                                                          text("n", true), bytes({0, 0}))))
                    .has_value());
  }
  SUBCASE("value updated") {
    auto u = decode_param_value_updated(packet(bytes({0x23, 0x01, 0x05, 0x00, 0x02})));
    REQUIRE(u.has_value());
    CHECK(u->id == 5);
    CHECK(u->value.size() == 1);
    CHECK_FALSE(decode_param_value_updated(packet(bytes({0x23, 0x01, 0x05, 0x00}))).has_value());
    CHECK_FALSE(
        decode_param_value_updated(packet(bytes({0x23, 0x00, 0x05, 0x00, 0x02}))).has_value());
  }
}

TEST_CASE("log control: exact bytes") {
  const std::vector<LogBlockEntry> entries = {{3, LogType::float32, LogType::float32},
                                              {0x0102, LogType::uint16, LogType::uint16}};
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    Bytes wire;
  };
  const std::vector<Row> rows = {
      // entry = [fetch | stored << 4, id u16]
      {"create block 1: float var 3, u16 var 0x102", encode_log_create_block(1, entries),
       bytes({0x51, 0x06, 0x01, 0x77, 0x03, 0x00, 0x22, 0x02, 0x01})},
      {"append block 1: float var 3 fetched as fp16",
       encode_log_append_block(1, std::vector<LogBlockEntry>{{3, LogType::fp16, LogType::float32}}),
       bytes({0x51, 0x07, 0x01, 0x78, 0x03, 0x00})},
      {"delete block 1", encode_log_delete_block(1), bytes({0x51, 0x02, 0x01})},
      {"start block 1 every 100 ms (10 x 10 ms)", encode_log_start_block(1, 10),
       bytes({0x51, 0x03, 0x01, 0x0A})},
      {"start block v2 every 1000 ms", encode_log_start_block_v2(1, 1000),
       bytes({0x51, 0x08, 0x01, 0xE8, 0x03})},
      {"stop block 1", encode_log_stop_block(1), bytes({0x51, 0x04, 0x01})},
      {"reset", encode_log_reset(), bytes({0x51, 0x05})},
      {"reply: create ok", encode_log_control_reply({LogControlCommand::create_block, 1, 0}),
       bytes({0x51, 0x06, 0x01, 0x00})},
      {"log data block 1 at 0x123456 ms: float 1.0, u16 2",
       encode_log_data({1, 0x123456, *SmallBytes<26>::from(cat(f32_1, bytes({0x02, 0x00})))}),
       cat(bytes({0x52, 0x01, 0x56, 0x34, 0x12}), f32_1, bytes({0x02, 0x00}))},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
}

TEST_CASE("log control encoders reject what the firmware would refuse") {
  const std::vector<LogBlockEntry> seven_floats(7, {1, LogType::float32, LogType::float32});
  const std::vector<LogBlockEntry> ten(10, {1, LogType::uint8, LogType::uint8});
  const std::vector<LogBlockEntry> reserved = {{0xFFFF, LogType::uint8, LogType::uint8}};
  const std::vector<LogBlockEntry> bad_type = {{1, static_cast<LogType>(9), LogType::uint8}};
  CHECK(encode_log_create_block(1, {}).error().find("0 entries") != std::string::npos);
  CHECK(encode_log_create_block(1, seven_floats).error().find("28 bytes") != std::string::npos);
  CHECK(encode_log_append_block(1, ten).error().find("10 entries") != std::string::npos);
  CHECK(encode_log_append_block(1, reserved).error().find("0xFFFF") != std::string::npos);
  CHECK(encode_log_append_block(1, bad_type).error().find("unknown log type") != std::string::npos);
  CHECK(encode_log_data({1, 0x1000000, {}}).error().find("24 bits") != std::string::npos);
}

TEST_CASE("log decoders") {
  SUBCASE("control requests") {
    auto create = decode_log_control_request(
        packet(bytes({0x51, 0x06, 0x01, 0x77, 0x03, 0x00, 0x22, 0x02, 0x01})));
    REQUIRE_MESSAGE(create.has_value(), create.error());
    CHECK(create->command == LogControlCommand::create_block);
    CHECK(create->block_id == 1);
    CHECK(create->entries ==
          std::vector<LogBlockEntry>{{3, LogType::float32, LogType::float32},
                                     {0x0102, LogType::uint16, LogType::uint16}});
    auto no_storage =
        decode_log_control_request(packet(bytes({0x51, 0x07, 0x02, 0x07, 0x03, 0x00})));
    REQUIRE(no_storage.has_value());
    CHECK(no_storage->entries.at(0).stored_as == LogType::float32);
    auto start = decode_log_control_request(packet(bytes({0x51, 0x03, 0x01, 0x0A})));
    REQUIRE(start.has_value());
    CHECK(start->period_ms == 100);
    auto start2 = decode_log_control_request(packet(bytes({0x51, 0x08, 0x01, 0xE8, 0x03})));
    REQUIRE(start2.has_value());
    CHECK(start2->period_ms == 1000);
    auto reset = decode_log_control_request(packet(bytes({0x51, 0x05})));
    REQUIRE(reset.has_value());
    CHECK(reset->command == LogControlCommand::reset);
    auto del = decode_log_control_request(packet(bytes({0x51, 0x02, 0x04})));
    REQUIRE(del.has_value());
    CHECK(del->block_id == 4);
  }
  SUBCASE("malformed control requests") {
    struct Row {
      const char* legend;
      Bytes wire;
      const char* message_part;
    };
    const std::vector<Row> rows = {
        {"create without entries", bytes({0x51, 0x06, 0x01}), "expected 2 + 3n"},
        {"create with a partial entry", bytes({0x51, 0x06, 0x01, 0x77, 0x03}), "expected 2 + 3n"},
        {"create with a bad type", bytes({0x51, 0x06, 0x01, 0x79, 0x03, 0x00}), "unknown log type"},
        {"create with raw memory id", bytes({0x51, 0x06, 0x01, 0x77, 0xFF, 0xFF}), "0xFFFF"},
        {"start short", bytes({0x51, 0x03, 0x01}), "expected 3"},
        {"start v2 long", bytes({0x51, 0x08, 0x01, 0xE8, 0x03, 0x00}), "expected 4"},
        {"reset long", bytes({0x51, 0x05, 0x00}), "expected 1"},
        {"stop short", bytes({0x51, 0x04}), "expected 2"},
        {"v1 create", bytes({0x51, 0x00, 0x01, 0x07, 0x03}), "not supported"},
        {"empty", bytes({0x51}), "empty"},
        {"data channel", bytes({0x52, 0x05}), "expected port 5 channel 1"},
    };
    for (const auto& row : rows) {
      SUBCASE(row.legend) {
        auto d = decode_log_control_request(packet(row.wire));
        REQUIRE_FALSE(d.has_value());
        INFO(d.error());
        CHECK(d.error().find(row.message_part) != std::string::npos);
      }
    }
  }
  SUBCASE("control replies") {
    CHECK(decode_log_control_reply(packet(bytes({0x51, 0x06, 0x01, 0x11}))).value() ==
          LogControlReply{LogControlCommand::create_block, 1, 17});  // EEXIST
    CHECK_FALSE(decode_log_control_reply(packet(bytes({0x51, 0x06, 0x01}))).has_value());
    CHECK_FALSE(
        decode_log_control_reply(packet(bytes({0x51, 0x06, 0x01, 0x00, 0x00}))).has_value());
    CHECK_FALSE(decode_log_control_reply(packet(bytes({0x51, 0x09, 0x01, 0x00}))).has_value());
  }
  SUBCASE("data packet and value unpacking") {
    auto d = decode_log_data(
        packet(cat(bytes({0x52, 0x01, 0x56, 0x34, 0x12}), f32_1, bytes({0x02, 0x00, 0xFE}))));
    REQUIRE(d.has_value());
    CHECK(d->block_id == 1);
    CHECK(d->timestamp_ms == 0x123456);
    CHECK(d->values.size() == 7);
    const std::vector<LogType> types = {LogType::float32, LogType::uint16, LogType::int8};
    auto values = unpack_log_values(d->values.span(), types);
    REQUIRE(values.has_value());
    CHECK(*values == std::vector<double>{1.0, 2.0, -2.0});
    const std::vector<LogType> wrong = {LogType::float32, LogType::uint16};
    CHECK(unpack_log_values(d->values.span(), wrong).error().find("need 6") != std::string::npos);
    auto timestamp_only = decode_log_data(packet(bytes({0x52, 0x01, 0x00, 0x00, 0x00})));
    REQUIRE(timestamp_only.has_value());
    CHECK(timestamp_only->values.empty());
    CHECK_FALSE(decode_log_data(packet(bytes({0x52, 0x01, 0x00, 0x00}))).has_value());
    CHECK_FALSE(decode_log_data(packet(bytes({0x51, 0x01, 0x00, 0x00, 0x00}))).has_value());
  }
  SUBCASE("all log types unpack") {
    const Bytes raw = cat(bytes({0xFF}), bytes({0x34, 0x12}), bytes({0x78, 0x56, 0x34, 0x12}),
                          bytes({0x80}), bytes({0x00, 0x80}), bytes({0xFF, 0xFF, 0xFF, 0xFF}),
                          f32_m0_5, bytes({0x00, 0xC0}));  // fp16 0xC000 = -2
    const std::vector<LogType> types = {LogType::uint8,   LogType::uint16, LogType::uint32,
                                        LogType::int8,    LogType::int16,  LogType::int32,
                                        LogType::float32, LogType::fp16};
    auto values = unpack_log_values(raw, types);
    REQUIRE(values.has_value());
    CHECK(*values == std::vector<double>{255, 0x1234, 0x12345678, -128, -32768, -1, -0.5, -2.0});
  }
  SUBCASE("log type from the TOC byte") {
    CHECK(log_type_from_toc(0x07).value() == LogType::float32);
    CHECK(log_type_from_toc(0x21).value() == LogType::uint8);  // high nibble ignored
    CHECK_FALSE(log_type_from_toc(0x00).has_value());
    CHECK_FALSE(log_type_from_toc(0x0F).has_value());
  }
}

TEST_CASE("half_to_float") {
  CHECK(half_to_float(0x0000) == 0.0f);
  CHECK(half_to_float(0x3C00) == 1.0f);
  CHECK(half_to_float(0xC000) == -2.0f);
  CHECK(half_to_float(0x3555) == doctest::Approx(0.333251953125).scale(0));
  CHECK(half_to_float(0x7BFF) == 65504.0f);
  CHECK(half_to_float(0x0001) == doctest::Approx(5.960464477539063e-08).scale(0));
  CHECK(std::isinf(half_to_float(0x7C00)));
  CHECK(std::isnan(half_to_float(0x7E00)));
}

TEST_CASE("param/log enums to_string") {
  CHECK(to_string(TocKind::param) == "param");
  CHECK(to_string(TocKind::log) == "log");
  CHECK(to_string(TocCommand::get_item_v2) == "get_item_v2");
  CHECK(to_string(TocCommand::get_info_v2) == "get_info_v2");
  CHECK(to_string(ParamType::float32) == "float32");
  CHECK(to_string(ParamType::uint64) == "uint64");
  CHECK(to_string(ParamMiscCommand::set_by_name) == "set_by_name");
  CHECK(to_string(ParamMiscCommand::value_updated) == "value_updated");
  CHECK(to_string(LogType::fp16) == "fp16");
  CHECK(to_string(LogType::int32) == "int32");
  CHECK(to_string(LogControlCommand::start_block_v2) == "start_block_v2");
  CHECK(to_string(LogControlCommand::reset) == "reset");
}
