// Qualisys RT packets, against bytes written out by hand from the protocol description
// (docs/mocap.md, "Qualisys"): little-endian u32 size (header included) and type, a data
// payload's i64 timestamp, u32 frame, u32 component count, each component's u32 size and
// type, 6D with residuals: i32 bodies, u16 drop rate, u16 out-of-sync, 13 floats a body;
// 3D without labels (with residuals): u32 markers, the same rates, x, y, z, id (, residual).
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "mocap/qtm_codec.hpp"

namespace {

using namespace flockd::mocap;
using Bytes = std::vector<std::uint8_t>;

// One body at (1000, -500, 250) mm turned +90 degrees about z, residual 0.5, frame 7 at
// 1 s. The rotation's columns are its body axes in the world: x -> (0, 1, 0), y -> (-1, 0,
// 0), z -> (0, 0, 1).
const Bytes kOneBody{
    0x40, 0x42, 0x0F, 0x00, 0x00, 0x00, 0x00, 0x00,  // timestamp 1 000 000 us
    0x07, 0x00, 0x00, 0x00,                          // frame 7
    0x01, 0x00, 0x00, 0x00,                          // one component
    0x44, 0x00, 0x00, 0x00,                          // its size: 8 + 8 + 52 = 68
    0x0B, 0x00, 0x00, 0x00,                          // 6D with residuals (11)
    0x01, 0x00, 0x00, 0x00,                          // one body
    0x02, 0x00, 0x03, 0x00,                          // drop rate 2, out of sync 3
    0x00, 0x00, 0x7A, 0x44,                          // x 1000.0
    0x00, 0x00, 0xFA, 0xC3,                          // y -500.0
    0x00, 0x00, 0x7A, 0x43,                          // z 250.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3F, 0x00, 0x00, 0x00, 0x00,  // column x
    0x00, 0x00, 0x80, 0xBF, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // column y
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3F,  // column z
    0x00, 0x00, 0x00, 0x3F,                                                  // residual 0.5
};

// Two unlabelled points with residuals (3D without labels, 10), frame 9 at 0 s: (100, 200,
// -300) mm as trajectory 5, residual 0.25; (0, 0, 1000) mm as trajectory 6, residual 1.
const Bytes kTwoPoints{
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // timestamp 0
    0x09, 0x00, 0x00, 0x00,                          // frame 9
    0x01, 0x00, 0x00, 0x00,                          // one component
    0x38, 0x00, 0x00, 0x00,                          // its size: 8 + 8 + 2 x 20 = 56
    0x0A, 0x00, 0x00, 0x00,                          // 3D without labels, residuals (10)
    0x02, 0x00, 0x00, 0x00,                          // two markers
    0x00, 0x00, 0x00, 0x00,                          // drop rate 0, out of sync 0
    0x00, 0x00, 0xC8, 0x42, 0x00, 0x00, 0x48, 0x43, 0x00, 0x00, 0x96, 0xC3,  // 100, 200, -300
    0x05, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3E,                          // id 5, 0.25
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x7A, 0x44,  // 0, 0, 1000
    0x06, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3F,                          // id 6, 1.0
};

std::span<const std::uint8_t> view(const Bytes& b) {
  return {b.data(), b.size()};
}

}  // namespace

TEST_SUITE("qtm codec") {
  TEST_CASE("a command packet: size with its header and NUL, type 1, the text") {
    const Bytes want{0x15, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 'V', 'e', 'r',
                     's',  'i',  'o',  'n',  ' ',  '1',  '.',  '1',  '9', 0x00};
    CHECK(encode_qtm_text(QtmPacketType::command, "Version 1.19") == want);
    const auto p = decode_qtm_packet(view(want));
    REQUIRE(p.has_value());
    REQUIRE(p->has_value());
    CHECK((*p)->type == QtmPacketType::command);
    CHECK((*p)->size == 21);
    CHECK(decode_qtm_text((*p)->payload).value() == "Version 1.19");
  }

  TEST_CASE("framing: a partial packet waits, two in a row come apart, a bad header fails") {
    Bytes two = encode_qtm_text(QtmPacketType::command, "a");
    const Bytes second = encode_qtm_packet(QtmPacketType::event, Bytes{0x03});
    two.insert(two.end(), second.begin(), second.end());
    for (std::size_t n = 0; n < 10; ++n) {
      const auto p = decode_qtm_packet(std::span<const std::uint8_t>(two.data(), n));
      REQUIRE(p.has_value());
      CHECK_FALSE(p->has_value());  // 10 bytes: "a" and its NUL after the header
    }
    const auto first = decode_qtm_packet(view(two));
    REQUIRE(first.has_value());
    REQUIRE(first->has_value());
    CHECK((*first)->size == 10);
    const auto next = decode_qtm_packet(view(two).subspan(10));
    REQUIRE(next.has_value());
    REQUIRE(next->has_value());
    CHECK((*next)->type == QtmPacketType::event);
    CHECK((*next)->payload[0] == 0x03);  // capture started

    CHECK_FALSE(decode_qtm_packet(view(Bytes{7, 0, 0, 0, 1, 0, 0, 0})).has_value());     // < 8
    CHECK_FALSE(decode_qtm_packet(view(Bytes{8, 0, 0, 0, 9, 0, 0, 0})).has_value());     // type 9
    CHECK_FALSE(decode_qtm_packet(view(Bytes{0, 0, 0, 0x10, 3, 0, 0, 0})).has_value());  // 256 MB
    CHECK_FALSE(decode_qtm_text(view(Bytes{'n', 'o'})).has_value());                     // no NUL
  }

  TEST_CASE("a 6D-with-residuals frame, field by field") {
    const auto f = decode_qtm_data(view(kOneBody));
    REQUIRE_MESSAGE(f.has_value(), (f ? "" : f.error().detail));
    CHECK(f->timestamp_us == 1000000);
    CHECK(f->frame_number == 7);
    CHECK(f->drop_rate_2d == 2);
    CHECK(f->out_of_sync_rate == 3);
    CHECK(f->has_6d);
    REQUIRE(f->bodies.size() == 1);
    const auto& b = f->bodies[0];
    CHECK(b.tracked());
    CHECK(b.position_mm == std::array<float, 3>{1000.0f, -500.0f, 250.0f});
    CHECK(b.rotation == std::array<float, 9>{0, 1, 0, -1, 0, 0, 0, 0, 1});
    CHECK(b.residual == 0.5f);
    // The encoder writes the same bytes.
    QtmFrame g = *f;
    CHECK(encode_qtm_data(g, true) == kOneBody);
  }

  TEST_CASE("3D without labels, with and without residuals, field by field") {
    const auto f = decode_qtm_data(view(kTwoPoints));
    REQUIRE_MESSAGE(f.has_value(), (f ? "" : f.error().detail));
    CHECK(f->frame_number == 9);
    CHECK(f->has_markers);
    CHECK_FALSE(f->has_6d);
    REQUIRE(f->markers.size() == 2);
    CHECK(f->markers[0].position_mm == std::array<float, 3>{100.0f, 200.0f, -300.0f});
    CHECK(f->markers[0].id == 5);
    CHECK(f->markers[0].residual == 0.25f);
    CHECK(f->markers[1].position_mm == std::array<float, 3>{0.0f, 0.0f, 1000.0f});
    CHECK(f->markers[1].id == 6);
    CHECK(encode_qtm_data(*f, true) == kTwoPoints);
    // Without residuals (type 2): 16 bytes a marker.
    const Bytes plain = encode_qtm_data(*f, false);
    CHECK(plain.size() == kTwoPoints.size() - 8);
    CHECK(plain[20] == 0x02);
    CHECK(plain[16] == 0x30);  // 8 + 8 + 2 x 16 = 48
    const auto g = decode_qtm_data(view(plain));
    REQUIRE(g.has_value());
    REQUIRE(g->markers.size() == 2);
    CHECK_FALSE(g->markers[0].residual.has_value());
    CHECK(g->markers[1].id == 6);
    // With the 6D in the same frame, both read; a second 3D-without-labels is an error.
    Bytes both(kOneBody.begin(), kOneBody.begin() + 12);
    both.insert(both.end(), {0x02, 0x00, 0x00, 0x00});
    both.insert(both.end(), kOneBody.begin() + 16, kOneBody.end());
    both.insert(both.end(), kTwoPoints.begin() + 16, kTwoPoints.end());
    const auto h = decode_qtm_data(view(both));
    REQUIRE(h.has_value());
    CHECK(h->bodies.size() == 1);
    CHECK(h->markers.size() == 2);
    Bytes twice(kTwoPoints.begin(), kTwoPoints.begin() + 12);
    twice.insert(twice.end(), {0x02, 0x00, 0x00, 0x00});
    twice.insert(twice.end(), kTwoPoints.begin() + 16, kTwoPoints.end());
    twice.insert(twice.end(), kTwoPoints.begin() + 16, kTwoPoints.end());
    CHECK_FALSE(decode_qtm_data(view(twice)).has_value());
    Bytes short_one(kTwoPoints.begin(), kTwoPoints.end() - 4);
    short_one[16] = 0x34;  // 52 bytes say 2 markers of 20 = 56
    CHECK(decode_qtm_data(view(short_one)).error().kind == flockd::mocap::PlainError::truncated);
  }

  TEST_CASE("an untracked body is NaN; its rotation is not checked") {
    QtmFrame f;
    QtmBody b;
    b.position_mm = {std::numeric_limits<float>::quiet_NaN(),
                     std::numeric_limits<float>::quiet_NaN(),
                     std::numeric_limits<float>::quiet_NaN()};
    b.rotation.fill(std::numeric_limits<float>::quiet_NaN());
    f.bodies = {b};
    f.has_6d = true;
    const auto d = decode_qtm_data(view(encode_qtm_data(f, false)));
    REQUIRE(d.has_value());
    REQUIRE(d->bodies.size() == 1);
    CHECK_FALSE(d->bodies[0].tracked());
    CHECK_FALSE(d->bodies[0].residual.has_value());  // plain 6D (type 5)
  }

  TEST_CASE("other components are skipped by their size; broken ones are errors") {
    // A 3D component (type 1) of 4 bytes of data, then the 6D.
    Bytes d(kOneBody.begin(), kOneBody.begin() + 12);
    d.insert(d.end(), {0x02, 0x00, 0x00, 0x00});                          // two components
    d.insert(d.end(), {0x0C, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00});  // 12 bytes, type 1
    d.insert(d.end(), {0xAA, 0xBB, 0xCC, 0xDD});
    d.insert(d.end(), kOneBody.begin() + 16, kOneBody.end());
    const auto ok = decode_qtm_data(view(d));
    REQUIRE(ok.has_value());
    CHECK(ok->bodies.size() == 1);

    Bytes truncated(kOneBody.begin(), kOneBody.end() - 1);
    CHECK(decode_qtm_data(view(truncated)).error().kind == flockd::mocap::PlainError::truncated);
    Bytes trailing = kOneBody;
    trailing.push_back(0);
    CHECK(decode_qtm_data(view(trailing)).error().kind == flockd::mocap::PlainError::trailing);
    Bytes negative = kOneBody;
    negative[24] = 0xFF, negative[25] = 0xFF, negative[26] = 0xFF, negative[27] = 0xFF;
    CHECK(decode_qtm_data(view(negative)).error().kind == flockd::mocap::PlainError::bad_field);
    Bytes wrong_size = kOneBody;
    wrong_size[16] = 0x40;  // 64: one body of 52 needs 68
    CHECK_FALSE(decode_qtm_data(view(wrong_size)).has_value());
    Bytes bad_rotation = kOneBody;
    bad_rotation[44] = 0x00, bad_rotation[45] = 0x00, bad_rotation[46] = 0xC0,
    bad_rotation[47] = 0x7F;  // NaN in a tracked body's rotation
    // A body's own problem, not the frame's: it decodes (the reader drops that attitude).
    const auto nan_rotation = decode_qtm_data(view(bad_rotation));
    REQUIRE(nan_rotation.has_value());
    CHECK(std::isnan(nan_rotation->bodies[0].rotation[0]));
    CHECK(nan_rotation->bodies[0].tracked());
    Bytes two_6d(kOneBody.begin(), kOneBody.begin() + 12);
    two_6d.insert(two_6d.end(), {0x02, 0x00, 0x00, 0x00});
    two_6d.insert(two_6d.end(), kOneBody.begin() + 16, kOneBody.end());
    two_6d.insert(two_6d.end(), kOneBody.begin() + 16, kOneBody.end());
    CHECK_FALSE(decode_qtm_data(view(two_6d)).has_value());
    CHECK_FALSE(decode_qtm_data(view(Bytes(15, 0))).has_value());
  }

  TEST_CASE("the 6D parameters name the bodies in order, not their meshes") {
    const std::string xml = R"(<QTM_Parameters_Ver_1.19>
  <The_6D>
    <Body>
      <Name>cf1</Name>
      <Enabled>true</Enabled>
      <Mesh><Name>crazyflie.obj</Name></Mesh>
    </Body>
    <Body>
      <Name>R&amp;D &lt;2&gt;</Name>
      <Mesh><Name/></Mesh>
    </Body>
    <Body>
      <Name/>
    </Body>
  </The_6D>
</QTM_Parameters_Ver_1.19>)";
    const auto names = decode_qtm_6d_names(xml);
    REQUIRE_MESSAGE(names.has_value(), (names ? "" : names.error().detail));
    CHECK(*names == std::vector<std::string>{"cf1", "R&D <2>", ""});

    // The older layout: a body count, then bodies with points and no mesh.
    const std::string old = R"(<QTM_Parameters_Ver_1.12><The_6D><Bodies>2</Bodies>
<Body><Name>a</Name><RGBColor>255</RGBColor><Point><X>1</X></Point></Body>
<Body><Name>b</Name></Body></The_6D></QTM_Parameters_Ver_1.12>)";
    CHECK(decode_qtm_6d_names(old).value() == std::vector<std::string>{"a", "b"});

    CHECK(decode_qtm_6d_names("<The_6D></The_6D>").value().empty());
    CHECK_FALSE(decode_qtm_6d_names("<QTM_Parameters_Ver_1.19/>").has_value());
    CHECK_FALSE(
        decode_qtm_6d_names("<The_6D><Body><Name>x&nbsp;</Name></Body></The_6D>").has_value());
    CHECK_FALSE(decode_qtm_6d_names("<The_6D><Body><Mesh><Name>m</Name></Mesh></Body></The_6D>")
                    .has_value());
    // The encoder's XML reads back.
    const std::vector<std::string> mine{"cf1", "a&b", "<x>"};
    CHECK(decode_qtm_6d_names(encode_qtm_6d_parameters(mine)).value() == mine);
  }
}
