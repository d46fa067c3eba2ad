// The NatNet codec against messages written out byte by byte from NatNet's packet layout
// (mocap/natnet_codec.hpp), in 3.1 and 4.1 (where every section gains a byte count), with
// the sections flockd skips filled in; the encoder (the mock mocap's) read back; and every
// truncation of a frame an error, never a crash.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "mocap/natnet_codec.hpp"

namespace {

using namespace flockd::mocap;
using Bytes = std::vector<std::uint8_t>;

// Raw little-endian pieces, written as the layout says (the floats' bit patterns by hand).
void raw(Bytes& b, std::initializer_list<std::uint8_t> bytes) {
  b.insert(b.end(), bytes);
}
void i32(Bytes& b, std::int32_t v) {
  const auto u = static_cast<std::uint32_t>(v);
  raw(b, {static_cast<std::uint8_t>(u), static_cast<std::uint8_t>(u >> 8),
          static_cast<std::uint8_t>(u >> 16), static_cast<std::uint8_t>(u >> 24)});
}
void text(Bytes& b, const char* s) {
  for (; *s; ++s) b.push_back(static_cast<std::uint8_t>(*s));
  b.push_back(0);
}
// A section: count, (4.1) its byte count, its items.
void section(Bytes& b, bool sized, std::int32_t count, const Bytes& items) {
  i32(b, count);
  if (sized) i32(b, static_cast<std::int32_t>(items.size()));
  b.insert(b.end(), items.begin(), items.end());
}

// The payload of frame 42: a marker set "all" of one marker, one other marker at (0.5, 1.0,
// -2.0), rigid body 1
// tracked at (1.0, -0.5, 0.25), identity, error 0.25; rigid body 2 not tracked at 0; a
// skeleton with one bone; (4.1) an asset section of 3 opaque bytes; two labeled markers (one
// of 0x22 bytes; model 3's marker 5 at (0.25, 0, 1.0), size 0.5, occluded and unlabelled,
// residual 0.25); no
// force plate; one device of one channel of one sample; Motive's timestamp 1.5 s, mid-
// exposure 1000, received 1200, transmit 1500 ticks; models changed.
Bytes frame_payload(bool v41) {
  Bytes p;
  i32(p, 42);
  Bytes sets;
  text(sets, "all");
  i32(sets, 1);
  raw(sets, {0, 0, 0x80, 0x3F, 0, 0, 0, 0, 0, 0, 0, 0});
  section(p, v41, 1, sets);
  section(p, v41, 1, {0, 0, 0, 0x3F, 0, 0, 0x80, 0x3F, 0, 0, 0, 0xC0});  // 0.5, 1.0, -2.0
  Bytes bodies;
  i32(bodies, 1);
  raw(bodies, {0, 0, 0x80, 0x3F, 0, 0, 0, 0xBF, 0, 0, 0x80, 0x3E});     // 1.0, -0.5, 0.25
  raw(bodies, {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x80, 0x3F});  // 0, 0, 0, 1
  raw(bodies, {0, 0, 0x80, 0x3E});                                      // error 0.25
  raw(bodies, {0x01, 0x00});                                            // tracked
  i32(bodies, 2);
  for (int k = 0; k < 7; ++k) raw(bodies, {0, 0, 0, 0});
  raw(bodies, {0, 0, 0, 0, 0x00, 0x00});  // error 0, not tracked
  section(p, v41, 2, bodies);
  Bytes skeletons;
  i32(skeletons, 9);  // skeleton id
  i32(skeletons, 1);  // one bone, a rigid body's 38 bytes
  for (int k = 0; k < 38; ++k) skeletons.push_back(0x11);
  section(p, v41, 1, skeletons);
  if (v41) section(p, true, 1, {0xAA, 0xBB, 0xCC});
  Bytes labeled(26, 0x22);                 // id, x, y, z, size, params, residual
  raw(labeled, {0x05, 0x00, 0x03, 0x00});  // model 3, marker 5
  raw(labeled, {0, 0, 0x80, 0x3E, 0, 0, 0, 0, 0, 0, 0x80, 0x3F});  // 0.25, 0, 1.0
  raw(labeled, {0, 0, 0, 0x3F});                                   // size 0.5
  raw(labeled, {0x11, 0x00});                                      // occluded, unlabelled
  raw(labeled, {0, 0, 0x80, 0x3E});                                // residual 0.25
  section(p, v41, 2, labeled);
  section(p, v41, 0, {});  // force plates
  Bytes devices;
  i32(devices, 5);  // id
  i32(devices, 1);  // channels
  i32(devices, 1);  // frames
  raw(devices, {0, 0, 0x80, 0x3F});
  section(p, v41, 1, devices);
  raw(p, {1, 0, 0, 0, 2, 0, 0, 0});           // timecode, subframe
  raw(p, {0, 0, 0, 0, 0, 0, 0xF8, 0x3F});     // 1.5
  raw(p, {0xE8, 0x03, 0, 0, 0, 0, 0, 0});     // 1000
  raw(p, {0xB0, 0x04, 0, 0, 0, 0, 0, 0});     // 1200
  raw(p, {0xDC, 0x05, 0, 0, 0, 0, 0, 0});     // 1500
  if (v41) raw(p, {7, 0, 0, 0, 8, 0, 0, 0});  // precision timestamp
  raw(p, {0x02, 0x00});                       // models changed
  i32(p, 0);                                  // end of data
  return p;
}

std::span<const std::uint8_t> view(const Bytes& b) {
  return {b.data(), b.size()};
}

}  // namespace

TEST_SUITE("natnet codec") {
  TEST_CASE("a frame, field by field, in NatNet 3.1 and 4.1") {
    for (const NatNetVersion v : {NatNetVersion{3, 1}, NatNetVersion{4, 1}}) {
      CAPTURE(v.major);
      CAPTURE(v.minor);
      const Bytes p = frame_payload(v.at_least(4, 1));
      const auto f = decode_frame(view(p), v);
      REQUIRE_MESSAGE(f.has_value(), (f ? std::string() : f.error().detail));
      CHECK(f->frame_number == 42);
      REQUIRE(f->bodies.size() == 2);
      CHECK(f->bodies[0].id == 1);
      CHECK(f->bodies[0].position[0] == 1.0f);
      CHECK(f->bodies[0].position[1] == -0.5f);
      CHECK(f->bodies[0].position[2] == 0.25f);
      CHECK(f->bodies[0].quaternion[3] == 1.0f);
      CHECK(f->bodies[0].mean_error == 0.25f);
      CHECK(f->bodies[0].tracked);
      CHECK(f->bodies[1].id == 2);
      CHECK_FALSE(f->bodies[1].tracked);
      CHECK(f->timestamp_s == 1.5);
      CHECK(f->mid_exposure == 1000);
      CHECK(f->data_received == 1200);
      CHECK(f->transmit == 1500);
      CHECK(f->models_changed);
      REQUIRE(f->other_markers.size() == 1);
      CHECK(f->other_markers[0] == std::array<float, 3>{0.5f, 1.0f, -2.0f});
      REQUIRE(f->labeled_markers.size() == 2);
      CHECK(f->labeled_markers[0].id == 0x22222222);
      CHECK(f->labeled_markers[0].params == 0x2222);
      const NatNetMarker& m = f->labeled_markers[1];
      CHECK(m.id == 0x00030005);
      CHECK(m.model_id() == 3);
      CHECK(m.position == std::array<float, 3>{0.25f, 0.0f, 1.0f});
      CHECK(m.size == 0.5f);
      CHECK(m.occluded());
      CHECK(m.unlabeled());
      CHECK(m.residual == 0.25f);
      // Every shorter payload is refused, none read past its end.
      for (std::size_t n = 0; n < p.size(); ++n) {
        const Bytes cut(p.begin(), p.begin() + static_cast<std::ptrdiff_t>(n));
        // Without only the end-of-data tag it still reads (servers that leave it out).
        if (n == p.size() - 4) continue;
        CHECK_FALSE(decode_frame(view(cut), v).has_value());
      }
      Bytes longer = p;
      longer.push_back(0);
      const auto t = decode_frame(view(longer), v);
      REQUIRE_FALSE(t.has_value());
      CHECK(t.error().kind == PlainError::trailing);
    }
  }

  TEST_CASE("4.1: a section whose byte count disagrees with its items is refused") {
    Bytes p = frame_payload(true);
    // The other markers' section (after frame number 4 and the marker sets 8 + 20 bytes):
    // one marker but 24 bytes said, swallowing what follows.
    const std::size_t other = 4 + 8 + 4 + 4 + 12;
    REQUIRE(p[other] == 1);
    REQUIRE(p[other + 4] == 12);
    p[other + 4] = 24;
    CHECK_FALSE(decode_frame(view(p), {4, 1}).has_value());
  }

  TEST_CASE("before NatNet 3.0: refused by version") {
    const Bytes p = frame_payload(false);
    const auto f = decode_frame(view(p), {2, 10});
    REQUIRE_FALSE(f.has_value());
    CHECK(f.error().kind == PlainError::bad_version);
  }

  TEST_CASE("the packet header, server info and model definitions") {
    Bytes header = {0x07, 0x00, 0x03, 0x00, 0xA, 0xB, 0xC};
    const auto pk = decode_natnet_packet(view(header));
    REQUIRE(pk.has_value());
    CHECK(pk->id == 7);
    CHECK(pk->payload.size() == 3);
    header.push_back(0);
    CHECK(decode_natnet_packet(view(header)).error().kind == PlainError::trailing);
    header.resize(5);
    CHECK(decode_natnet_packet(view(header)).error().kind == PlainError::truncated);

    // Server info: "Motive" in its 256-byte field, app 3.1.0.0, NatNet 4.1.0.0, clock 10 MHz,
    // data port 1511, multicast to 239.255.42.99.
    Bytes info(256, 0);
    info[0] = 'M', info[1] = 'o', info[2] = 't', info[3] = 'i', info[4] = 'v', info[5] = 'e';
    raw(info, {3, 1, 0, 0, 4, 1, 0, 0});
    raw(info, {0x80, 0x96, 0x98, 0x00, 0, 0, 0, 0});  // 10 000 000
    raw(info, {0xE7, 0x05, 0x01, 239, 255, 42, 99});
    const auto s = decode_server_info(view(info));
    REQUIRE(s.has_value());
    CHECK(s->app_name == "Motive");
    CHECK(s->version().major == 4);
    CHECK(s->version().minor == 1);
    CHECK(s->clock_hz == 10000000u);
    CHECK(s->data_port == 1511);
    CHECK(s->multicast);
    CHECK(s->multicast_group[3] == 99);
    const Bytes wire = encode_server_info(*s);
    CHECK(Bytes(wire.begin() + 4, wire.end()) == info);

    // Model definitions, 4.1: a marker set (skipped by its byte count), rigid body "cf1"
    // id 3 with one named marker.
    for (const NatNetVersion v : {NatNetVersion{3, 0}, NatNetVersion{4, 0}, NatNetVersion{4, 1}}) {
      CAPTURE(v.major);
      CAPTURE(v.minor);
      const bool sized = v.at_least(4, 1);
      Bytes m;
      i32(m, 2);
      Bytes set;
      text(set, "all");
      i32(set, 1);
      text(set, "m1");
      i32(m, 0);
      if (sized) i32(m, static_cast<std::int32_t>(set.size()));
      m.insert(m.end(), set.begin(), set.end());
      Bytes body;
      text(body, "cf1");
      i32(body, 3);
      i32(body, -1);
      for (int k = 0; k < 3; ++k) i32(body, 0);
      i32(body, 1);  // one marker: position, active label, (4.0 on) name
      for (int k = 0; k < 4; ++k) i32(body, 0);
      if (v.major >= 4) text(body, "cf1_1");
      i32(m, 1);
      if (sized) i32(m, static_cast<std::int32_t>(body.size()));
      m.insert(m.end(), body.begin(), body.end());
      const auto defs = decode_model_def(view(m), v);
      REQUIRE_MESSAGE(defs.has_value(), (defs ? std::string() : defs.error().detail));
      REQUIRE(defs->size() == 1);
      CHECK(defs->at(0).name == "cf1");
      CHECK(defs->at(0).id == 3);
    }
  }

  TEST_CASE("what the mock mocap sends reads back") {
    for (const NatNetVersion v : {NatNetVersion{3, 1}, NatNetVersion{4, 1}}) {
      NatNetFrame f;
      f.frame_number = 7;
      f.mid_exposure = 5;
      f.transmit = 9;
      NatNetRigidBody b;
      b.id = 4;
      b.position = {0.5f, 1.5f, -2.0f};
      b.quaternion = {0.0f, 0.0f, 0.70710677f, 0.70710677f};
      b.tracked = true;
      f.bodies = {b};
      f.other_markers = {{1.0f, 2.0f, 3.0f}};
      NatNetMarker m;
      m.id = 17;
      m.position = {1.0f, 2.0f, 3.0f};
      m.params = NatNetMarker::kUnlabeled;
      m.residual = 0.001f;
      f.labeled_markers = {m};
      const Bytes wire = encode_frame(f, v);
      const auto pk = decode_natnet_packet(view(wire));
      REQUIRE(pk.has_value());
      CHECK(pk->id == static_cast<std::uint16_t>(NatNetMessage::frame));
      const auto back = decode_frame(pk->payload, v);
      REQUIRE(back.has_value());
      REQUIRE(back->bodies.size() == 1);
      CHECK(back->bodies[0].id == 4);
      CHECK(back->bodies[0].position[2] == -2.0f);
      CHECK(back->bodies[0].quaternion[2] == 0.70710677f);
      CHECK(back->transmit == 9);
      REQUIRE(back->other_markers.size() == 1);
      CHECK(back->other_markers[0][1] == 2.0f);
      REQUIRE(back->labeled_markers.size() == 1);
      CHECK(back->labeled_markers[0].id == 17);
      CHECK(back->labeled_markers[0].model_id() == 0);
      CHECK(back->labeled_markers[0].unlabeled());
      CHECK(back->labeled_markers[0].position[2] == 3.0f);
      const Bytes defs = encode_model_def({{4, "cf4"}}, v);
      const auto dp = decode_natnet_packet(view(defs));
      REQUIRE(dp.has_value());
      const auto d = decode_model_def(dp->payload, v);
      REQUIRE(d.has_value());
      CHECK(d->at(0).name == "cf4");
    }
  }
}
