#include "sim/onboard_trajectory.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

#include "crtp/platform_codec.hpp"

namespace flockd::sim {

namespace {

constexpr float kGravity = 9.81f;  // pptraj.c GRAV
constexpr float kPiF = 3.14159265358979323846f;
constexpr std::int64_t kPieceBytes = 132;  // 33 floats
constexpr std::array<int, 8> kFactorials{1, 1, 2, 6, 24, 120, 720, 5040};
// pptraj_compressed.c: stored durations in ms, distances in mm (angles: stored_angle_scale).
constexpr double kStoredDurationScale = 1000.0;
constexpr double kStoredDistanceScale = 1000.0;
constexpr std::array<int, 4> kStoredPoints{0, 1, 3, 7};  // control_points_by_type

using Poly = std::array<float, 8>;

float polyval(const Poly& p, float t) {
  float x = 0.0f;
  for (int i = 7; i >= 0; --i) x = x * t + p[static_cast<std::size_t>(i)];
  return x;
}

void polyder(Poly& p) {
  for (std::size_t i = 1; i <= 7; ++i) p[i - 1] = static_cast<float>(i) * p[i];
  p[7] = 0.0f;
}

void polystretchtime(Poly& p, float s) {
  const float recip = 1.0f / s;
  float scale = recip;
  for (std::size_t i = 1; i < 8; ++i) {
    p[i] *= scale;
    scale *= recip;
  }
}

void polyreflect(Poly& p) {
  for (std::size_t i = 1; i < 8; i += 2) p[i] = -p[i];
}

void stretchtime(FwPoly4d& p, float s) {
  for (auto& axis : p.p) polystretchtime(axis, s);
  p.duration *= s;
}

// polybezier: the power-basis polynomial over [0, duration] of the Bezier curve with
// control points x[0..dim-1] (degree dim - 1, at most 7).
void polybezier(Poly& p, float duration, const std::array<float, 8>& x, int dim) {
  if (dim <= 0) return;
  if (dim == 1) {
    p[0] = x[0];
    return;
  }
  if (dim == 2) {  // polylinear
    p[0] = x[0];
    p[1] = (x[1] - x[0]) / duration;
    for (std::size_t i = 2; i < 8; ++i) p[i] = 0.0f;
    return;
  }
  const int n = std::min(dim, 8) - 1;
  for (int j = 0; j <= n; ++j) {
    float coeff = 0.0f;
    int sign = (j % 2) ? -1 : 1;
    for (int i = 0; i <= j; ++i, sign *= -1) {
      coeff += static_cast<float>(sign) * x[static_cast<std::size_t>(i)] /
               static_cast<float>(kFactorials[static_cast<std::size_t>(i)]) /
               static_cast<float>(kFactorials[static_cast<std::size_t>(j - i)]);
    }
    p[static_cast<std::size_t>(j)] =
        coeff * static_cast<float>(kFactorials[static_cast<std::size_t>(n)]) /
        static_cast<float>(kFactorials[static_cast<std::size_t>(n - j)]);
  }
  polystretchtime(p, duration);
}

// traj_eval_transform: rotate position, velocity and acceleration about z, then shift.
void transform(FwTrajEval& ev, const Eigen::Vector3f& shift, float rotation) {
  const float a = normalize_radians(rotation);
  if (a != 0.0f) {
    const Eigen::Matrix3f r = Eigen::AngleAxisf(a, Eigen::Vector3f::UnitZ()).toRotationMatrix();
    ev.pos = r * ev.pos;
    ev.vel = r * ev.vel;
    ev.acc = r * ev.acc;
  }
  ev.yaw += a;
  ev.pos += shift;
}

void at_rest(FwTrajEval& ev) {
  ev.vel.setZero();
  ev.acc.setZero();
  ev.jerk.setZero();
  ev.omega.setZero();
}

std::uint32_t read_u32(const TrajectoryMemory& m, std::size_t at) {
  return static_cast<std::uint32_t>(m[at]) | (static_cast<std::uint32_t>(m[at + 1]) << 8) |
         (static_cast<std::uint32_t>(m[at + 2]) << 16) |
         (static_cast<std::uint32_t>(m[at + 3]) << 24);
}

}  // namespace

float normalize_radians(float r) {
  const float signed_pi = std::copysign(kPiF, r);
  return std::fmod(r + signed_pi, 2.0f * kPiF) - signed_pi;
}

float shortest_signed_angle_radians(float start, float goal) {
  const float x = goal - start + kPiF;
  const float n = 2.0f * kPiF;
  return x - std::floor(x / n) * n - kPiF;  // fmodf_floored
}

FwTrajEval FwTrajEval::invalid() {
  FwTrajEval ev;
  ev.pos.setConstant(std::numeric_limits<float>::quiet_NaN());
  return ev;
}

FwTrajEval poly4d_eval(const FwPoly4d& p, float t) {
  FwTrajEval out;
  auto xyz = [&t](const FwPoly4d& q) {
    return Eigen::Vector3f(polyval(q.p[0], t), polyval(q.p[1], t), polyval(q.p[2], t));
  };
  out.pos = xyz(p);
  out.yaw = polyval(p.p[3], t);
  FwPoly4d d = p;
  for (auto& axis : d.p) polyder(axis);
  out.vel = xyz(d);
  const float dyaw = polyval(d.p[3], t);
  for (auto& axis : d.p) polyder(axis);
  out.acc = xyz(d);
  for (auto& axis : d.p) polyder(axis);
  out.jerk = xyz(d);

  const Eigen::Vector3f thrust = out.acc + Eigen::Vector3f(0.0f, 0.0f, kGravity);
  const Eigen::Vector3f z_body = thrust * (1.0f / thrust.norm());
  const Eigen::Vector3f x_world(std::cos(out.yaw), std::sin(out.yaw), 0.0f);
  const Eigen::Vector3f y_cross = z_body.cross(x_world);
  const Eigen::Vector3f y_body = y_cross * (1.0f / y_cross.norm());
  const Eigen::Vector3f x_body = y_body.cross(z_body);
  const Eigen::Vector3f jerk_orth = out.jerk - out.jerk.dot(z_body) * z_body;
  const Eigen::Vector3f h_w = (1.0f / thrust.norm()) * jerk_orth;
  out.omega = {-h_w.dot(y_body), h_w.dot(x_body), z_body.z() * dyaw};
  return out;
}

std::optional<FwPoly4d> read_poly4d(const TrajectoryMemory& m, std::int64_t offset) {
  if (offset < 0 || offset + kPieceBytes > static_cast<std::int64_t>(m.size())) return std::nullopt;
  FwPoly4d p;
  auto at = static_cast<std::size_t>(offset);
  for (auto& axis : p.p) {
    for (float& c : axis) {
      c = std::bit_cast<float>(read_u32(m, at));
      at += 4;
    }
  }
  p.duration = std::bit_cast<float>(read_u32(m, at));
  return p;
}

FwTrajEval piecewise_eval(const TrajectoryMemory& m, const FwPiecewise& tr, float t) {
  t = t - tr.t_begin;
  for (int cursor = 0; cursor < tr.n_pieces; ++cursor) {
    const auto piece = read_poly4d(m, tr.offset + cursor * kPieceBytes);
    if (!piece) return FwTrajEval::invalid();
    if (t <= piece->duration * tr.timescale) {
      FwPoly4d tmp = *piece;
      stretchtime(tmp, tr.timescale);
      FwTrajEval ev = poly4d_eval(tmp, t);
      transform(ev, tr.shift, tr.shift_yaw);
      return ev;
    }
    t -= piece->duration * tr.timescale;
  }
  // Ended: the last piece's end, at rest (n_pieces 0 reads the 132 bytes before offset).
  const auto end = read_poly4d(m, tr.offset + (tr.n_pieces - 1) * kPieceBytes);
  if (!end) return FwTrajEval::invalid();
  FwTrajEval ev = poly4d_eval(*end, end->duration);
  transform(ev, tr.shift, tr.shift_yaw);
  at_rest(ev);
  return ev;
}

FwTrajEval piecewise_eval_reversed(const TrajectoryMemory& m, const FwPiecewise& tr, float t) {
  t = t - tr.t_begin;
  for (int cursor = tr.n_pieces - 1; cursor >= 0; --cursor) {
    const auto piece = read_poly4d(m, tr.offset + cursor * kPieceBytes);
    if (!piece) return FwTrajEval::invalid();
    if (t <= piece->duration * tr.timescale) {
      // poly4d_shift, stretch, reflect: played backwards from the piece's end. The firmware
      // shifts the position here and never rotates (relative yaw is forward only).
      FwPoly4d tmp = *piece;
      for (std::size_t a = 0; a < 3; ++a) tmp.p[a][0] += tr.shift[static_cast<Eigen::Index>(a)];
      stretchtime(tmp, tr.timescale);
      for (auto& axis : tmp.p) polyreflect(axis);
      t = t - piece->duration * tr.timescale;
      return poly4d_eval(tmp, t);
    }
    t -= piece->duration * tr.timescale;
  }
  const auto first = read_poly4d(m, tr.offset);
  if (!first) return FwTrajEval::invalid();
  FwTrajEval ev = poly4d_eval(*first, 0.0f);
  ev.pos += tr.shift;
  at_rest(ev);
  return ev;
}

bool piecewise_is_finished(const TrajectoryMemory& m, const FwPiecewise& tr, float t) {
  float total = 0.0f;
  for (int i = 0; i < tr.n_pieces; ++i) {
    const auto piece = read_poly4d(m, tr.offset + i * kPieceBytes);
    if (!piece) return true;
    total += piece->duration;
  }
  return (t - tr.t_begin) >= total * tr.timescale;
}

// ---- Compressed ----

namespace {

struct Header {
  std::array<int, 4> types{};  // x, y, z, yaw storage types
  std::uint16_t duration_ms = 0;
  std::optional<std::uint32_t> body;
  std::optional<std::uint32_t> next;  // parse_header_of_current_piece's return
};

// Reads with the firmware's byte order; `ok` falls when a read leaves the memory.
struct CompressedReader {
  const TrajectoryMemory& m;
  bool ok = true;
  std::uint16_t u16(std::uint32_t at) {
    if (at + 2 > m.size()) {
      ok = false;
      return 0;
    }
    return static_cast<std::uint16_t>(m[at] + (m[at + 1] << 8));
  }
  std::uint8_t u8(std::uint32_t at) {
    if (at >= m.size()) {
      ok = false;
      return 0;
    }
    return m[at];
  }
  Header header(std::optional<std::uint32_t> ptr) {
    Header h;
    if (!ptr) return h;  // all constant, no body, duration 0
    const std::uint8_t b = u8(*ptr);
    for (std::size_t a = 0; a < 4; ++a) h.types[a] = (b >> (2 * a)) & 0x03;
    h.duration_ms = u16(*ptr + 1);
    h.body = *ptr + 3;
    if (h.duration_ms > 0) {
      int points = 0;
      for (int type : h.types) points += kStoredPoints[static_cast<std::size_t>(type)];
      h.next = *h.body + static_cast<std::uint32_t>(2 * points);
    }
    return h;
  }
};

}  // namespace

float stored_angle_scale_of(std::string_view firmware_tag) {
  const auto tag = crtp::parse_firmware_tag(firmware_tag);
  const bool fixed = tag && (tag->year > 2026 || (tag->year == 2026 && tag->month >= 8));
  return fixed ? kStoredAngleScale : kStoredAngleScaleBefore2026_08;
}

void FwCompressed::load(const TrajectoryMemory& m, std::uint32_t offset) {
  t_begin = 0.0f;
  shift.setZero();
  data_ = offset;
  overran_ = false;
  rewind(m);
  // calculate_total_duration: the pieces' milliseconds up to the end marker.
  CompressedReader r{m};
  std::uint32_t total_ms = 0;
  std::optional<std::uint32_t> ptr = current_;
  while (ptr && r.ok) {
    const Header h = r.header(ptr);
    total_ms += h.duration_ms;
    ptr = h.next;
  }
  if (!r.ok) overran_ = true;
  duration_ = static_cast<float>(total_ms / kStoredDurationScale);
}

void FwCompressed::rewind(const TrajectoryMemory& m) {
  CompressedReader r{m};
  Eigen::Vector3f pos;
  for (Eigen::Index a = 0; a < 3; ++a) {
    const auto v = static_cast<std::int16_t>(r.u16(data_ + 2 * static_cast<std::uint32_t>(a)));
    pos[a] = static_cast<float>(v / kStoredDistanceScale);
  }
  const auto yaw =
      static_cast<float>(static_cast<std::int16_t>(r.u16(data_ + 6))) / stored_angle_scale;
  if (!r.ok) overran_ = true;
  t_begin_relative_ = 0.0f;
  current_ = data_ + 8;
  update_piece(m, pos, yaw);
}

void FwCompressed::update_piece(const TrajectoryMemory& m, const Eigen::Vector3f& pos, float yaw) {
  CompressedReader r{m};
  poly_ = FwPoly4d{};
  const Header h = r.header(current_);
  poly_.duration = static_cast<float>(h.duration_ms / kStoredDurationScale);
  std::uint32_t ptr = h.body.value_or(0);
  for (std::size_t a = 0; a < 4; ++a) {
    const int n = kStoredPoints[static_cast<std::size_t>(h.types[a])] + 1;
    std::array<float, 8> cp{};
    cp[0] = a < 3 ? pos[static_cast<Eigen::Index>(a)] : yaw;
    for (int i = 1; i < n; ++i) {
      const auto v = static_cast<std::int16_t>(r.u16(ptr));
      ptr += 2;
      cp[static_cast<std::size_t>(i)] = a < 3 ? static_cast<float>(v / kStoredDistanceScale)
                                              : static_cast<float>(v) / stored_angle_scale;
    }
    polybezier(poly_.p[a], poly_.duration, cp, n);
  }
  if (!r.ok) overran_ = true;
}

void FwCompressed::advance(const TrajectoryMemory& m) {
  const float d = poly_.duration;
  const FwTrajEval end = poly4d_eval(poly_, d);
  t_begin_relative_ += d;
  CompressedReader r{m};
  current_ = r.header(current_).next;
  if (!r.ok) {
    overran_ = true;
    current_.reset();
  }
  update_piece(m, end.pos, end.yaw);
}

FwTrajEval FwCompressed::eval(const TrajectoryMemory& m, float t) {
  if (t < t_begin + t_begin_relative_) rewind(m);
  while (current_ && !overran_ && t >= t_begin + t_begin_relative_ + poly_.duration) advance(m);
  if (overran_) return FwTrajEval::invalid();
  FwTrajEval ev = poly4d_eval(poly_, t - (t_begin + t_begin_relative_));
  ev.pos += shift;
  return ev;
}

}  // namespace flockd::sim
