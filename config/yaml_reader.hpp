#pragma once
// Reading a YAML tree against the schema, for config/ only: typed field readers that report
// what is wrong and where, and carry on, so that one run reports every error. Nothing here
// throws: yaml-cpp is only asked for types, scalars, marks and iteration.

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "config/config_loader.hpp"
#include "formation/se3.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::config {

// An applied --set, so that errors in the part of the tree it replaced are reported against
// the command line and not against a file line.
struct OverrideOrigin {
  std::string label;  // "--set trajectory.max_speed=abc"
  std::string path;   // canonical key path it replaced: trajectory.max_speed, drones[0].name
};

// True when `key` is `prefix` or lies below it (drones[1] is below drones, drones[10] is not
// below drones[1]).
bool key_within(std::string_view key, std::string_view prefix);

// Collects diagnostics and decides where each one points.
class DiagnosticSink {
 public:
  explicit DiagnosticSink(std::string file) : file_(std::move(file)) {}

  const std::string& file() const { return file_; }
  void add_override(OverrideOrigin origin) { overrides_.push_back(std::move(origin)); }

  // An error about the node at `mark` reached through `key`. If an override replaced `key`
  // (or a parent of it) the error points at the --set argument, with the mark inside its
  // value; a node without a mark is one an override created on the way.
  void error(std::string_view key, const YAML::Mark& mark, std::string reason);
  void add(Diagnostic d) { diagnostics_.push_back(std::move(d)); }

  // How to point at another occurrence in a message: "line 12" or "--set drones[0].name=x".
  std::string where(std::string_view key, const YAML::Mark& mark) const;

  // The last override that replaced `key` or a parent of it.
  const OverrideOrigin* override_for(std::string_view key) const;
  // An error about a whole section (infeasible formation, unbuildable trajectory): when it
  // points at the file but overrides changed keys inside the section, the reason ends with
  // " (with --set a.b=1, ...)", since they may be the cause.
  void section_error(std::string_view key, const YAML::Mark& mark, std::string reason);

  std::size_t count() const { return diagnostics_.size(); }
  // File order first (the config file, then others as they appeared), then line and column.
  std::vector<Diagnostic> take();

 private:
  const OverrideOrigin* override_creating(std::string_view key) const;
  // Where an error at `key`/`mark` points; nullptr: the file.
  const OverrideOrigin* origin_of(std::string_view key, const YAML::Mark& mark) const;

  std::string file_;
  std::vector<OverrideOrigin> overrides_;
  std::vector<Diagnostic> diagnostics_;
};

// A node with the key path that leads to it.
struct Field {
  YAML::Node node;
  std::string path;
  YAML::Mark key_mark;  // of the key, or of the item in a sequence

  // The node's own mark; the key's for a null (yaml-cpp marks an empty value at the next
  // token, which can be lines away).
  YAML::Mark mark() const;
  Field item(std::size_t index) const;  // node must be a sequence
};

// A closed, open or half-open interval for a number; infinite ends are left out of messages.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;

  static Range any() { return {}; }
  static Range positive(double hi = std::numeric_limits<double>::infinity()) {
    return {0.0, hi, true, false};  // (0, hi]
  }
  static Range closed(double lo, double hi) { return {lo, hi, false, false}; }
  static Range at_least(double lo) {  // [lo, inf)
    return {lo, std::numeric_limits<double>::infinity(), false, false};
  }
  static Range open(double lo, double hi) { return {lo, hi, true, true}; }

  bool contains(double v) const;
  std::string to_string() const;  // "(0, 1000]", "> 0", "[0, 1]"
};

// Bounds on every number of a config, so that what is computed from it stays finite and
// every allocation small.
inline const Range kCoordinate =
    Range::closed(-formation::kMaxCoordinate, formation::kMaxCoordinate);
inline constexpr std::size_t kMaxListItems = 10000;  // waypoints, offsets, CSV rows
inline const Range kWaypointYawDegrees = Range::closed(-3600, 3600);
inline constexpr std::size_t kMaxDrones = 100;
inline constexpr std::size_t kMaxSegments = 1000;
inline constexpr std::size_t kMaxScriptSteps = 1000;
// Speeds, accelerations and rates have a floor as well as a ceiling: a speed of 1e-300 m/s
// takes forever, and a table sampled every 10 ms over forever does not fit.
inline constexpr double kMinSpeed = 0.01;  // m/s, m/s^2

// Shortest text that reads back as the same double.
std::string format_number(double v);

// "a sequence", "a map", "null", or the scalar quoted.
std::string describe(const YAML::Node& node);

// The closest candidate by edit distance, if it is close enough to be a likely typo.
std::optional<std::string> closest_match(std::string_view word,
                                         std::span<const std::string> candidates);
// " (did you mean \"x\"?)" or " (expected one of: a, b, c)".
std::string suggestion_for(std::string_view word, std::span<const std::string> candidates);

// Typed readers: on a wrong type or value they report it and return nullopt.
std::optional<double> read_number(DiagnosticSink& sink, const Field& f,
                                  const Range& range = Range::any());
std::optional<long long> read_integer(DiagnosticSink& sink, const Field& f, long long lo,
                                      long long hi);
std::optional<std::uint64_t> read_unsigned(DiagnosticSink& sink, const Field& f);
std::optional<bool> read_bool(DiagnosticSink& sink, const Field& f);
// Any scalar, as written; null reads as "".
std::optional<std::string> read_string(DiagnosticSink& sink, const Field& f);
// A point: every coordinate within kCoordinate.
std::optional<formation::Vec3> read_vec3(DiagnosticSink& sink, const Field& f);
// A sequence of between min_size and max_size numbers; `shape` names it in messages. Number
// i must be in ranges[min(i, ranges.size() - 1)].
std::optional<std::vector<double>> read_numbers(DiagnosticSink& sink, const Field& f,
                                                std::size_t min_size, std::size_t max_size,
                                                std::string_view shape,
                                                std::span<const Range> ranges);
// The items of a sequence of at most max_items; nullopt (reported) if it is not one, or a
// longer one.
std::optional<std::vector<Field>> read_sequence(DiagnosticSink& sink, const Field& f,
                                                std::size_t max_items = kMaxListItems);

// An enum spelled as its to_string.
template <class E>
std::optional<E> read_enum(DiagnosticSink& sink, const Field& f,
                           std::type_identity_t<std::span<const E>> values) {
  std::vector<std::string> names;
  for (E v : values) names.emplace_back(to_string(v));
  if (f.node.IsScalar()) {
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (f.node.Scalar() == names[i]) return values[i];
    }
    sink.error(f.path, f.mark(),
               "unknown value " + describe(f.node) + suggestion_for(f.node.Scalar(), names));
    return std::nullopt;
  }
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  sink.error(f.path, f.mark(), "expected one of " + list + ", got " + describe(f.node));
  return std::nullopt;
}

// The entries of one map, read by key. Keys nobody asked for are reported by finish().
class MapReader {
 public:
  // A null node reads as an empty map, so a section written as `recording:` keeps its
  // defaults. Anything else that is not a map is reported.
  MapReader(DiagnosticSink& sink, Field field);

  bool valid() const { return valid_; }
  const Field& field() const { return field_; }
  bool contains(std::string_view key) const;

  // The entry for `key`, and declares `key` known.
  std::optional<Field> get(std::string_view key);
  // Like get, but a missing key is reported.
  std::optional<Field> require(std::string_view key);
  // Declares keys known without reading them (so finish() does not report them).
  void ignore(std::string_view key) { known_.emplace_back(key); }

  // Typed shorthands. Absent: `out` keeps its default and the result is false. Present and
  // valid: `out` is set and the result is true. Present and wrong: reported, false.
  bool number(std::string_view key, double& out, const Range& range = Range::any());
  bool angle(std::string_view key, double& out_rad, const Range& degrees = Range::any());
  bool integer(std::string_view key, int& out, long long lo, long long hi);
  bool boolean(std::string_view key, bool& out);
  bool string(std::string_view key, std::string& out);
  bool vec3(std::string_view key, formation::Vec3& out);
  template <class E>
  bool enumeration(std::string_view key, E& out, std::type_identity_t<std::span<const E>> values) {
    auto f = get(key);
    if (!f) return false;
    auto v = read_enum<E>(*sink_, *f, values);
    if (v) out = *v;
    return v.has_value();
  }

  // Reports every key not declared by get/require/ignore. `explain` may give a better
  // reason for a key that is valid elsewhere (a key of another formation shape).
  void finish(const std::function<std::optional<std::string>(std::string_view)>& explain = {});

  // The child path for `key`.
  std::string path_of(std::string_view key) const;

 private:
  struct Entry {
    std::string key;
    YAML::Mark key_mark;
    YAML::Node value;
  };
  const Entry* find(std::string_view key) const;

  DiagnosticSink* sink_;
  Field field_;
  bool valid_ = true;
  std::vector<Entry> entries_;
  std::vector<std::string> known_;
};

}  // namespace flockd::config
