#pragma once
// Formation geometry G_i^VC(N): where each of N drones sits in the virtual centroid's
// frame (x forward, y left, z up), and the Reynolds feasibility of that geometry.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "formation/se3.hpp"

namespace flockd::formation {

enum class ShapeKind { polygon, line, grid, wedge, layers, offsets };
std::string_view to_string(ShapeKind k);
std::optional<ShapeKind> shape_kind_from_string(std::string_view s);

enum class LineAxis { lateral, longitudinal, vertical };
std::string_view to_string(LineAxis a);
std::optional<LineAxis> line_axis_from_string(std::string_view s);

// One slot: G_i as a translation and a yaw relative to the VC frame.
struct Slot {
  Vec3 offset = Vec3::Zero();
  double yaw = 0.0;  // rad
  Pose pose() const { return Pose::from_yaw(offset, yaw); }
};

// Plain description of a shape; which fields matter depends on `kind`.
struct ShapeSpec {
  ShapeKind kind = ShapeKind::polygon;
  // polygon: circumradius, or the side length kept constant when N changes (side wins if > 0);
  // neither given: the radius is d_max (the paper's eq.).
  double radius = 0.0;
  double side = 0.0;
  double spacing = 1.0;            // line, grid, wedge: distance between neighbours (m)
  int columns = 0;                 // grid: 0 = ceil(sqrt(N))
  double wedge_angle = kPi / 2.0;  // wedge: full opening angle (rad)
  LineAxis axis = LineAxis::lateral;
  int layer_count = 2;                         // layers: number of stacked layers
  double layer_spacing = 1.0;                  // layers: vertical distance (m)
  ShapeKind layer_shape = ShapeKind::polygon;  // layers: shape of each layer (not layers/offsets)
  std::vector<Slot> offsets;                   // offsets: explicit slots, in priority order
  double phase = 0.0;                          // rotation of the whole shape about z (rad)
};

// The Reynolds bounds the geometry must satisfy (paper eqs. cohesion, separation).
struct FormationLimits {
  double d_min = 0.5;           // every pair at least this far apart (m)
  std::optional<double> d_max;  // every slot at most this far from the VC (m)
};

// A violated bound, naming the slots and the distances.
struct FeasibilityError {
  std::string message;
};

class FormationShape {
 public:
  FormationShape(ShapeSpec spec, FormationLimits limits);

  const ShapeSpec& spec() const { return spec_; }
  const FormationLimits& limits() const { return limits_; }

  // The largest N this shape can place (offsets: the list's length; others: unbounded).
  std::optional<std::size_t> capacity() const;

  // Slots for N drones, centred so that their centroid is the VC (except offsets, which
  // are taken as given), checked against the limits.
  Result<std::vector<Slot>, FeasibilityError> slots(std::size_t n) const;

  // Unchecked geometry, for callers that check themselves.
  std::vector<Slot> geometry(std::size_t n) const;

 private:
  ShapeSpec spec_;
  FormationLimits limits_;
};

// Checks pairwise distances and distance to the VC. Returns the first violation of each
// kind found, joined, or success.
Result<void, FeasibilityError> check_feasible(const std::vector<Slot>& slots,
                                              const FormationLimits& limits);

}  // namespace flockd::formation
