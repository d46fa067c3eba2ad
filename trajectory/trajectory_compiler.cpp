#include "trajectory/trajectory_compiler.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <span>

#include "formation/se3.hpp"
#include "trajectory/compressed_format.hpp"
#include "trajectory/poly4d_format.hpp"

namespace flockd::trajectory {

std::string_view to_string(TrajectoryFormat f) {
  switch (f) {
    case TrajectoryFormat::poly4d:
      return "poly4d";
    case TrajectoryFormat::compressed:
      return "compressed";
  }
  return "?";
}

namespace {

constexpr double kPi = 3.14159265358979323846;
using Poly = std::array<double, 8>;  // ascending powers

double polyval(const Poly& p, double x) {
  double v = 0.0;
  for (int i = 7; i >= 0; --i) v = v * x + p[static_cast<std::size_t>(i)];
  return v;
}

Poly derivative(const Poly& p) {
  Poly d{};
  for (std::size_t i = 1; i < 8; ++i) d[i - 1] = static_cast<double>(i) * p[i];
  return d;
}

// A piece in double: x, y, z, yaw polynomials of the time since the piece began.
struct Piece {
  double duration = 0.0;
  std::array<Poly, 4> p{};
};

struct State {  // one axis's value and derivatives
  double x = 0.0, v = 0.0, a = 0.0;
};

State axis_at(const Poly& p, double t) {
  const Poly d = derivative(p);
  return {polyval(p, t), polyval(d, t), polyval(derivative(d), t)};
}

// Power basis in tau: the quintic meeting both ends' value, first and second derivatives
// (in tau units), plus alpha tau^3 (1 - tau)^3 + beta tau^4 (1 - tau)^3 fitted to `x` at
// the interior `tau` samples by least squares.
Poly fit_axis(const State& s, const State& e, const std::vector<double>& tau,
              const std::vector<double>& x) {
  Poly c{};
  c[0] = s.x;
  c[1] = s.v;
  c[2] = s.a / 2.0;
  c[3] = (20.0 * (e.x - s.x) - (8.0 * e.v + 12.0 * s.v) + (e.a - 3.0 * s.a)) / 2.0;
  c[4] = (30.0 * (s.x - e.x) + (14.0 * e.v + 16.0 * s.v) + (3.0 * s.a - 2.0 * e.a)) / 2.0;
  c[5] = (12.0 * (e.x - s.x) - 6.0 * (e.v + s.v) + (e.a - s.a)) / 2.0;
  double s11 = 0, s12 = 0, s22 = 0, r1 = 0, r2 = 0;
  for (std::size_t k = 0; k < tau.size(); ++k) {
    const double t = tau[k];
    const double b = t * t * t * (1 - t) * (1 - t) * (1 - t);
    const double f1 = b, f2 = b * t;
    const double r = x[k] - polyval(c, t);
    s11 += f1 * f1;
    s12 += f1 * f2;
    s22 += f2 * f2;
    r1 += f1 * r;
    r2 += f2 * r;
  }
  const double det = s11 * s22 - s12 * s12;
  if (std::abs(det) > 1e-300) {
    const double alpha = (s22 * r1 - s12 * r2) / det;
    const double beta = (s11 * r2 - s12 * r1) / det;
    // tau^3 (1-tau)^3 = tau^3 - 3 tau^4 + 3 tau^5 - tau^6; times tau for beta.
    const std::array<double, 4> w{1.0, -3.0, 3.0, -1.0};
    for (std::size_t i = 0; i < 4; ++i) {
      c[3 + i] += alpha * w[i];
      c[4 + i] += beta * w[i];
    }
  }
  return c;
}

// From tau in [0, 1] to t in [0, T].
Poly in_seconds(Poly c, double T) {
  double scale = 1.0;
  for (auto& v : c) {
    v /= scale;
    scale *= T;
  }
  return c;
}

constexpr std::array<double, 8> kBinomial7{1, 7, 21, 35, 35, 21, 7, 1};

double binomial(int n, int k) {
  double r = 1.0;
  for (int i = 1; i <= k; ++i) r = r * (n - k + i) / i;
  return r;
}

// Bezier control points of a degree-7 power-basis polynomial in tau.
std::array<double, 8> bezier_of(const Poly& c) {
  std::array<double, 8> b{};
  for (int k = 0; k <= 7; ++k) {
    double v = 0.0;
    for (int j = 0; j <= k; ++j)
      v +=
          binomial(k, j) / kBinomial7[static_cast<std::size_t>(j)] * c[static_cast<std::size_t>(j)];
    b[static_cast<std::size_t>(k)] = v;
  }
  return b;
}

// The power-basis polynomial in tau of Bezier control points b[0..n] (degree n).
Poly power_of(const std::vector<double>& b) {
  Poly c{};
  const int n = static_cast<int>(b.size()) - 1;
  if (n < 0) return c;
  for (int j = 0; j <= n; ++j) {
    double v = 0.0;
    for (int i = 0; i <= j; ++i) {
      v += ((j - i) % 2 ? -1.0 : 1.0) * binomial(j, i) * b[static_cast<std::size_t>(i)];
    }
    c[static_cast<std::size_t>(j)] = binomial(n, j) * v;
  }
  return c;
}

double scale_of(std::size_t axis) {
  return axis < 3 ? kCompressedDistanceScale : kCompressedAngleScale;
}

// A compressed piece back in double, from its start (the previous piece's end).
Piece decode_compressed_piece(const CompressedPiece& cp, const std::array<double, 4>& start) {
  Piece p;
  p.duration = cp.duration_ms / 1000.0;
  for (std::size_t a = 0; a < 4; ++a) {
    std::vector<double> b{start[a]};
    for (std::int16_t v : cp.axes[a].points) b.push_back(v / scale_of(a));
    p.p[a] = in_seconds(power_of(b), p.duration);
  }
  return p;
}

std::array<double, 4> end_of(const Piece& p) {
  return {polyval(p.p[0], p.duration), polyval(p.p[1], p.duration), polyval(p.p[2], p.duration),
          polyval(p.p[3], p.duration)};
}

Piece decode_poly4d_piece(const Poly4dPiece& f) {
  Piece p;
  p.duration = f.duration;
  for (std::size_t a = 0; a < 4; ++a) {
    for (std::size_t i = 0; i < 8; ++i) p.p[a][i] = f.coeffs[a][i];
  }
  return p;
}

Result<std::vector<Piece>> decode_pieces(const CompiledTrajectory& c) {
  std::vector<Piece> out;
  if (c.format == TrajectoryFormat::poly4d) {
    auto pieces = decode_poly4d(c.bytes, c.n_pieces);
    if (!pieces) return unexpected(pieces.error());
    for (const auto& f : *pieces) out.push_back(decode_poly4d_piece(f));
    return out;
  }
  auto t = decode_compressed(c.bytes);
  if (!t) return unexpected(t.error());
  std::array<double, 4> start{};
  for (std::size_t a = 0; a < 4; ++a) start[a] = t->start[a] / scale_of(a);
  for (const auto& cp : t->pieces) {
    out.push_back(decode_compressed_piece(cp, start));
    start = end_of(out.back());
  }
  return out;
}

struct Errors {
  double position = 0.0, velocity = 0.0, yaw = 0.0;
};

// The reference, sampled every step from the start of the window.
struct Samples {
  std::span<const ReferencePoint> at;
  double step = 0.005;
  double time(std::size_t k) const { return static_cast<double>(k) * step; }
};

// Piece p against the samples a..a + n (its start at sample a).
Errors piece_errors(const Piece& p, const Samples& s, std::size_t a, std::size_t n) {
  Errors e;
  const std::array<Poly, 3> d{derivative(p.p[0]), derivative(p.p[1]), derivative(p.p[2])};
  for (std::size_t k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * s.step;
    const ReferencePoint& r = s.at[a + k];
    const Eigen::Vector3d pos(polyval(p.p[0], t), polyval(p.p[1], t), polyval(p.p[2], t));
    const Eigen::Vector3d vel(polyval(d[0], t), polyval(d[1], t), polyval(d[2], t));
    e.position = std::max(e.position, (pos - r.position).norm());
    e.velocity = std::max(e.velocity, (vel - r.velocity).norm());
    e.yaw = std::max(e.yaw, std::abs(formation::wrap_angle(polyval(p.p[3], t) - r.yaw)));
  }
  return e;
}

bool within(const Errors& e, const FitTolerance& tol) {
  return e.position <= tol.position_m && e.velocity <= tol.velocity_m_s && e.yaw <= tol.yaw_rad;
}

std::string yaw_error(double yaw, double t) {
  return fmt::format(
      "compile: the yaw is {:.2f} deg at t = {:.3f} s; the compressed format "
      "carries only a zero yaw to firmware before 2026.08 (use poly4d)",
      formation::wrap_angle(yaw) * 180.0 / kPi, t);
}

class Compiler {
 public:
  Compiler(const Samples& s, const CompileOptions& o) : s_(s), o_(o) {}

  Result<CompiledTrajectory> run() {
    const ReferencePoint& r0 = s_.at.front();
    for (int a = 0; a < 3; ++a) {
      start_[static_cast<std::size_t>(a)] = {r0.position[a], r0.velocity[a], r0.acceleration[a]};
    }
    start_[3] = {r0.yaw, r0.yaw_rate, 0.0};
    if (o_.format == TrajectoryFormat::compressed) {
      if (auto st = begin_compressed(r0); !st) return unexpected(st.error());
    }
    const std::size_t total = s_.at.size() - 1;  // steps
    const auto steps_of = [this](double seconds) {
      return std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(seconds / s_.step)));
    };
    const std::size_t min_n = steps_of(o_.min_piece_s);
    const std::size_t max_n = std::max(min_n, steps_of(o_.max_piece_s));
    // What a piece may leave of the window: nothing or at least min_rest. A compressed piece
    // much shorter than 0.15 s cannot hold its velocity (see below), so none is left for
    // the end unless nothing else fits.
    const std::size_t careful_rest =
        o_.format == TrajectoryFormat::compressed ? std::max(min_n, steps_of(0.15)) : min_n;
    std::size_t at = 0;
    while (at < total) {
      const std::size_t left = total - at;
      std::size_t min_rest = careful_rest;
      auto fits = [&](std::size_t n) {
        if (left - n != 0 && left - n < min_rest) return false;  // no sliver at the end
        candidate_ = build(at, n);
        return candidate_ok_ && within(piece_errors(candidate_.piece, s_, at, n), o_.tolerance);
      };
      std::size_t best = 0;
      Candidate best_piece;
      // Careful about the rest first; if nothing fits so, as the pieces can.
      for (int pass = 0; pass < 2 && best == 0; ++pass) {
        if (pass == 1 && careful_rest == min_n) break;
        min_rest = pass == 0 ? careful_rest : min_n;
        // Halving from the longest until one fits, then bisection between it and the one
        // twice as long. Too long a piece misses the reference; too short a compressed one
        // misses its velocity (a millimetre of a control point is 7 mm / T of speed), so
        // the shortest is not the safest and is tried last.
        const std::size_t first = std::min(max_n, left);
        std::size_t fail = 0;
        for (std::size_t n = first;; n = std::max(min_n, n / 2)) {
          if (fits(n)) {
            best = n;
            best_piece = candidate_;
            break;
          }
          fail = n;
          if (n <= min_n) break;
        }
        if (best == 0 && left <= 2 * min_n && fits(left)) {
          best = left;
          best_piece = candidate_;
        }
        if (best > 0 && fail > best) {
          std::size_t lo = best, hi = fail;  // lo fits, hi does not
          while (hi - lo > 1) {
            const std::size_t mid = (lo + hi) / 2;
            if (fits(mid)) {
              lo = mid;
              best = mid;
              best_piece = candidate_;
            } else {
              hi = mid;
            }
          }
        }
      }
      if (best == 0) {
        if (!error_.empty()) return unexpected(error_);
        return unexpected(fmt::format(
            "compile: no piece of {:.0f} ms or more fits the reference at t = {:.3f} s within "
            "{:.1f} mm, {:.2f} m/s, {:.1f} deg",
            static_cast<double>(min_n) * s_.step * 1000.0, s_.time(at),
            o_.tolerance.position_m * 1000.0, o_.tolerance.velocity_m_s,
            o_.tolerance.yaw_rad * 180.0 / kPi));
      }
      accept(best_piece);
      at += best;
      if (bytes_used() > o_.max_bytes) {
        return unexpected(fmt::format(
            "compile: {} bytes after {:.2f} s of {:.2f}, more than the {} this upload may use",
            bytes_used(), s_.time(at), s_.time(total), o_.max_bytes));
      }
    }
    return finish();
  }

 private:
  struct Candidate {
    Piece piece;  // as it decodes
    Poly4dPiece poly4d;
    CompressedPiece compressed;
  };

  Status begin_compressed(const ReferencePoint& r0) {
    if (!o_.compressed_yaw &&
        std::abs(formation::wrap_angle(r0.yaw)) > 0.5 / kCompressedAngleScale) {
      return unexpected(yaw_error(r0.yaw, 0.0));
    }
    for (std::size_t a = 0; a < 4; ++a) {
      const double v = a < 3 ? r0.position[static_cast<int>(a)] : r0.yaw;
      const double stored = a < 3 || o_.compressed_yaw ? std::round(v * scale_of(a)) : 0.0;
      if (std::abs(stored) > 32767.0) {
        return unexpected(
            a < 3 ? fmt::format("compile: a position of {:.3f} m, outside the compressed "
                                "format's +-32.767 m",
                                v)
                  : fmt::format("compile: a yaw of {:.1f} deg, outside the compressed "
                                "format's +-3276.7 deg",
                                v * 180.0 / kPi));
      }
      compressed_.start[a] = static_cast<std::int16_t>(stored);
      decoded_start_[a] = stored / scale_of(a);
      // The piece fits start from the decoded start point.
      start_[a].x = decoded_start_[a];
    }
    if (!o_.compressed_yaw) start_[3] = {0.0, 0.0, 0.0};
    return {};
  }

  // The piece over samples a..a + n.
  Candidate build(std::size_t a, std::size_t n) {
    candidate_ok_ = true;
    Candidate c;
    const double T = static_cast<double>(n) * s_.step;
    const ReferencePoint& re = s_.at[a + n];
    std::vector<double> tau;
    std::array<std::vector<double>, 4> x;
    double yaw = start_[3].x;
    for (std::size_t k = 1; k < n; ++k) {
      tau.push_back(static_cast<double>(k) / static_cast<double>(n));
      const ReferencePoint& r = s_.at[a + k];
      for (int i = 0; i < 3; ++i) x[static_cast<std::size_t>(i)].push_back(r.position[i]);
      yaw += formation::wrap_angle(r.yaw - yaw);  // unwrapped along the piece
      x[3].push_back(yaw);
    }
    const double yaw_end = yaw + formation::wrap_angle(re.yaw - yaw);
    std::array<State, 4> e;
    for (int i = 0; i < 3; ++i) {
      e[static_cast<std::size_t>(i)] = {re.position[i], re.velocity[i], re.acceleration[i]};
    }
    e[3] = {yaw_end, re.yaw_rate, 0.0};
    auto fit = [&](std::size_t i) {
      const State st{start_[i].x, start_[i].v * T, start_[i].a * T * T};
      const State en{e[i].x, e[i].v * T, e[i].a * T * T};
      return fit_axis(st, en, tau, x[i]);
    };
    if (o_.format == TrajectoryFormat::poly4d) {
      c.poly4d.duration = static_cast<float>(T);
      for (std::size_t i = 0; i < 4; ++i) {
        const Poly p = in_seconds(fit(i), T);
        for (std::size_t j = 0; j < 8; ++j) c.poly4d.coeffs[i][j] = static_cast<float>(p[j]);
      }
      c.piece = decode_poly4d_piece(c.poly4d);
      return c;
    }
    // Compressed: without compressed_yaw the yaw must stay zero (see the header); an axis
    // at rest stays constant.
    if (!o_.compressed_yaw) {
      if (std::abs(formation::wrap_angle(re.yaw)) > 0.5 / kCompressedAngleScale) {
        candidate_ok_ = false;
        error_ = yaw_error(re.yaw, s_.time(a + n));
      }
      for (std::size_t k = 0; k < x[3].size(); ++k) {
        if (std::abs(formation::wrap_angle(x[3][k])) > 0.5 / kCompressedAngleScale) {
          candidate_ok_ = false;
          error_ = yaw_error(x[3][k], s_.time(a + k + 1));
          break;
        }
      }
      if (!candidate_ok_) return c;
    }
    c.compressed.duration_ms = static_cast<std::uint16_t>(std::llround(T * 1000.0));
    const std::size_t axes = o_.compressed_yaw ? 4 : 3;
    for (std::size_t i = 0; i < axes; ++i) {
      // A quarter of a stored unit: 0.25 mm, or 0.025 degree.
      const double quarter = 0.25 / scale_of(i);
      bool rest = std::abs(e[i].x - decoded_start_[i]) < quarter && std::abs(e[i].v) < 1e-4 &&
                  std::abs(start_[i].v) < 1e-4 && std::abs(e[i].a) < 1e-3 &&
                  std::abs(start_[i].a) < 1e-3;
      for (double v : x[i]) rest = rest && std::abs(v - decoded_start_[i]) < quarter;
      if (rest) {
        c.compressed.axes[i] = {CompressedCurve::constant, {}};
        continue;
      }
      const auto b = bezier_of(fit(i));
      CompressedAxis axis{CompressedCurve::septic, {}};
      for (std::size_t k = 1; k < 8; ++k) {
        const double stored = std::round(b[k] * scale_of(i));
        if (std::abs(stored) > 32767.0) {
          candidate_ok_ = false;
          error_ = i < 3 ? "compile: a control point outside the compressed format's +-32.767 m"
                         : "compile: a yaw control point outside the compressed format's "
                           "+-3276.7 deg";
          return c;
        }
        axis.points.push_back(static_cast<std::int16_t>(stored));
      }
      c.compressed.axes[i] = std::move(axis);
    }
    if (!o_.compressed_yaw) c.compressed.axes[3] = {CompressedCurve::constant, {}};
    c.piece = decode_compressed_piece(c.compressed, decoded_start_);
    return c;
  }

  void accept(const Candidate& c) {
    if (o_.format == TrajectoryFormat::poly4d) {
      poly4d_.push_back(c.poly4d);
    } else {
      compressed_.pieces.push_back(c.compressed);
      decoded_start_ = end_of(c.piece);
    }
    // The next piece starts from this one's decoded end: continuity in what was encoded.
    for (std::size_t i = 0; i < 4; ++i) start_[i] = axis_at(c.piece.p[i], c.piece.duration);
    error_.clear();
  }

  std::size_t bytes_used() const {
    return o_.format == TrajectoryFormat::poly4d ? poly4d_.size() * kPoly4dPieceSize
                                                 : compressed_size(compressed_);
  }

  Result<CompiledTrajectory> finish() {
    CompiledTrajectory out;
    out.format = o_.format;
    if (o_.format == TrajectoryFormat::poly4d) {
      if (poly4d_.size() > 255) {
        return unexpected(fmt::format(
            "compile: {} poly4d pieces, more than a definition holds (255)", poly4d_.size()));
      }
      out.bytes = encode_poly4d(poly4d_);
      out.n_pieces = static_cast<std::uint8_t>(poly4d_.size());
    } else {
      auto bytes = encode_compressed(compressed_);
      if (!bytes) return unexpected(bytes.error());
      out.bytes = std::move(*bytes);
      out.n_pieces =
          static_cast<std::uint8_t>(std::min<std::size_t>(255, compressed_.pieces.size()));
    }
    if (out.bytes.size() > o_.max_bytes) {
      return unexpected(fmt::format("compile: {} bytes, more than the {} this upload may use",
                                    out.bytes.size(), o_.max_bytes));
    }
    // The report, from the bytes.
    auto decoded = decode_pieces(out);
    if (!decoded) {
      return unexpected("compile: the encoded trajectory does not decode: " + decoded.error());
    }
    FitReport& rep = out.report;
    std::size_t at = 0;
    for (std::size_t i = 0; i < decoded->size(); ++i) {
      const Piece& p = (*decoded)[i];
      const auto n = static_cast<std::size_t>(std::llround(p.duration / s_.step));
      const Errors e = piece_errors(p, s_, at, std::min(n, s_.at.size() - 1 - at));
      rep.max_position_error_m = std::max(rep.max_position_error_m, e.position);
      rep.max_velocity_error_m_s = std::max(rep.max_velocity_error_m_s, e.velocity);
      rep.max_yaw_error_rad = std::max(rep.max_yaw_error_rad, e.yaw);
      if (i + 1 < decoded->size()) {
        const Piece& q = (*decoded)[i + 1];
        Eigen::Vector3d dp, dv, da;
        for (int a = 0; a < 3; ++a) {
          const State se = axis_at(p.p[static_cast<std::size_t>(a)], p.duration);
          const State ss = axis_at(q.p[static_cast<std::size_t>(a)], 0.0);
          dp[a] = ss.x - se.x;
          dv[a] = ss.v - se.v;
          da[a] = ss.a - se.a;
        }
        rep.max_joint_position_jump_m = std::max(rep.max_joint_position_jump_m, dp.norm());
        rep.max_joint_velocity_jump_m_s = std::max(rep.max_joint_velocity_jump_m_s, dv.norm());
        rep.max_joint_acceleration_jump_m_s2 =
            std::max(rep.max_joint_acceleration_jump_m_s2, da.norm());
      }
      at += n;
      rep.duration_s += p.duration;
    }
    rep.pieces = decoded->size();
    rep.bytes = out.bytes.size();
    return out;
  }

  const Samples& s_;
  const CompileOptions& o_;
  std::array<State, 4> start_{};
  std::array<double, 4> decoded_start_{};
  Candidate candidate_;
  bool candidate_ok_ = true;
  std::string error_;
  std::vector<Poly4dPiece> poly4d_;
  CompressedTrajectory compressed_;
};

}  // namespace

Result<CompiledTrajectory> compile_samples(std::span<const ReferencePoint> samples, double step_s,
                                           const CompileOptions& options) {
  const double ms = step_s * 1000.0;
  if (!(step_s > 0.0) || std::abs(ms - std::round(ms)) > 1e-9) {
    return unexpected(std::string("compile: the sample step must be a whole number of ms"));
  }
  if (samples.size() < 2) return unexpected(std::string("compile: an empty window"));
  const Samples s{samples, step_s};
  Compiler c(s, options);
  return c.run();
}

Result<CompiledTrajectory> compile_trajectory(const ReferenceFunction& reference, double t0,
                                              double t1, const CompileOptions& options) {
  if (!(t1 > t0)) return unexpected(std::string("compile: an empty window"));
  const double step = options.sample_step_s;
  const auto n = static_cast<std::size_t>(std::llround((t1 - t0) / step));
  std::vector<ReferencePoint> samples;
  samples.reserve(n + 1);
  for (std::size_t k = 0; k <= n; ++k)
    samples.push_back(reference(t0 + static_cast<double>(k) * step));
  return compile_samples(samples, step, options);
}

Result<std::function<DecodedPoint(double)>> decoded_trajectory(const CompiledTrajectory& c) {
  auto pieces = decode_pieces(c);
  if (!pieces) return unexpected(pieces.error());
  if (pieces->empty()) return unexpected(std::string("decoded: no pieces"));
  return std::function<DecodedPoint(double)>([p = std::move(*pieces)](double t) {
    std::size_t i = 0;
    while (i + 1 < p.size() && t > p[i].duration) {
      t -= p[i].duration;
      ++i;
    }
    const Piece& q = p[i];
    const bool ended = t > q.duration;
    t = std::clamp(t, 0.0, q.duration);
    DecodedPoint d;
    for (int a = 0; a < 3; ++a) {
      const State s = axis_at(q.p[static_cast<std::size_t>(a)], t);
      d.position[a] = s.x;
      d.velocity[a] = ended ? 0.0 : s.v;
      d.acceleration[a] = ended ? 0.0 : s.a;
    }
    d.yaw = polyval(q.p[3], t);
    return d;
  });
}

}  // namespace flockd::trajectory
