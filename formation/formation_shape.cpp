#include "formation/formation_shape.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace flockd::formation {

std::string_view to_string(ShapeKind k) {
  switch (k) {
    case ShapeKind::polygon:
      return "polygon";
    case ShapeKind::line:
      return "line";
    case ShapeKind::grid:
      return "grid";
    case ShapeKind::wedge:
      return "wedge";
    case ShapeKind::layers:
      return "layers";
    case ShapeKind::offsets:
      return "offsets";
  }
  return "?";
}

std::optional<ShapeKind> shape_kind_from_string(std::string_view s) {
  for (auto k : {ShapeKind::polygon, ShapeKind::line, ShapeKind::grid, ShapeKind::wedge,
                 ShapeKind::layers, ShapeKind::offsets}) {
    if (to_string(k) == s) return k;
  }
  return std::nullopt;
}

std::string_view to_string(LineAxis a) {
  switch (a) {
    case LineAxis::lateral:
      return "lateral";
    case LineAxis::longitudinal:
      return "longitudinal";
    case LineAxis::vertical:
      return "vertical";
  }
  return "?";
}

std::optional<LineAxis> line_axis_from_string(std::string_view s) {
  for (auto a : {LineAxis::lateral, LineAxis::longitudinal, LineAxis::vertical}) {
    if (to_string(a) == s) return a;
  }
  return std::nullopt;
}

namespace {

std::string format(const char* fmt, auto... args) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

void recentre(std::vector<Slot>& slots) {
  if (slots.empty()) return;
  Vec3 c = Vec3::Zero();
  for (const auto& s : slots) c += s.offset;
  c /= static_cast<double>(slots.size());
  for (auto& s : slots) s.offset -= c;
}

double polygon_radius(const ShapeSpec& spec, const FormationLimits& limits, std::size_t n) {
  if (spec.side > 0.0 && n >= 2) return spec.side / (2.0 * std::sin(kPi / static_cast<double>(n)));
  if (spec.radius > 0.0) return spec.radius;
  return limits.d_max.value_or(1.0);
}

// The paper's eq.: T_i = d_max (cos(2 pi i / N), sin(2 pi i / N), 0); drone 0 at the front.
std::vector<Slot> polygon(double radius, std::size_t n) {
  std::vector<Slot> out(n);
  if (n == 1) return out;
  for (std::size_t i = 0; i < n; ++i) {
    const double th = 2.0 * kPi * static_cast<double>(i) / static_cast<double>(n);
    out[i].offset = Vec3(radius * std::cos(th), radius * std::sin(th), 0.0);
  }
  return out;
}

std::vector<Slot> line(double spacing, LineAxis axis, std::size_t n) {
  std::vector<Slot> out(n);
  const double mid = (static_cast<double>(n) - 1.0) / 2.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double u = (static_cast<double>(i) - mid) * spacing;
    switch (axis) {
      case LineAxis::lateral:
        out[i].offset = Vec3(0.0, -u, 0.0);
        break;  // left to right
      case LineAxis::longitudinal:
        out[i].offset = Vec3(-u, 0.0, 0.0);
        break;  // front first
      case LineAxis::vertical:
        out[i].offset = Vec3(0.0, 0.0, -u);
        break;  // top first
    }
  }
  return out;
}

// Rows from the front, each row centred; the whole grid re-centred on its centroid.
std::vector<Slot> grid(double spacing, int columns, std::size_t n) {
  std::vector<Slot> out(n);
  if (n == 0) return out;
  const std::size_t cols = columns > 0 ? static_cast<std::size_t>(columns)
                                       : static_cast<std::size_t>(std::ceil(std::sqrt(n)));
  const std::size_t rows = (n + cols - 1) / cols;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t r = i / cols, c = i % cols;
    const std::size_t in_row = std::min(cols, n - r * cols);
    const double x = -(static_cast<double>(r) - (static_cast<double>(rows) - 1.0) / 2.0);
    const double y = -(static_cast<double>(c) - (static_cast<double>(in_row) - 1.0) / 2.0);
    out[i].offset = Vec3(x * spacing, y * spacing, 0.0);
  }
  recentre(out);
  return out;
}

// A V pointing forward: the apex first, then alternately left and right arms.
std::vector<Slot> wedge(double spacing, double opening, std::size_t n) {
  std::vector<Slot> out(n);
  const double half = opening / 2.0;
  for (std::size_t i = 1; i < n; ++i) {
    const double k = static_cast<double>((i + 1) / 2);
    const double side = (i % 2 == 1) ? 1.0 : -1.0;
    out[i].offset = Vec3(-k * spacing * std::cos(half), side * k * spacing * std::sin(half), 0.0);
  }
  recentre(out);
  return out;
}

std::vector<Slot> planar(ShapeKind kind, const ShapeSpec& spec, const FormationLimits& limits,
                         std::size_t n) {
  switch (kind) {
    case ShapeKind::polygon:
      return polygon(polygon_radius(spec, limits, n), n);
    case ShapeKind::line:
      return line(spec.spacing, spec.axis, n);
    case ShapeKind::grid:
      return grid(spec.spacing, spec.columns, n);
    case ShapeKind::wedge:
      return wedge(spec.spacing, spec.wedge_angle, n);
    case ShapeKind::layers:
    case ShapeKind::offsets:
      break;
  }
  return std::vector<Slot>(n);
}

}  // namespace

FormationShape::FormationShape(ShapeSpec spec, FormationLimits limits)
    : spec_(std::move(spec)), limits_(limits) {}

std::optional<std::size_t> FormationShape::capacity() const {
  if (spec_.kind == ShapeKind::offsets) return spec_.offsets.size();
  return std::nullopt;
}

std::vector<Slot> FormationShape::geometry(std::size_t n) const {
  std::vector<Slot> out;
  switch (spec_.kind) {
    case ShapeKind::offsets:
      out.assign(
          spec_.offsets.begin(),
          spec_.offsets.begin() + static_cast<std::ptrdiff_t>(std::min(n, spec_.offsets.size())));
      break;
    case ShapeKind::layers: {
      // Drones spread over the layers as evenly as possible, the first layers fuller.
      const std::size_t layers = static_cast<std::size_t>(std::max(1, spec_.layer_count));
      const double mid = (static_cast<double>(layers) - 1.0) / 2.0;
      for (std::size_t j = 0; j < layers; ++j) {
        const std::size_t nj = n / layers + (j < n % layers ? 1 : 0);
        auto layer = planar(spec_.layer_shape, spec_, limits_, nj);
        const double z = (mid - static_cast<double>(j)) * spec_.layer_spacing;
        for (auto& s : layer) {
          s.offset.z() += z;
          out.push_back(s);
        }
      }
      recentre(out);
      break;
    }
    default:
      out = planar(spec_.kind, spec_, limits_, n);
      break;
  }
  if (spec_.phase != 0.0) {
    const Eigen::AngleAxisd rot(spec_.phase, Vec3::UnitZ());
    for (auto& s : out) s.offset = rot * s.offset;
  }
  return out;
}

Result<std::vector<Slot>, FeasibilityError> FormationShape::slots(std::size_t n) const {
  if (auto cap = capacity(); cap && n > *cap) {
    return unexpected(
        FeasibilityError{format("%zu drones but the offsets list has only %zu slots", n, *cap)});
  }
  auto out = geometry(n);
  if (auto ok = check_feasible(out, limits_); !ok) return unexpected(ok.error());
  return out;
}

Result<void, FeasibilityError> check_feasible(const std::vector<Slot>& slots,
                                              const FormationLimits& limits) {
  constexpr double kTol = 1e-9;
  std::string message;
  double closest = std::numeric_limits<double>::infinity();
  std::size_t ci = 0, cj = 0, too_close = 0;
  for (std::size_t i = 0; i < slots.size(); ++i) {
    for (std::size_t j = i + 1; j < slots.size(); ++j) {
      const double d = (slots[i].offset - slots[j].offset).norm();
      if (d + kTol < limits.d_min) ++too_close;
      if (d < closest) {
        closest = d;
        ci = i;
        cj = j;
      }
    }
  }
  if (too_close > 0) {
    message = format("slots %zu and %zu are %.3f m apart, below d_min %.3f m", ci, cj, closest,
                     limits.d_min);
    if (too_close > 1) message += format(" (%zu pairs in all are too close)", too_close);
  }
  if (limits.d_max) {
    std::size_t far = 0, fi = 0;
    double farthest = 0.0;
    for (std::size_t i = 0; i < slots.size(); ++i) {
      const double r = slots[i].offset.norm();
      if (r > *limits.d_max + kTol) {
        ++far;
        if (r > farthest) {
          farthest = r;
          fi = i;
        }
      }
    }
    if (far > 0) {
      if (!message.empty()) message += "; ";
      message += format("slot %zu is %.3f m from the VC, beyond d_max %.3f m", fi, farthest,
                        *limits.d_max);
      if (far > 1) message += format(" (%zu slots in all)", far);
    }
  }
  if (!message.empty()) return unexpected(FeasibilityError{std::move(message)});
  return {};
}

}  // namespace flockd::formation
