#include "config/overrides.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>

namespace flockd::config {

namespace {

bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
}
bool is_digits(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

std::optional<std::size_t> parse_index(std::string_view s) {
  if (!is_digits(s)) return std::nullopt;
  std::size_t v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

std::string kind_of(const YAML::Node& n) {
  if (n.IsSequence()) return "a sequence";
  if (n.IsMap()) return "a map";
  return "a scalar";
}

}  // namespace

std::string KeyPath::to_string() const {
  std::string out;
  for (const auto& p : parts) {
    if (const auto* name = std::get_if<std::string>(&p)) {
      if (!out.empty()) out += '.';
      out += *name;
    } else {
      out += "[" + std::to_string(std::get<std::size_t>(p)) + "]";
    }
  }
  return out;
}

Result<KeyPath, std::string> parse_key_path(std::string_view text) {
  KeyPath path;
  const auto bad = [&](std::string_view why) {
    return unexpected("bad key path \"" + std::string(text) + "\": " + std::string(why));
  };
  if (text.empty()) return bad("it is empty");
  std::size_t i = 0;
  while (i <= text.size()) {
    // One dot-separated part: a name or an index, then any number of [index].
    std::size_t j = i;
    while (j < text.size() && is_name_char(text[j])) ++j;
    const std::string_view word = text.substr(i, j - i);
    if (word.empty()) return bad("expected a key name at position " + std::to_string(i + 1));
    if (is_digits(word)) {
      if (path.parts.empty()) return bad("it must start with a section name");
      const auto idx = parse_index(word);
      if (!idx) return bad("index " + std::string(word) + " is too large");
      path.parts.emplace_back(*idx);
    } else {
      path.parts.emplace_back(std::string(word));
    }
    while (j < text.size() && text[j] == '[') {
      const std::size_t close = text.find(']', j);
      if (close == std::string_view::npos) return bad("missing ]");
      const auto idx = parse_index(text.substr(j + 1, close - j - 1));
      if (!idx)
        return bad("expected an index in [], got \"" +
                   std::string(text.substr(j + 1, close - j - 1)) + "\"");
      path.parts.emplace_back(*idx);
      j = close + 1;
    }
    if (j == text.size()) break;
    if (text[j] != '.') {
      return bad("unexpected '" + std::string(1, text[j]) + "' at position " +
                 std::to_string(j + 1));
    }
    i = j + 1;
    if (i == text.size()) return bad("it ends with '.'");
  }
  return path;
}

std::string override_label(const Override& o) {
  return "--set " + o.path + "=" + o.value;
}

Result<Override, std::string> parse_override(std::string_view arg) {
  const std::size_t eq = arg.find('=');
  if (eq == std::string_view::npos) {
    return unexpected("expected key.path=value, got \"" + std::string(arg) + "\"");
  }
  Override o{std::string(arg.substr(0, eq)), std::string(arg.substr(eq + 1))};
  if (auto p = parse_key_path(o.path); !p) return unexpected(p.error());
  return o;
}

void apply_overrides(YAML::Node& root, const std::vector<Override>& overrides,
                     std::span<const std::string> sections, DiagnosticSink& sink) {
  for (const Override& o : overrides) {
    const std::string label = override_label(o);
    const auto fail = [&](std::string key, std::string reason, int line = 1, int column = 1) {
      sink.add(Diagnostic{label, line, column, std::move(key), std::move(reason)});
    };
    const auto path = parse_key_path(o.path);
    if (!path) {
      fail(o.path, path.error());
      continue;
    }
    const std::string canonical = path->to_string();
    const auto& root_name = std::get<std::string>(path->parts.front());
    if (std::find(sections.begin(), sections.end(), root_name) == sections.end()) {
      fail(root_name, "unknown section" + suggestion_for(root_name, sections));
      continue;
    }
    YAML::Node value;
    try {
      value = YAML::Load(o.value);
    } catch (const YAML::Exception& e) {
      fail(canonical, "the value is not valid YAML: " + e.msg,
           e.mark.is_null() ? 1 : e.mark.line + 1, e.mark.is_null() ? 1 : e.mark.column + 1);
      continue;
    }
    if (!root.IsMap()) continue;  // the top level is reported as not a map

    // Walk to the parent of the last part, creating maps for missing keys. reset() rebinds
    // the handle; assigning to a yaml-cpp Node would overwrite the node it refers to.
    YAML::Node cur;
    cur.reset(root);
    std::string walked;
    bool ok = true;
    for (std::size_t i = 0; i < path->parts.size(); ++i) {
      const bool last = i + 1 == path->parts.size();
      const auto& part = path->parts[i];
      const std::string here = walked;
      if (const auto* name = std::get_if<std::string>(&part)) {
        walked += (walked.empty() ? "" : ".") + *name;
        if (!cur.IsMap()) {
          fail(canonical, here + " is " + kind_of(cur) + ", it has no key \"" + *name + "\"");
          ok = false;
          break;
        }
        if (last) {
          cur[*name] = value;
          break;
        }
        YAML::Node next = cur[*name];
        if (!next.IsDefined() || next.IsNull()) {
          cur[*name] = YAML::Node(YAML::NodeType::Map);
          next.reset(cur[*name]);
        }
        cur.reset(next);
      } else {
        const std::size_t idx = std::get<std::size_t>(part);
        walked += "[" + std::to_string(idx) + "]";
        if (!cur.IsSequence()) {
          fail(canonical,
               here + " is " +
                   (cur.IsDefined() && !cur.IsNull() ? kind_of(cur) : std::string("empty")) +
                   ", not a sequence that [" + std::to_string(idx) + "] could index");
          ok = false;
          break;
        }
        if (idx >= cur.size()) {
          fail(canonical, here + " has " + std::to_string(cur.size()) + " items, so there is no [" +
                              std::to_string(idx) + "]");
          ok = false;
          break;
        }
        if (last) {
          cur[idx] = value;
          break;
        }
        YAML::Node next = cur[idx];
        cur.reset(next);
      }
    }
    if (ok) sink.add_override(OverrideOrigin{label, canonical});
  }
}

}  // namespace flockd::config
