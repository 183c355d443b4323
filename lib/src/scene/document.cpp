// The document's reading helpers (document.hpp): message text, the schema type, the
// structure pass, and the value readers every section reader uses.
#include "document.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>
#include <system_error>

namespace dem::scene_reader {

Value parse_toml(std::istream& in, const std::string& name) {
  return toml::parse<toml::discard_comments, OrderedMap, std::vector>(in, name);
}

// ----------------------------------------------------------------------------------------
// Small helpers.

// `s` cut to at most `max_bytes` (at a UTF-8 character boundary) with "..." when cut.
std::string abbreviate(std::string_view s, std::size_t max_bytes) {
  if (s.size() <= max_bytes) return std::string(s);
  std::size_t cut = max_bytes;
  while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;
  return std::string(s.substr(0, cut)) + "...";
}


namespace {
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diag = up;
    }
  }
  return row[b.size()];
}

// The candidate closest to `word` within edit distance 2, if any. Candidates whose length
}  // namespace

std::optional<std::string> closest(std::string_view word, const std::vector<std::string>& candidates) {
  constexpr std::size_t kMaxDistance = 2;
  std::optional<std::string> best;
  std::size_t best_distance = kMaxDistance + 1;
  for (const auto& c : candidates) {
    const std::size_t length_difference =
        word.size() > c.size() ? word.size() - c.size() : c.size() - word.size();
    if (length_difference > kMaxDistance) continue;
    const std::size_t dist = edit_distance(word, c);
    if (dist < best_distance) {
      best_distance = dist;
      best = c;
    }
  }
  return best;
}

bool is_bare_key(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
}

std::string quoted_string(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (ch) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\b':
        out += "\\b";
        break;
      case '\f':
        out += "\\f";
        break;
      default:
        if (c < 0x20 || c == 0x7f) {
          out += fmt::format("\\u{:04X}", static_cast<unsigned>(c));
        } else {
          out += ch;
        }
    }
  }
  out += '"';
  return out;
}

// A string value in a message: quoted, escaped and shortened.
std::string shown_string(std::string_view s) { return quoted_string(abbreviate(s, kMaxNameBytes)); }

// A key as it is written in TOML: bare if it can be, else quoted.
std::string format_key(const std::string& k) { return is_bare_key(k) ? k : quoted_string(k); }

// A dotted key in a message: each part as it is written in TOML (`materials."fine powder"`),
// a long part shortened.
std::string join_key(std::string_view path, std::string_view key) {
  const std::string part =
      is_bare_key(key) && key.size() <= kMaxNameBytes ? std::string(key) : shown_string(key);
  if (path.empty()) return part;
  return fmt::format("{}.{}", path, part);
}

// A number in an error message: shortest text that reads back to the same double.
std::string num(double x) { return fmt::format("{}", x); }

// A float as TOML text: shortest round-trip form, always with a '.' or exponent.
std::string toml_float(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  std::string t = fmt::format("{}", x);
  if (t.find_first_of(".e") == std::string::npos) t += ".0";
  return t;
}

std::string describe(const Value& v) {
  switch (v.type()) {
    case toml::value_t::boolean:
      return fmt::format("a boolean ({})", v.as_boolean());
    case toml::value_t::integer:
      return fmt::format("an integer ({})", v.as_integer());
    case toml::value_t::floating:
      return fmt::format("a float ({})", toml_float(v.as_floating()));
    case toml::value_t::string: {
      return fmt::format("a string ({})", quoted_string(abbreviate(v.as_string().str, 37)));
    }
    case toml::value_t::array:
      return fmt::format("an array of {} elements", v.as_array().size());
    case toml::value_t::table:
      return "a table";
    case toml::value_t::offset_datetime:
    case toml::value_t::local_datetime:
    case toml::value_t::local_date:
    case toml::value_t::local_time:
      return "a date/time";
    case toml::value_t::empty:
      break;
  }
  return "nothing";
}

std::string trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t");
  return std::string(s.substr(first, last - first + 1));
}

std::string choices_text(const std::vector<std::string>& choices) {
  std::string out;
  for (std::size_t i = 0; i < choices.size(); ++i) {
    if (i > 0) out += i + 1 == choices.size() ? " or " : ", ";
    out += quoted_string(choices[i]);
  }
  return out;
}

std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// ----------------------------------------------------------------------------------------
// The schema.

const Schema* Schema::child(std::string_view name) const {
  for (const auto& [k, s] : children) {
    if (k == name) return &s;
  }
  return nullptr;
}

std::vector<std::string> Schema::names() const {
  std::vector<std::string> out;
  for (const auto& entry : children) out.push_back(entry.key);
  return out;
}

std::string unknown_key_reason(std::string_view word, const Schema& table, const std::string& table_path) {
  if (auto guess = closest(word, table.names()))
    return fmt::format("unknown key; did you mean `{}`?", join_key(table_path, *guess));
  std::string names;
  for (const std::string& name : table.names()) names += (names.empty() ? "" : ", ") + format_key(name);
  const std::string where = table_path.empty() ? std::string("the top level") : "[" + table_path + "]";
  return fmt::format("unknown key; {} has: {}", where, names);
}

// ----------------------------------------------------------------------------------------
// Structure pass: unknown keys and tables that are not tables.

namespace {
void check_table_keys(const Value& v, const Schema& schema, const std::string& path, const Reporter& rep) {
  for (const auto& [k, child] : v.as_table()) {
    const std::string key = join_key(path, k);
    const Schema* s = schema.child(k);
    if (s == nullptr) rep.fail(key, &child, unknown_key_reason(k, schema, path));
    check_structure(child, *s, key, rep);
  }
}
}  // namespace

void check_structure(const Value& v, const Schema& schema, const std::string& path, const Reporter& rep) {
  switch (schema.kind) {
    case Schema::Kind::leaf:
      return;  // checked when read
    case Schema::Kind::table:
      if (!v.is_table()) rep.fail(path, &v, fmt::format("expected a table, got {}", describe(v)));
      check_table_keys(v, schema, path, rep);
      return;
    case Schema::Kind::named_tables:
      if (!v.is_table()) rep.fail(path, &v, fmt::format("expected a table, got {}", describe(v)));
      for (const auto& [name, entry] : v.as_table()) {
        const std::string key = join_key(path, name);
        if (!entry.is_table())
          rep.fail(key, &entry, fmt::format("expected a table, got {}", describe(entry)));
        check_table_keys(entry, schema, key, rep);
      }
      return;
    case Schema::Kind::array_of_tables: {
      if (!v.is_array()) {
        rep.fail(path, &v, fmt::format("expected an array of tables ([[{}]]), got {}", path, describe(v)));
      }
      const Array& a = v.as_array();
      for (std::size_t i = 0; i < a.size(); ++i) {
        const std::string key = fmt::format("{}[{}]", path, i);
        if (!a[i].is_table()) rep.fail(key, &a[i], fmt::format("expected a table, got {}", describe(a[i])));
        check_table_keys(a[i], schema, key, rep);
      }
      return;
    }
  }
}

// ----------------------------------------------------------------------------------------
// Reading values.

namespace {
// The text of a value as the scene wrote it, from its source location; empty for a value
// the loader made.
std::string source_text(const Value& x) {
  const toml::source_location loc = x.location();
  const std::string& line = loc.line_str();
  if (loc.column() < 1 || loc.column() - 1 > line.size() || loc.region() > line.size() - (loc.column() - 1))
    return {};
  return line.substr(loc.column() - 1, loc.region());
}

// toml11 3.7 reads numbers with operator>>, which clamps an integer beyond 64 bits to the
// int64 limits, a float beyond 1.8e308 to the largest double and a float below 1e-324 to 0,
// all silently: the number's own text, read again, tells. Subnormal floats (below
}  // namespace

// 2.2e-308 in magnitude) are refused too: no quantity of a scene means anything there, and
// they turn into 0 or infinity in the first product or quotient.
std::optional<std::string> number_problem(const Value& x) {
  std::string text = source_text(x);
  const std::string shown = abbreviate(text, 40);
  text.erase(std::remove(text.begin(), text.end(), '_'), text.end());
  if (!text.empty() && text.front() == '+') text.erase(0, 1);  // from_chars reads no '+'
  if (x.is_integer()) {
    int base = 10;
    if (text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'o' || text[1] == 'b')) {
      base = text[1] == 'x' ? 16 : text[1] == 'o' ? 8 : 2;
      text.erase(0, 2);
    }
    std::int64_t value = 0;
    if (std::from_chars(text.data(), text.data() + text.size(), value, base).ec ==
        std::errc::result_out_of_range) {
      return fmt::format("the integer {} is out of range: TOML integers are 64-bit, {} to {}", shown,
                         std::numeric_limits<std::int64_t>::min(), std::numeric_limits<std::int64_t>::max());
    }
    return std::nullopt;
  }
  if (!x.is_floating()) return std::nullopt;
  const double read = x.as_floating();
  if (!std::isfinite(read)) return std::nullopt;  // inf and nan are refused as not finite
  double value = 0.0;
  if (std::from_chars(text.data(), text.data() + text.size(), value).ec == std::errc::result_out_of_range) {
    if (std::abs(read) >= 1.0) {
      return fmt::format("{} is too large for a double (at most {} in magnitude)", shown,
                         num(std::numeric_limits<double>::max()));
    }
    return fmt::format("{} is too small for a double: it would read as 0 (write 0 if you mean zero)", shown);
  }
  if (read != 0.0 && !std::isnormal(read)) {
    return fmt::format("{} is subnormal: below the smallest normal double, {}, in magnitude",
                       shown.empty() ? num(read) : shown, num(std::numeric_limits<double>::min()));
  }
  return std::nullopt;
}

std::string number_phrase(std::string_view unit) {
  return unit.empty() ? std::string("a number") : fmt::format("a number ({})", unit);
}

// For a string where a number is expected: the fix, written as the user would write it
// (`write --set vibration.frequency=100` for "100 Hz"): the string without the key's unit,
namespace {
// if what is left is a TOML number, so that the suggestion itself loads.
std::string number_hint(const Node& n, std::string_view k, const Value& x, std::string_view unit) {
  if (!x.is_string()) return {};
  std::string text = trim(x.as_string().str);
  const auto ends_with_unit = [&] {
    if (unit.empty() || text.size() < unit.size()) return false;
    return std::equal(unit.begin(), unit.end(), text.end() - static_cast<std::ptrdiff_t>(unit.size()),
                      [](char a, char b) { return std::tolower(static_cast<unsigned char>(a)) ==
                                                  std::tolower(static_cast<unsigned char>(b)); });
  };
  if (ends_with_unit()) text = trim(std::string_view(text).substr(0, text.size() - unit.size()));
  bool is_number = false;
  try {
    std::istringstream in("v = " + text + "\n");
    const Value doc = parse_toml(in, "hint");
    const Value& v = doc.as_table().at("v");
    is_number = doc.as_table().size() == 1 && (v.is_integer() || (v.is_floating() && std::isfinite(v.as_floating())));
  } catch (const std::exception&) {
  }
  const std::string in_unit = unit.empty() ? std::string() : fmt::format(" in {}", unit);
  if (!is_number) return fmt::format("; give a number{} without a unit", in_unit);
  const std::string key = n.key(k);
  if (n.rep->is_set(key) || x.location().file_name() == kSetSource)
    return fmt::format("; write --set {}={}", key, text);
  return fmt::format("; write {} = {} (a number{}, no quotes)", format_key(std::string(k)), text, in_unit);
}
}  // namespace


double number_value(const Node& n, std::string_view k, const Value& x, std::string_view unit) {
  double d = 0.0;
  if (x.is_floating()) {
    d = x.as_floating();
  } else if (x.is_integer()) {
    d = static_cast<double>(x.as_integer());
  } else {
    n.fail(k, fmt::format("expected {}, got {}{}", number_phrase(unit), describe(x), number_hint(n, k, x, unit)));
  }
  if (auto problem = number_problem(x)) n.fail(k, *problem);
  if (!std::isfinite(d)) n.fail(k, fmt::format("expected a finite number, got {}", num(d)));
  return d;
}

std::optional<double> opt_number(const Node& n, std::string_view k, std::string_view unit) {
  const Value* x = n.find(k);
  if (x == nullptr) return std::nullopt;
  return number_value(n, k, *x, unit);
}

double req_number(const Node& n, std::string_view k, std::string_view unit) {
  auto d = opt_number(n, k, unit);
  if (!d) n.fail(k, fmt::format("missing required key (expected {})", number_phrase(unit)));
  return *d;
}

double number_or(const Node& n, std::string_view k, std::string_view unit, double fallback) {
  if (auto d = opt_number(n, k, unit)) return *d;
  n.put_default(k, Value(fallback));
  return fallback;
}

// Range checks: `expected` completes "expected ..., got x".
void require(bool ok, const Node& n, std::string_view k, std::string_view expected, double got) {
  if (!ok) n.fail(k, fmt::format("expected {}, got {}", expected, num(got)));
}
double positive(const Node& n, std::string_view k, double x, std::string_view what) {
  require(x > 0.0, n, k, fmt::format("a positive {}", what), x);
  return x;
}
double non_negative(const Node& n, std::string_view k, double x, std::string_view what) {
  require(x >= 0.0, n, k, fmt::format("a non-negative {}", what), x);
  return x;
}
double restitution(const Node& n, std::string_view k, double e) {
  require(e > 0.0 && e <= 1.0, n, k, "a coefficient of restitution with 0 < e <= 1", e);
  return e;
}

std::optional<std::string> opt_string(const Node& n, std::string_view k) {
  const Value* x = n.find(k);
  if (x == nullptr) return std::nullopt;
  if (!x->is_string()) n.fail(k, fmt::format("expected a string, got {}", describe(*x)));
  return x->as_string().str;
}

std::string req_string(const Node& n, std::string_view k) {
  auto s = opt_string(n, k);
  if (!s) n.fail(k, "missing required key (expected a string)");
  return *s;
}

// An enumeration: one of `choices`, written back with its default when absent.
std::string choice(const Node& n, std::string_view k, const std::vector<std::string>& choices,
                   const std::string& fallback) {
  const Value* x = n.find(k);
  if (x == nullptr) {
    n.put_default(k, Value(fallback));
    return fallback;
  }
  if (!x->is_string())
    n.fail(k, fmt::format("expected one of {}, got {}", choices_text(choices), describe(*x)));
  const std::string s = x->as_string().str;
  if (std::find(choices.begin(), choices.end(), s) == choices.end()) {
    std::string reason = fmt::format("expected one of {}, got {}", choices_text(choices), quoted_string(s));
    if (auto guess = closest(s, choices)) reason += fmt::format("; did you mean {}?", quoted_string(*guess));
    n.fail(k, reason);
  }
  return s;
}


std::optional<bool> opt_bool(const Node& n, std::string_view k) {
  const Value* x = n.find(k);
  if (x == nullptr) return std::nullopt;
  if (!x->is_boolean()) n.fail(k, fmt::format("expected a boolean (true or false), got {}", describe(*x)));
  return x->as_boolean();
}

std::optional<Vec3> opt_vec3(const Node& n, std::string_view k, std::string_view unit) {
  const Value* x = n.find(k);
  if (x == nullptr) return std::nullopt;
  const std::string expected = fmt::format("an array of 3 numbers ({})", unit);
  if (!x->is_array()) n.fail(k, fmt::format("expected {}, got {}", expected, describe(*x)));
  const Array& a = x->as_array();
  if (a.size() != 3) n.fail(k, fmt::format("expected {}, got {}", expected, describe(*x)));
  double c[3] = {0.0, 0.0, 0.0};
  for (std::size_t i = 0; i < 3; ++i) {
    if (a[i].is_floating()) {
      c[i] = a[i].as_floating();
    } else if (a[i].is_integer()) {
      c[i] = static_cast<double>(a[i].as_integer());
    } else {
      n.fail(k, fmt::format("expected {}, got {} as element {}", expected, describe(a[i]), i));
    }
    if (auto problem = number_problem(a[i])) n.fail(k, fmt::format("{} (element {})", *problem, i));
    if (!std::isfinite(c[i]))
      n.fail(k, fmt::format("expected finite numbers, got {} as element {}", num(c[i]), i));
  }
  return Vec3{c[0], c[1], c[2]};
}

Vec3 req_vec3(const Node& n, std::string_view k, std::string_view unit) {
  auto v = opt_vec3(n, k, unit);
  if (!v) n.fail(k, fmt::format("missing required key (expected an array of 3 numbers ({}))", unit));
  return *v;
}

std::array<std::int64_t, 3> req_int3(const Node& n, std::string_view k) {
  const Value* x = n.find(k);
  const std::string expected = "an array of 3 integers";
  if (x == nullptr) n.fail(k, fmt::format("missing required key (expected {})", expected));
  if (!x->is_array()) n.fail(k, fmt::format("expected {}, got {}", expected, describe(*x)));
  const Array& a = x->as_array();
  if (a.size() != 3) n.fail(k, fmt::format("expected {}, got {}", expected, describe(*x)));
  std::array<std::int64_t, 3> out{};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!a[i].is_integer())
      n.fail(k, fmt::format("expected {}, got {} as element {}", expected, describe(a[i]), i));
    if (auto problem = number_problem(a[i])) n.fail(k, fmt::format("{} (element {})", *problem, i));
    out[i] = a[i].as_integer();
  }
  return out;
}

}  // namespace dem::scene_reader
