#include "config/yaml_reader.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <system_error>

namespace flockd::config {

namespace {

bool has_mark(const YAML::Mark& m) {
  return !m.is_null() && m.line >= 0 && m.column >= 0;
}

// YAML writes "+1"; from_chars does not take a sign.
std::string_view strip_plus(std::string_view s) {
  return (s.size() > 1 && s.front() == '+') ? s.substr(1) : s;
}

std::optional<double> parse_double(std::string_view s) {
  s = strip_plus(s);
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

template <class Int>
std::optional<Int> parse_int(std::string_view s) {
  s = strip_plus(s);
  Int v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

// Quoted scalars are strings in YAML; taking "1.0" as a number would hide a mistake.
bool is_quoted(const YAML::Node& n) {
  return n.Tag() == "!";
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  // A key of thousands of characters is no typo; its table would be large.
  if (a.size() > 64 || b.size() > 64) return std::max(a.size(), b.size());
  // Optimal string alignment: a swap of two neighbours counts as one edit.
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[a.size()][b.size()];
}

}  // namespace

bool key_within(std::string_view key, std::string_view prefix) {
  if (!key.starts_with(prefix)) return false;
  if (key.size() == prefix.size() || prefix.empty()) return true;
  const char next = key[prefix.size()];
  return next == '.' || next == '[';
}

const OverrideOrigin* DiagnosticSink::override_for(std::string_view key) const {
  for (auto it = overrides_.rbegin(); it != overrides_.rend(); ++it) {
    if (key_within(key, it->path)) return &*it;
  }
  return nullptr;
}

const OverrideOrigin* DiagnosticSink::override_creating(std::string_view key) const {
  for (auto it = overrides_.rbegin(); it != overrides_.rend(); ++it) {
    if (key_within(it->path, key)) return &*it;
  }
  return nullptr;
}

const OverrideOrigin* DiagnosticSink::origin_of(std::string_view key,
                                                const YAML::Mark& mark) const {
  if (const OverrideOrigin* o = override_for(key)) return o;
  // Nodes an override created on the way to its key (a missing section) have no mark.
  return has_mark(mark) ? nullptr : override_creating(key);
}

void DiagnosticSink::error(std::string_view key, const YAML::Mark& mark, std::string reason) {
  Diagnostic d{file_, 1, 1, std::string(key), std::move(reason)};
  if (const OverrideOrigin* origin = origin_of(key, mark)) d.file = origin->label;
  if (has_mark(mark)) {
    d.line = mark.line + 1;
    d.column = mark.column + 1;
  }
  diagnostics_.push_back(std::move(d));
}

void DiagnosticSink::section_error(std::string_view key, const YAML::Mark& mark,
                                   std::string reason) {
  if (origin_of(key, mark) == nullptr) {
    std::string labels;
    for (const auto& o : overrides_) {
      if (key_within(o.path, key)) labels += (labels.empty() ? "" : ", ") + o.label;
    }
    if (!labels.empty()) reason += " (with " + labels + ")";
  }
  error(key, mark, std::move(reason));
}

std::string DiagnosticSink::where(std::string_view key, const YAML::Mark& mark) const {
  if (const OverrideOrigin* o = override_for(key)) return o->label;
  if (!has_mark(mark)) return "line 1";
  return "line " + std::to_string(mark.line + 1);
}

std::vector<Diagnostic> DiagnosticSink::take() {
  std::map<std::string, std::size_t> rank{{file_, 0}};
  for (const auto& d : diagnostics_) rank.emplace(d.file, rank.size());
  std::stable_sort(diagnostics_.begin(), diagnostics_.end(),
                   [&](const Diagnostic& a, const Diagnostic& b) {
                     const auto ra = rank[a.file], rb = rank[b.file];
                     if (ra != rb) return ra < rb;
                     if (a.line != b.line) return a.line < b.line;
                     return a.column < b.column;
                   });
  return std::move(diagnostics_);
}

YAML::Mark Field::mark() const {
  if (!node.IsDefined() || node.IsNull() || !has_mark(node.Mark())) return key_mark;
  return node.Mark();
}

Field Field::item(std::size_t index) const {
  const YAML::Node n = node[index];
  const YAML::Mark m = has_mark(n.Mark()) && !n.IsNull() ? n.Mark() : mark();
  return Field{n, path + "[" + std::to_string(index) + "]", m};
}

bool Range::contains(double v) const {
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

std::string Range::to_string() const {
  const bool lo_inf = std::isinf(lo), hi_inf = std::isinf(hi);
  if (lo_inf && hi_inf) return "finite";
  if (hi_inf) return std::string(lo_open ? "> " : ">= ") + format_number(lo);
  if (lo_inf) return std::string(hi_open ? "< " : "<= ") + format_number(hi);
  return std::string(lo_open ? "(" : "[") + format_number(lo) + ", " + format_number(hi) +
         (hi_open ? ")" : "]");
}

std::string format_number(double v) {
  char buf[64];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : std::string("?");
}

std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "null";
  if (node.IsSequence()) return "a sequence";
  if (node.IsMap()) return "a map";
  std::string s = node.Scalar();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return "\"" + s + "\"";
}

std::optional<std::string> closest_match(std::string_view word,
                                         std::span<const std::string> candidates) {
  std::optional<std::string> best;
  std::size_t best_distance = 0;
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (!best || d < best_distance) {
      best = c;
      best_distance = d;
    }
  }
  // Close enough to be a typo: two edits, or a third of the word for long names.
  const std::size_t allowed = std::max<std::size_t>(2, word.size() / 3);
  if (best && best_distance <= allowed && best_distance < std::max(word.size(), best->size())) {
    return best;
  }
  // Or the start of exactly one name ("path" for "path_facing").
  std::optional<std::string> prefixed;
  for (const auto& c : candidates) {
    if (word.size() < 3 || !std::string_view(c).starts_with(word)) continue;
    if (prefixed) return std::nullopt;
    prefixed = c;
  }
  return prefixed;
}

std::string suggestion_for(std::string_view word, std::span<const std::string> candidates) {
  if (auto m = closest_match(word, candidates)) return " (did you mean \"" + *m + "\"?)";
  if (candidates.empty()) return "";
  std::string list;
  for (const auto& c : candidates) list += (list.empty() ? "" : ", ") + c;
  return " (expected one of: " + list + ")";
}

std::optional<double> read_number(DiagnosticSink& sink, const Field& f, const Range& range) {
  if (!f.node.IsScalar()) {
    sink.error(f.path, f.mark(), "expected a number, got " + describe(f.node));
    return std::nullopt;
  }
  const auto v = parse_double(f.node.Scalar());
  if (!v || is_quoted(f.node)) {
    sink.error(f.path, f.mark(),
               "expected a number, got " + std::string(is_quoted(f.node) ? "the string " : "") +
                   describe(f.node));
    return std::nullopt;
  }
  if (!range.contains(*v)) {
    const bool interval = !std::isinf(range.lo) && !std::isinf(range.hi);
    sink.error(f.path, f.mark(),
               std::string(interval ? "must be in " : "must be ") + range.to_string() + ", got " +
                   format_number(*v));
    return std::nullopt;
  }
  return v;
}

std::optional<long long> read_integer(DiagnosticSink& sink, const Field& f, long long lo,
                                      long long hi) {
  const auto v = f.node.IsScalar() && !is_quoted(f.node) ? parse_int<long long>(f.node.Scalar())
                                                         : std::nullopt;
  if (!v) {
    sink.error(f.path, f.mark(), "expected an integer, got " + describe(f.node));
    return std::nullopt;
  }
  if (*v < lo || *v > hi) {
    sink.error(f.path, f.mark(),
               "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                   std::to_string(*v));
    return std::nullopt;
  }
  return v;
}

std::optional<std::uint64_t> read_unsigned(DiagnosticSink& sink, const Field& f) {
  const auto v = f.node.IsScalar() && !is_quoted(f.node) ? parse_int<std::uint64_t>(f.node.Scalar())
                                                         : std::nullopt;
  if (!v) {
    sink.error(f.path, f.mark(),
               "expected an integer in [0, 18446744073709551615], got " + describe(f.node));
  }
  return v;
}

std::optional<bool> read_bool(DiagnosticSink& sink, const Field& f) {
  if (f.node.IsScalar() && !is_quoted(f.node)) {
    const std::string& s = f.node.Scalar();
    if (s == "true" || s == "True" || s == "TRUE") return true;
    if (s == "false" || s == "False" || s == "FALSE") return false;
  }
  sink.error(f.path, f.mark(), "expected true or false, got " + describe(f.node));
  return std::nullopt;
}

std::optional<std::string> read_string(DiagnosticSink& sink, const Field& f) {
  if (f.node.IsNull()) return std::string();
  if (!f.node.IsScalar()) {
    sink.error(f.path, f.mark(), "expected a string, got " + describe(f.node));
    return std::nullopt;
  }
  return f.node.Scalar();
}

std::optional<std::vector<double>> read_numbers(DiagnosticSink& sink, const Field& f,
                                                std::size_t min_size, std::size_t max_size,
                                                std::string_view shape,
                                                std::span<const Range> ranges) {
  if (!f.node.IsSequence()) {
    sink.error(f.path, f.mark(), "expected " + std::string(shape) + ", got " + describe(f.node));
    return std::nullopt;
  }
  const std::size_t n = f.node.size();
  if (n < min_size || n > max_size) {
    sink.error(f.path, f.mark(),
               "expected " + std::string(shape) + ", got " + std::to_string(n) +
                   (n == 1 ? " element" : " elements"));
    return std::nullopt;
  }
  std::vector<double> out;
  bool ok = true;
  for (std::size_t i = 0; i < n; ++i) {
    const Range& range = ranges.empty() ? Range::any() : ranges[std::min(i, ranges.size() - 1)];
    const auto v = read_number(sink, f.item(i), range);
    ok = ok && v.has_value();
    if (v) out.push_back(*v);
  }
  if (!ok) return std::nullopt;
  return out;
}

std::optional<formation::Vec3> read_vec3(DiagnosticSink& sink, const Field& f) {
  const auto v = read_numbers(sink, f, 3, 3, "[x, y, z]", std::span(&kCoordinate, 1));
  if (!v) return std::nullopt;
  return formation::Vec3((*v)[0], (*v)[1], (*v)[2]);
}

std::optional<std::vector<Field>> read_sequence(DiagnosticSink& sink, const Field& f,
                                                std::size_t max_items) {
  if (!f.node.IsSequence()) {
    sink.error(f.path, f.mark(), "expected a sequence, got " + describe(f.node));
    return std::nullopt;
  }
  if (f.node.size() > max_items) {
    sink.error(f.path, f.mark(),
               "has " + std::to_string(f.node.size()) + " items, at most " +
                   std::to_string(max_items) + " are allowed");
    return std::nullopt;
  }
  std::vector<Field> items;
  for (std::size_t i = 0; i < f.node.size(); ++i) items.push_back(f.item(i));
  return items;
}

MapReader::MapReader(DiagnosticSink& sink, Field field) : sink_(&sink), field_(std::move(field)) {
  if (field_.node.IsNull() || !field_.node.IsDefined()) return;
  if (!field_.node.IsMap()) {
    sink.error(field_.path, field_.mark(), "expected a map, got " + describe(field_.node));
    valid_ = false;
    return;
  }
  for (auto it = field_.node.begin(); it != field_.node.end(); ++it) {
    const YAML::Node key = it->first;
    if (!key.IsScalar()) {
      sink.error(field_.path, key.Mark(), "keys must be names, got " + describe(key));
      continue;
    }
    if (const Entry* first = find(key.Scalar())) {
      sink.error(path_of(key.Scalar()), key.Mark(),
                 "duplicate key (first given at " +
                     sink.where(path_of(key.Scalar()), first->key_mark) + ")");
      continue;
    }
    entries_.push_back(Entry{key.Scalar(), key.Mark(), it->second});
  }
}

std::string MapReader::path_of(std::string_view key) const {
  return field_.path.empty() ? std::string(key) : field_.path + "." + std::string(key);
}

const MapReader::Entry* MapReader::find(std::string_view key) const {
  for (const auto& e : entries_) {
    if (e.key == key) return &e;
  }
  return nullptr;
}

bool MapReader::contains(std::string_view key) const {
  return find(key) != nullptr;
}

std::optional<Field> MapReader::get(std::string_view key) {
  known_.emplace_back(key);
  const Entry* e = find(key);
  if (e == nullptr) return std::nullopt;
  return Field{e->value, path_of(key), e->key_mark};
}

std::optional<Field> MapReader::require(std::string_view key) {
  auto f = get(key);
  if (!f && valid_) sink_->error(path_of(key), field_.mark(), "required key is missing");
  return f;
}

bool MapReader::number(std::string_view key, double& out, const Range& range) {
  auto f = get(key);
  if (!f) return false;
  const auto v = read_number(*sink_, *f, range);
  if (v) out = *v;
  return v.has_value();
}

bool MapReader::angle(std::string_view key, double& out_rad, const Range& degrees) {
  double deg = 0.0;
  if (!number(key, deg, degrees)) return false;
  out_rad = formation::deg2rad(deg);
  return true;
}

bool MapReader::integer(std::string_view key, int& out, long long lo, long long hi) {
  auto f = get(key);
  if (!f) return false;
  const auto v = read_integer(*sink_, *f, lo, hi);
  if (v) out = static_cast<int>(*v);
  return v.has_value();
}

bool MapReader::boolean(std::string_view key, bool& out) {
  auto f = get(key);
  if (!f) return false;
  const auto v = read_bool(*sink_, *f);
  if (v) out = *v;
  return v.has_value();
}

bool MapReader::string(std::string_view key, std::string& out) {
  auto f = get(key);
  if (!f) return false;
  auto v = read_string(*sink_, *f);
  if (v) out = std::move(*v);
  return v.has_value();
}

bool MapReader::vec3(std::string_view key, formation::Vec3& out) {
  auto f = get(key);
  if (!f) return false;
  const auto v = read_vec3(*sink_, *f);
  if (v) out = *v;
  return v.has_value();
}

void MapReader::finish(const std::function<std::optional<std::string>(std::string_view)>& explain) {
  std::vector<std::string> known = known_;
  std::sort(known.begin(), known.end());
  known.erase(std::unique(known.begin(), known.end()), known.end());
  for (const auto& e : entries_) {
    if (std::binary_search(known.begin(), known.end(), e.key)) continue;
    if (explain) {
      if (auto reason = explain(e.key)) {
        sink_->error(path_of(e.key), e.key_mark, *reason);
        continue;
      }
    }
    // Offer the keys in the order the schema asks for them.
    std::vector<std::string> ordered;
    for (const auto& k : known_) {
      if (std::find(ordered.begin(), ordered.end(), k) == ordered.end()) ordered.push_back(k);
    }
    sink_->error(path_of(e.key), e.key_mark, "unknown key" + suggestion_for(e.key, ordered));
  }
}

}  // namespace flockd::config
