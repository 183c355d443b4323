// Scene file (TOML) -> validated dem::Scene. See docs/scene.md for the schema.
//
// Steps: check the text against the limits below (before toml11 sees it), parse it (toml11,
// tables kept in file order), apply the --set overrides to the document tree, check every
// key against the schema (unknown keys, tables that are not tables), then read and check
// every value into a Scene while writing each default into the tree, and finally
// serialize the tree (in schema order) as the resolved scene.
#include "dem/scene/scene_loader.hpp"
#include "dem/scene/initial_state.hpp"
#include "dem/scene/particle_file.hpp"

#include "dem/periodic_box.hpp"
#include "dem/random.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <iterator>
#include <limits>
#include <list>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <toml.hpp>
#include <tuple>
#include <utility>
#include <vector>

namespace dem {
namespace {

// ----------------------------------------------------------------------------------------
// An insertion-ordered map for toml11's Table template parameter, so that tables (and so
// the material indices) keep the order of appearance in the file. The entries live in a
// list, so that references to values stay valid while defaults are added (as with
// std::unordered_map, which toml11 uses by default); an index by key keeps look-ups
// logarithmic, so that a hostile table of 10^5 keys costs no more than reading it.
template <class K, class V>
class OrderedMap {
 public:
  using key_type = K;
  using mapped_type = V;
  using value_type = std::pair<K, V>;
  using container_type = std::list<value_type>;
  using iterator = typename container_type::iterator;
  using const_iterator = typename container_type::const_iterator;
  using size_type = std::size_t;

  OrderedMap() = default;
  template <class It>
  OrderedMap(It first, It last) {
    for (; first != last; ++first) insert(*first);
  }
  OrderedMap(std::initializer_list<value_type> list) {
    for (const auto& e : list) insert(e);
  }
  OrderedMap(const OrderedMap& other) : data_(other.data_) { reindex(); }
  OrderedMap& operator=(const OrderedMap& other) {
    if (this != &other) {
      data_ = other.data_;
      reindex();
    }
    return *this;
  }
  // Moving a std::list or std::map keeps iterators to its elements valid.
  OrderedMap(OrderedMap&&) noexcept = default;
  OrderedMap& operator=(OrderedMap&&) noexcept = default;
  ~OrderedMap() = default;

  iterator begin() noexcept { return data_.begin(); }
  iterator end() noexcept { return data_.end(); }
  const_iterator begin() const noexcept { return data_.begin(); }
  const_iterator end() const noexcept { return data_.end(); }
  const_iterator cbegin() const noexcept { return data_.begin(); }
  const_iterator cend() const noexcept { return data_.end(); }
  size_type size() const noexcept { return data_.size(); }
  bool empty() const noexcept { return data_.empty(); }
  void clear() noexcept {
    data_.clear();
    index_.clear();
  }

  iterator find(const K& k) {
    auto it = index_.find(k);
    return it == index_.end() ? data_.end() : it->second;
  }
  const_iterator find(const K& k) const {
    auto it = index_.find(k);
    return it == index_.end() ? data_.end() : const_iterator(it->second);
  }
  size_type count(const K& k) const { return index_.count(k); }
  bool contains(const K& k) const { return index_.count(k) != 0; }

  V& at(const K& k) {
    auto it = find(k);
    if (it == end()) throw std::out_of_range("OrderedMap::at: no such key");
    return it->second;
  }
  const V& at(const K& k) const {
    auto it = find(k);
    if (it == end()) throw std::out_of_range("OrderedMap::at: no such key");
    return it->second;
  }
  V& operator[](const K& k) { return emplace(k).first->second; }

  template <class KK, class... Args>
  std::pair<iterator, bool> emplace(KK&& k, Args&&... args) {
    auto it = find(k);
    if (it != end()) return {it, false};
    data_.emplace_back(std::piecewise_construct, std::forward_as_tuple(std::forward<KK>(k)),
                       std::forward_as_tuple(std::forward<Args>(args)...));
    const iterator last = std::prev(data_.end());
    index_.emplace(last->first, last);
    return {last, true};
  }
  template <class P>
  std::pair<iterator, bool> insert(const P& p) {
    return emplace(p.first, p.second);
  }

  size_type erase(const K& k) {
    auto it = index_.find(k);
    if (it == index_.end()) return 0;
    data_.erase(it->second);
    index_.erase(it);
    return 1;
  }

  friend bool operator==(const OrderedMap& a, const OrderedMap& b) {
    if (a.size() != b.size()) return false;
    for (const auto& e : a) {
      auto it = b.find(e.first);
      if (it == b.end() || !(it->second == e.second)) return false;
    }
    return true;
  }
  friend bool operator!=(const OrderedMap& a, const OrderedMap& b) { return !(a == b); }

 private:
  void reindex() {
    index_.clear();
    for (auto it = data_.begin(); it != data_.end(); ++it) index_.emplace(it->first, it);
  }

  container_type data_;
  std::map<K, iterator> index_;
};

using Value = toml::basic_value<toml::discard_comments, OrderedMap, std::vector>;
using Table = Value::table_type;
using Array = Value::array_type;

Value parse_toml(std::istream& in, const std::string& name) {
  return toml::parse<toml::discard_comments, OrderedMap, std::vector>(in, name);
}

// The source name given to --set snippets, so that errors can tell where a value came from.
constexpr const char* kSetSource = "--set";

// ----------------------------------------------------------------------------------------
// Limits (docs/scene.md, "Limits"). Within them any text is read in at most about 2 s and
// 150 MB (a real scene in milliseconds); beyond them a scene is refused before it is parsed
// or anything is allocated for it.

// The text. toml11 3.7 reads 0.6 to 2 MB/s and keeps up to 250 bytes per value: 1 MiB of
// the worst text costs 2 s and 150 MB. (An explicit list of 15 000 particles fits.)
constexpr std::size_t kMaxSceneBytes = std::size_t{1} << 20;
// toml11 recurses once per nested array or inline table, and a dotted key builds one table
// per part: deep nesting would overflow the stack. The schema needs 3 and 3.
constexpr std::size_t kMaxNesting = 16;
constexpr std::size_t kMaxKeyParts = 8;
// toml11 scans the whole line of every value it reads (for comments), so a line of n
// values costs n times its length; bounding n keeps reading linear in the size.
constexpr std::size_t kMaxValuesPerLine = 128;
// What a scene may ask for.
constexpr std::int64_t kMaxParticles = 10'000'000;  // lattice and list together
constexpr std::size_t kMaxMaterials = 64;
constexpr std::size_t kMaxNameBytes = 64;  // a material name
constexpr std::size_t kMaxDescriptionBytes = 4096;
constexpr double kMaxGridCells = 1e8;   // the neighbour cell grid at t = 0
constexpr double kMaxSeriesRows = 1e7;  // rows of /series over the run
constexpr double kMaxSnapshots = 1e5;   // snapshots over the run
constexpr double kMaxSteps = 1e12;      // steps of a fixed integrator.dt over the run

// ----------------------------------------------------------------------------------------
// Small helpers.

// `s` cut to at most `max_bytes` (at a UTF-8 character boundary) with "..." when cut.
std::string abbreviate(std::string_view s, std::size_t max_bytes) {
  if (s.size() <= max_bytes) return std::string(s);
  std::size_t cut = max_bytes;
  while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;
  return std::string(s.substr(0, cut)) + "...";
}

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
// differs by more than 2 cannot be that close, which keeps a long word cheap.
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

// ----------------------------------------------------------------------------------------
// The text, before toml11 reads it: UTF-8 without control characters, as TOML requires (a
// leading byte-order mark is skipped, as toml11 does), lines ending in LF or CRLF, and the
// nesting and per-line limits above. The scan follows TOML's strings and comments so that
// only brackets, braces and dots outside them count.

struct TextProblem {
  unsigned line = 0;
  unsigned column = 0;  // in characters, 1-based
  std::string reason;
};

// The length of the UTF-8 sequence that starts `s`, or 0 if it is not valid UTF-8
// (truncated, overlong, a surrogate, or above U+10FFFF).
std::size_t utf8_sequence_length(std::string_view s) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned>(static_cast<unsigned char>(s[i])); };
  const unsigned lead = byte(0);
  std::size_t length = 0;
  unsigned code_point = 0;
  unsigned smallest = 0;
  if (lead < 0x80) return 1;
  if ((lead & 0xE0) == 0xC0) {
    length = 2, code_point = lead & 0x1F, smallest = 0x80;
  } else if ((lead & 0xF0) == 0xE0) {
    length = 3, code_point = lead & 0x0F, smallest = 0x800;
  } else if ((lead & 0xF8) == 0xF0) {
    length = 4, code_point = lead & 0x07, smallest = 0x10000;
  } else {
    return 0;
  }
  if (s.size() < length) return 0;
  for (std::size_t i = 1; i < length; ++i) {
    if ((byte(i) & 0xC0) != 0x80) return 0;
    code_point = (code_point << 6) | (byte(i) & 0x3F);
  }
  if (code_point < smallest || code_point > 0x10FFFF || (code_point >= 0xD800 && code_point <= 0xDFFF))
    return 0;
  return length;
}

class TextCheck {
 public:
  explicit TextCheck(std::string_view text) : text_(text) {}

  std::optional<TextProblem> first_problem() {
    constexpr std::string_view kByteOrderMark = "\xEF\xBB\xBF";
    if (text_.substr(0, kByteOrderMark.size()) == kByteOrderMark) at_ = kByteOrderMark.size();
    while (at_ < text_.size() && !problem_) {
      const auto c = static_cast<unsigned char>(text_[at_]);
      if (c >= 0x80) {
        const std::size_t length = utf8_sequence_length(text_.substr(at_));
        if (length == 0) {
          fail(fmt::format("invalid UTF-8 (byte 0x{:02X}); a scene file is UTF-8 text", c));
          break;
        }
        escaped_ = false;  // a character that an escape in a string consumed
        at_ += length;
        ++column_;
      } else if (c == '\n') {
        end_line();
      } else if (c == '\r') {
        if (at_ + 1 < text_.size() && text_[at_ + 1] == '\n') {
          at_ += 1;  // CRLF: the LF ends the line
        } else {
          fail("a carriage return (U+000D) not followed by a line feed; lines end in LF or CRLF");
        }
      } else if ((c < 0x20 && c != '\t') || c == 0x7F) {
        fail(
            fmt::format("control character U+{:04X}{} in the text; TOML allows none but tab (a binary file?)",
                        static_cast<unsigned>(c), c == 0 ? " (NUL)" : ""));
      } else {
        const std::size_t consumed =
            in_ == In::code ? code(static_cast<char>(c)) : string_or_comment(static_cast<char>(c));
        at_ += consumed;  // ASCII: one column per byte
        column_ += static_cast<unsigned>(consumed);
      }
    }
    return problem_;
  }

 private:
  enum class In { code, comment, basic_string, literal_string, multiline_basic, multiline_literal };

  void fail(std::string reason) { problem_ = TextProblem{line_, column_, std::move(reason)}; }
  // How many times `c` repeats from here, counting up to `most` (bounded, so that a long run
  // of quotes costs no more than its length).
  std::size_t run_of(char c, std::size_t most) const {
    std::size_t n = 0;
    while (n < most && at_ + n < text_.size() && text_[at_ + n] == c) ++n;
    return n;
  }

  void end_line() {
    at_ += 1;
    line_ += 1;
    column_ = 1;
    values_on_line_ = 0;
    escaped_ = false;
    // Comments and single-line strings end here (toml11 refuses a string left open).
    if (in_ == In::comment || in_ == In::basic_string || in_ == In::literal_string) in_ = In::code;
    if (in_ != In::code) return;
    while (!open_.empty() && (open_.back() == '<' || open_.back() == '(')) open_.pop_back();  // open header
    if (open_.empty()) start_key();
  }
  void start_key() {
    in_key_ = true;
    key_parts_ = 1;
  }
  void count_value() {
    if (++values_on_line_ > kMaxValuesPerLine)
      fail(fmt::format("more than {} values on one line; put them on several lines", kMaxValuesPerLine));
  }
  void open_value(char kind) {
    count_value();
    if (nesting_ == kMaxNesting) {
      fail(fmt::format("arrays and inline tables nested more than {} deep", kMaxNesting));
      return;
    }
    open_.push_back(kind);
    ++nesting_;
    if (kind == '{') {
      start_key();
    } else {
      in_key_ = false;
    }
  }
  void close_value(char kind) {
    if (!open_.empty() && open_.back() == kind) {
      open_.pop_back();
      --nesting_;
    }
    in_key_ = false;
  }
  bool in_inline_table() const { return !open_.empty() && open_.back() == '{'; }

  // Outside strings and comments; returns the bytes consumed.
  std::size_t code(char c) {
    switch (c) {
      case '#':
        in_ = In::comment;
        return 1;
      case '"':
      case '\'': {
        const bool multiline = !in_key_ && run_of(c, 3) == 3;  // keys are single-line strings
        in_ = c == '"' ? (multiline ? In::multiline_basic : In::basic_string)
                       : (multiline ? In::multiline_literal : In::literal_string);
        return multiline ? 3 : 1;
      }
      case '[':
        if (in_key_ && open_.empty()) {  // a table header, [name] or [[name]]
          count_value();
          const bool array_of_tables = run_of('[', 2) == 2;
          open_.push_back(array_of_tables ? '(' : '<');
          return array_of_tables ? 2 : 1;
        }
        open_value('[');
        return 1;
      case ']':
        if (!open_.empty() && (open_.back() == '<' || open_.back() == '(')) {
          const bool array_of_tables = open_.back() == '(';
          open_.pop_back();
          in_key_ = false;
          return array_of_tables && run_of(']', 2) == 2 ? 2 : 1;
        }
        close_value('[');
        return 1;
      case '{':
        open_value('{');
        return 1;
      case '}':
        close_value('{');
        return 1;
      case '=':
        count_value();
        in_key_ = false;
        return 1;
      case ',':
        count_value();
        if (in_inline_table()) start_key();
        return 1;
      case '.':
        if (in_key_ && ++key_parts_ > kMaxKeyParts)
          fail(fmt::format("a dotted key of more than {} parts", kMaxKeyParts));
        return 1;
      default:
        return 1;
    }
  }

  // Inside a string or a comment; returns the bytes consumed.
  std::size_t string_or_comment(char c) {
    if (escaped_) {  // the character after a backslash
      escaped_ = false;
      return 1;
    }
    switch (in_) {
      case In::basic_string:
      case In::multiline_basic:
        if (c == '\\') {
          escaped_ = true;
        } else if (c == '"') {
          if (in_ == In::basic_string) {
            in_ = In::code;
          } else if (const std::size_t quotes = run_of('"', 5); quotes >= 3) {
            in_ = In::code;  // """ closes; up to two quotes more before it belong to the string
            return quotes;
          }
        }
        return 1;
      case In::literal_string:
        if (c == '\'') in_ = In::code;
        return 1;
      case In::multiline_literal:
        if (c == '\'') {
          if (const std::size_t quotes = run_of('\'', 5); quotes >= 3) {
            in_ = In::code;
            return quotes;
          }
        }
        return 1;
      case In::comment:
      case In::code:
        break;
    }
    return 1;
  }

  std::string_view text_;
  std::size_t at_ = 0;
  unsigned line_ = 1;
  unsigned column_ = 1;
  std::optional<TextProblem> problem_;
  In in_ = In::code;
  bool escaped_ = false;
  // What is open: '[' array, '{' inline table, '<' [table] header, '(' [[table]] header.
  std::vector<char> open_;
  std::size_t nesting_ = 0;  // arrays and inline tables open
  bool in_key_ = true;       // where a key stands: at a line start, in a header, after '{' or ','
  std::size_t key_parts_ = 1;
  std::size_t values_on_line_ = 0;
};

// Refuses text over the size limit, or that TextCheck finds a problem in, as a SceneError
// about `file` (and `key`, for a --set value).
void check_text(std::string_view text, const std::string& file, const std::string& key = "") {
  if (text.size() > kMaxSceneBytes) {
    throw SceneError(file, key,
                     fmt::format("{} bytes of text; a scene may have at most {} bytes ({} MiB)", text.size(),
                                 kMaxSceneBytes, kMaxSceneBytes >> 20));
  }
  if (auto problem = TextCheck(text).first_problem()) {
    throw SceneError(file, key, fmt::format("column {}: {}", problem->column, problem->reason),
                     problem->line);
  }
}

// toml11's message, fit to print: lines shortened (they quote the scene, whose lines may be
// long) and at most 20 of them.
std::string readable_toml_message(std::string_view message) {
  constexpr std::size_t kMaxLineBytes = 200;
  constexpr std::size_t kMaxLines = 20;
  std::string out;
  std::size_t lines = 0;
  while (!message.empty() && lines < kMaxLines) {
    const std::size_t end = std::min(message.find('\n'), message.size());
    if (lines > 0) out += '\n';
    out += abbreviate(message.substr(0, end), kMaxLineBytes);
    message.remove_prefix(std::min(end + 1, message.size()));
    ++lines;
  }
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

// ----------------------------------------------------------------------------------------
// The schema: every key a scene may have. Leaves are values (checked when read); tables,
// named tables ([materials.NAME]) and arrays of tables ([[particles.list]]) are checked
// structurally before anything is read, so an unknown key is always reported first.
struct Schema {
  struct Entry;  // a key and its schema
  enum class Kind { leaf, table, named_tables, array_of_tables };
  Kind kind = Kind::leaf;
  // For table: the keys. For named_tables and array_of_tables: the keys of each entry.
  // (A vector of a struct declared later: std::pair<std::string, Schema> would need Schema
  // complete here, which clang's libstdc++ checks.)
  std::vector<Entry> children;

  const Schema* child(std::string_view name) const;
  std::vector<std::string> names() const;
};

struct Schema::Entry {
  std::string key;
  Schema schema;
};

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

using Entries = std::vector<Schema::Entry>;
Schema leaf() { return {}; }
Schema table(Entries children) { return {Schema::Kind::table, std::move(children)}; }
Schema named_tables(Entries children) { return {Schema::Kind::named_tables, std::move(children)}; }
Schema array_of_tables(Entries children) { return {Schema::Kind::array_of_tables, std::move(children)}; }

const Schema& scene_schema() {
  static const Schema schema = table({
      {"description", leaf()},
      {"domain", table({{"x_length", leaf()}, {"y_length", leaf()}})},
      {"gravity", table({{"acceleration", leaf()}})},
      {"materials", named_tables({{"diameter", leaf()},
                                  {"density", leaf()},
                                  {"youngs_modulus", leaf()},
                                  {"poisson_ratio", leaf()},
                                  {"cohesive", leaf()},
                                  {"surface_energy", leaf()}})},
      {"contact", table({{"linear", table({{"stiffness", leaf()}, {"restitution", leaf()}})},
                         {"jkr", table({{"rupture", leaf()},
                                        {"damping", leaf()},
                                        {"restitution", leaf()},
                                        {"modulus_mixing", leaf()}})}})},
      {"walls", table({{"bottom", table({{"stiffness", leaf()}})}, {"top", table({{"z", leaf()}})}})},
      {"vibration", table({{"frequency", leaf()},
                           {"phi", leaf()},
                           {"amplitude", leaf()},
                           {"phase", leaf()},
                           {"offset", leaf()},
                           {"start", leaf()}})},
      {"particles",
       table(
           {{"lattice",
             table({{"counts", leaf()}, {"spacing", leaf()}, {"origin", leaf()}, {"material", leaf()},
                    {"jitter", leaf()}, {"speed", leaf()}, {"seed", leaf()}})},
            {"agglomerate", table({{"material", leaf()}, {"centre_index", leaf()}, {"centre", leaf()},
                                    {"radius", leaf()}, {"select", leaf()}, {"count", leaf()}})},
            {"list", array_of_tables({{"position", leaf()}, {"velocity", leaf()}, {"material", leaf()},
                                      {"prescribed", leaf()}})},
            {"from_file", leaf()},
            {"file_format", leaf()},
            {"type_materials", leaf()},
            {"from_run", leaf()},
            {"from_run_velocity", leaf()}})},
      {"integrator", table({{"kind", leaf()}, {"dt", leaf()}, {"max_dt", leaf()}, {"tolerance", leaf()},
                            {"min_dt", leaf()}})},
      {"neighbor", table({{"skin", leaf()}})},
      {"run", table({{"periods", leaf()}, {"time", leaf()}})},
      {"output", table({{"series_interval", leaf()}, {"snapshot_interval", leaf()}, {"checkpoint_interval", leaf()}})},
  });
  return schema;
}

// "unknown key" with the near match if there is one ("did you mean"), else the keys the
// table has, so that the message always shows what can be written there.
std::string unknown_key_reason(std::string_view word, const Schema& table, const std::string& table_path) {
  if (auto guess = closest(word, table.names()))
    return fmt::format("unknown key; did you mean `{}`?", join_key(table_path, *guess));
  std::string names;
  for (const std::string& name : table.names()) names += (names.empty() ? "" : ", ") + format_key(name);
  const std::string where = table_path.empty() ? std::string("the top level") : "[" + table_path + "]";
  return fmt::format("unknown key; {} has: {}", where, names);
}

// ----------------------------------------------------------------------------------------
// Error reporting: which file (the scene file, or "<file> (--set)"), which line.
class Reporter {
 public:
  explicit Reporter(std::string display) : display_(std::move(display)) {}

  const std::string& display() const { return display_; }
  std::string set_file() const { return display_ + " (" + kSetSource + ")"; }
  void mark_set(const std::string& key) { set_keys_.insert(key); }
  const std::set<std::string>& set_keys() const { return set_keys_; }

  // Whether `key` came from --set: set itself, or inside a table that --set created.
  bool is_set(std::string_view key) const {
    std::string_view prefix = key;
    while (!prefix.empty()) {
      if (set_keys_.count(std::string(prefix)) != 0) return true;
      const auto dot = prefix.rfind('.');
      prefix = dot == std::string_view::npos ? std::string_view{} : prefix.substr(0, dot);
    }
    return false;
  }

  // `at` is the value the error is about (or the table a missing key belongs in).
  [[noreturn]] void fail(const std::string& key, const Value* at, const std::string& reason) const {
    std::string file = display_;
    unsigned line = 0;
    if (is_set(key) || (at != nullptr && at->location().file_name() == kSetSource)) {
      file = set_file();
    } else if (at != nullptr && at->location().file_name() == display_) {
      line = static_cast<unsigned>(at->location().line());
    }
    throw SceneError(file, key, reason, line);
  }

  // A check that compares `key` (at `at`) with `others`: when `key` is not from --set but one
  // of `others` is, that one is blamed, so that a message caused by an override names the key
  // the user set. The reason names the keys compared.
  [[noreturn]] void fail_derived(const std::string& key, const Value* at, const std::vector<std::string>& others,
                                 const std::string& reason) const {
    if (!is_set(key)) {
      for (const std::string& other : others)
        if (is_set(other)) fail(other, nullptr, reason);
    }
    fail(key, at, reason);
  }

 private:
  std::string display_;
  std::set<std::string> set_keys_;  // keys written or created by --set
};

// ----------------------------------------------------------------------------------------
// --set overrides.

std::string trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t");
  return std::string(s.substr(first, last - first + 1));
}

// Checks `parts` against the schema; refuses unknown keys and the entries of [[particles.list]].
void check_override_key(const std::vector<std::string>& parts, const std::string& key, const Reporter& rep) {
  const Schema* node = &scene_schema();
  std::string path;
  bool expect_name = false;  // inside [materials]: the next part is a material name
  for (const std::string& part : parts) {
    if (expect_name) {
      path = join_key(path, part);
      expect_name = false;
      continue;  // node stays the named_tables node, whose children are the entry keys
    }
    if (node->kind == Schema::Kind::leaf) {
      throw SceneError(rep.set_file(), key, fmt::format("unknown key (`{}` is a value, not a table)", path));
    }
    if (node->kind == Schema::Kind::array_of_tables) {
      throw SceneError(rep.set_file(), key,
                       fmt::format("entries of [[{}]] cannot be set with --set; edit the scene file", path));
    }
    const Schema* child = node->child(part);
    if (child == nullptr) throw SceneError(rep.set_file(), key, unknown_key_reason(part, *node, path));
    path = join_key(path, part);
    node = child;
    if (node->kind == Schema::Kind::named_tables) expect_name = true;
  }
  if (node->kind == Schema::Kind::array_of_tables) {
    throw SceneError(rep.set_file(), key,
                     fmt::format("entries of [[{}]] cannot be set with --set; edit the scene file", path));
  }
}

void apply_override(Value& root, const std::string& text, Reporter& rep) {
  const auto eq = text.find('=');
  if (eq == std::string::npos) {
    throw SceneError(rep.set_file(), "",
                     fmt::format("malformed override `{}`: expected dotted.key=value", text));
  }
  const std::string key = trim(std::string_view(text).substr(0, eq));
  const std::string value_text = trim(std::string_view(text).substr(eq + 1));
  std::vector<std::string> parts;
  {
    std::size_t start = 0;
    while (true) {
      const auto dot = key.find('.', start);
      parts.push_back(key.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
      if (dot == std::string::npos) break;
      start = dot + 1;
    }
  }
  for (const auto& p : parts) {
    if (!is_bare_key(p)) {
      throw SceneError(rep.set_file(), key,
                       fmt::format("malformed override `{}`: the key must be dotted bare keys "
                                   "(letters, digits, `_`, `-`)",
                                   text));
    }
  }
  check_override_key(parts, key, rep);

  // The value: a TOML value, or else a bare word taken as a string.
  Value value;
  const std::string snippet = "v = " + value_text + "\n";
  if (snippet.size() > kMaxSceneBytes) {
    throw SceneError(rep.set_file(), key,
                     fmt::format("a value of {} bytes; at most {}", value_text.size(), kMaxSceneBytes));
  }
  if (auto problem = TextCheck(snippet).first_problem()) {
    throw SceneError(rep.set_file(), key,
                     fmt::format("cannot read `{}`: {}", abbreviate(value_text, 40), problem->reason));
  }
  try {
    std::istringstream in(snippet);
    Value doc = parse_toml(in, kSetSource);
    if (!doc.is_table() || doc.as_table().size() != 1 || !doc.contains("v")) {
      throw SceneError(rep.set_file(), key, fmt::format("malformed value `{}`", value_text));
    }
    value = doc.as_table().at("v");
  } catch (const toml::exception&) {
    // Not TOML: a string (a path, `100 Hz`), unless it begins as a TOML string, array or
    // inline table does, where the user meant TOML and a string would hide the mistake.
    if (value_text.empty() || std::string_view("\"'[{").find(value_text.front()) != std::string_view::npos) {
      throw SceneError(rep.set_file(), key,
                       fmt::format("cannot read `{}` as a TOML value (it begins as a string, array or "
                                   "inline table but is not one)",
                                   abbreviate(value_text, 40)));
    }
    value = Value(value_text);
  }

  // Into the tree, creating the tables on the way.
  Value* cur = &root;
  std::string path;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    path = join_key(path, parts[i]);
    Table& t = cur->as_table();
    if (!t.contains(parts[i])) {
      t[parts[i]] = Value(Table{});
      rep.mark_set(path);
    }
    Value& next = t[parts[i]];
    if (!next.is_table()) rep.fail(path, &next, fmt::format("expected a table, got {}", describe(next)));
    cur = &next;
  }
  cur->as_table()[parts.back()] = value;
  rep.mark_set(key);
  // run.periods and run.time each set the end time: an override of one replaces the file's
  // other (both in the file, or both from --set, stay a contradiction).
  if (key == "run.time" || key == "run.periods") {
    const std::string other = key == "run.time" ? "periods" : "time";
    if (!rep.is_set("run." + other)) cur->as_table().erase(other);
  }
}

// ----------------------------------------------------------------------------------------
// Structure pass: unknown keys and tables that are not tables.

void check_structure(const Value& v, const Schema& schema, const std::string& path, const Reporter& rep);

void check_table_keys(const Value& v, const Schema& schema, const std::string& path, const Reporter& rep) {
  for (const auto& [k, child] : v.as_table()) {
    const std::string key = join_key(path, k);
    const Schema* s = schema.child(k);
    if (s == nullptr) rep.fail(key, &child, unknown_key_reason(k, schema, path));
    check_structure(child, *s, key, rep);
  }
}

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
// Reading values. A Node is a table of the document with its dotted path; the readers
// check type, finiteness and range, and write defaults back into the table.

struct Node {
  Reporter* rep;
  Value* v;  // a table
  std::string path;

  std::string key(std::string_view k) const { return join_key(path, k); }
  Value* find(std::string_view k) const {
    Table& t = v->as_table();
    auto it = t.find(std::string(k));
    return it == t.end() ? nullptr : &it->second;
  }
  bool has(std::string_view k) const { return find(k) != nullptr; }
  const Value* self_location() const { return path.empty() ? nullptr : v; }

  // An error about key k: at its value if present, else at this table.
  [[noreturn]] void fail(std::string_view k, const std::string& reason) const {
    const Value* at = find(k);
    rep->fail(key(k), at != nullptr ? at : self_location(), reason);
  }
  [[noreturn]] void fail_self(const std::string& reason) const { rep->fail(path, self_location(), reason); }
  // An error from comparing key k with `others` (full dotted keys): Reporter::fail_derived.
  [[noreturn]] void fail_derived(std::string_view k, const std::vector<std::string>& others,
                                 const std::string& reason) const {
    const Value* at = find(k);
    rep->fail_derived(key(k), at != nullptr ? at : self_location(), others, reason);
  }

  void put_default(std::string_view k, Value value) const {
    if (!has(k)) v->as_table()[std::string(k)] = std::move(value);
  }

  std::optional<Node> table(std::string_view k) const {
    Value* x = find(k);
    if (x == nullptr) return std::nullopt;
    return Node{rep, x, key(k)};  // the structure pass made sure it is a table
  }
  Node required_table(std::string_view k) const {
    auto t = table(k);
    if (!t) rep->fail(key(k), self_location(), fmt::format("missing required table [{}]", key(k)));
    return *t;
  }
  Node ensure_table(std::string_view k) const {
    if (!has(k)) v->as_table()[std::string(k)] = Value(Table{});
    return *table(k);
  }
};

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

std::string choices_text(const std::vector<std::string>& choices) {
  std::string out;
  for (std::size_t i = 0; i < choices.size(); ++i) {
    if (i > 0) out += i + 1 == choices.size() ? " or " : ", ";
    out += quoted_string(choices[i]);
  }
  return out;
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

// particles.agglomerate.select and count: with select = "nearest", the `count` particles
// (default: the `selected` ones the radius chose) nearest the centre particle, out of the
// `available` of the lattice or the file (`of_what`); `limit_keys` are blamed for the limit
// when they were set. Applied by select_nearest_agglomerate() once the initial state is known.
std::optional<Scene::NearestAgglomerate> read_nearest_selection(const Node& agg, std::uint32_t centre_id,
                                                                std::size_t selected, std::size_t available,
                                                                const std::string& of_what,
                                                                const std::vector<std::string>& limit_keys,
                                                                std::uint32_t agglomerate_material,
                                                                std::uint32_t other_material) {
  if (choice(agg, "select", {"radius", "nearest"}, "radius") != "nearest") {
    if (agg.has("count"))
      agg.fail_derived("count", {agg.key("select")},
                       "particles.agglomerate.count goes with select = \"nearest\"; with select = \"radius\" the "
                       "radius decides");
    return std::nullopt;
  }
  Scene::NearestAgglomerate sel;
  sel.centre_id = centre_id;
  sel.count = selected;
  if (const Value* x = agg.find("count")) {
    if (!x->is_integer() || x->as_integer() < 2 || x->as_integer() > static_cast<std::int64_t>(available))
      agg.fail_derived("count", limit_keys,
                       fmt::format("expected an integer from 2 to the {} {} particles, got {}", of_what, available,
                                   describe(*x)));
    sel.count = static_cast<std::size_t>(x->as_integer());
  } else {
    agg.put_default("count", Value(static_cast<std::int64_t>(sel.count)));
  }
  sel.material = agglomerate_material;
  sel.other_material = other_material;
  return sel;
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

// ----------------------------------------------------------------------------------------
// The scene.

struct Loaded {
  Scene scene;
  std::map<std::string, std::string> comments;  // dotted key -> comment for the resolved text
};

std::uint32_t material_ref(const Node& n, std::string_view k, const std::vector<Material>& materials) {
  const std::string name = req_string(n, k);
  std::vector<std::string> names;
  for (std::size_t i = 0; i < materials.size(); ++i) {
    if (materials[i].name == name) return static_cast<std::uint32_t>(i);
    names.push_back(materials[i].name);
  }
  std::string reason = fmt::format("unknown material {}", quoted_string(name));
  if (auto guess = closest(name, names)) reason += fmt::format("; did you mean {}?", quoted_string(*guess));
  reason += fmt::format(" (materials: {})", choices_text(names));
  n.fail(k, reason);
}

Material read_material(const Node& m, const std::string& name) {
  Material mat;
  mat.name = name;
  mat.diameter_m = positive(m, "diameter", req_number(m, "diameter", "m"), "length in m");
  mat.density_kg_per_m3 = positive(m, "density", req_number(m, "density", "kg/m^3"), "density in kg/m^3");
  if (!std::isnormal(mat.mass_kg())) {
    m.fail_derived("diameter", {m.key("density")},
           fmt::format("the particle mass, density * pi d^3 / 6 = {} kg, is not a usable number (it "
                       "over- or underflows a double)",
                       num(mat.mass_kg())));
  }
  mat.cohesive = opt_bool(m, "cohesive").value_or(false);
  m.put_default("cohesive", Value(mat.cohesive));
  const auto youngs = opt_number(m, "youngs_modulus", "Pa");
  const auto poisson = opt_number(m, "poisson_ratio", "");
  const auto gamma = opt_number(m, "surface_energy", "J/m^2");
  if (youngs) mat.youngs_modulus_pa = positive(m, "youngs_modulus", *youngs, "Young's modulus in Pa");
  if (poisson) {
    require(*poisson > -1.0 && *poisson < 0.5, m, "poisson_ratio", "a Poisson ratio with -1 < nu < 0.5",
            *poisson);
    mat.poisson_ratio = *poisson;
  }
  if (mat.cohesive) {
    if (!youngs)
      m.fail("youngs_modulus", "missing: required when cohesive = true (Young's modulus in Pa, > 0)");
    if (!poisson) m.fail("poisson_ratio", "missing: required when cohesive = true (-1 < nu < 0.5)");
    if (!gamma) m.fail("surface_energy", "missing: required when cohesive = true (J/m^2, > 0)");
    mat.surface_energy_j_per_m2 = positive(m, "surface_energy", *gamma, "surface energy in J/m^2");
  } else if (gamma) {
    m.fail_derived("surface_energy", {m.key("cohesive")},
           "given on a material that is not cohesive, where it would be unused; "
           "set cohesive = true or remove it");
  }
  return mat;
}

// The dotted keys `fields` of material `name`: what a derived check compares with.
std::vector<std::string> material_keys(const std::string& name, std::initializer_list<const char*> fields) {
  std::vector<std::string> keys;
  for (const char* f : fields) keys.push_back(join_key(join_key("materials", name), f));
  return keys;
}

std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

Loaded build_scene(Value& root, Reporter& rep) {
  Loaded out;
  Scene& s = out.scene;
  const Node top{&rep, &root, ""};

  if (top.has("description")) {
    const std::string description = req_string(top, "description");
    if (description.size() > kMaxDescriptionBytes) {
      top.fail("description",
               fmt::format("{} bytes; a description may have at most {} (it is stored with every output)",
                           description.size(), kMaxDescriptionBytes));
    }
  }

  // [domain]
  const Node domain = top.required_table("domain");
  s.x_length_m = positive(domain, "x_length", req_number(domain, "x_length", "m"), "length in m");
  s.y_length_m = positive(domain, "y_length", req_number(domain, "y_length", "m"), "length in m");

  // [gravity]
  if (auto g = top.table("gravity")) {
    s.gravity_m_per_s2 =
        non_negative(*g, "acceleration", req_number(*g, "acceleration", "m/s^2"), "acceleration in m/s^2");
  }

  // [materials.NAME], in file order
  const Node materials = top.required_table("materials");
  if (materials.v->as_table().empty())
    materials.fail_self("at least one material [materials.NAME] is required");
  if (materials.v->as_table().size() > kMaxMaterials) {
    materials.fail_self(fmt::format("{} materials; a scene may have at most {}",
                                    materials.v->as_table().size(), kMaxMaterials));
  }
  for (auto& [name, value] : materials.v->as_table()) {
    // Names appear in messages and in the output: short, and without control characters.
    const bool control = std::any_of(
        name.begin(), name.end(), [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; });
    if (name.empty() || name.size() > kMaxNameBytes || control) {
      rep.fail(
          materials.key(name), &value,
          fmt::format("a material name must have 1 to {} bytes and no control characters", kMaxNameBytes));
    }
    s.materials.push_back(read_material(Node{&rep, &value, materials.key(name)}, name));
  }
  const Material* cohesive = s.cohesive_material();
  std::vector<std::string> cohesive_flags;  // materials.NAME.cohesive of every material
  for (const Material& m : s.materials) cohesive_flags.push_back(material_keys(m.name, {"cohesive"}).front());

  // [contact]
  const Node contact = top.required_table("contact");
  const Node linear = contact.required_table("linear");
  s.linear.stiffness_n_per_m =
      positive(linear, "stiffness", req_number(linear, "stiffness", "N/m"), "stiffness in N/m");
  s.linear.restitution = restitution(linear, "restitution", req_number(linear, "restitution", ""));

  if (auto jkr = contact.table("jkr")) {
    if (cohesive == nullptr) {
      rep.fail_derived(jkr->path, jkr->v, cohesive_flags,
          "[contact.jkr] is given but no material is cohesive; remove it or set cohesive = true on a "
          "material");
    }
    JkrContactSettings j;
    j.rupture = choice(*jkr, "rupture", {"force_minimum", "fixed_grip"}, "force_minimum") == "fixed_grip"
                    ? RuptureCriterion::fixed_grip
                    : RuptureCriterion::force_minimum;
    j.damping =
        choice(*jkr, "damping", {"tsuji", "none"}, "tsuji") == "none" ? JkrDamping::none : JkrDamping::tsuji;
    if (j.damping == JkrDamping::tsuji) {
      j.restitution = restitution(*jkr, "restitution", number_or(*jkr, "restitution", "", 0.9));
    } else if (jkr->has("restitution")) {
      jkr->fail_derived(
          "restitution", {jkr->key("damping")},
          "given with damping = \"none\", where it would be unused; remove it or use damping = \"tsuji\"");
    }
    const std::string mixing = choice(*jkr, "modulus_mixing", {"standard", "paper_text"}, "standard");
    j.modulus_mixing = mixing == "paper_text" ? ModulusMixing::paper_text : ModulusMixing::standard;
    if (j.modulus_mixing == ModulusMixing::paper_text) {
      for (const Material& m : s.materials) {
        if (m.cohesive && (m.youngs_modulus_pa != cohesive->youngs_modulus_pa ||
                           m.poisson_ratio != cohesive->poisson_ratio)) {
          jkr->fail_derived(
              "modulus_mixing",
              joined(material_keys(cohesive->name, {"youngs_modulus", "poisson_ratio"}),
                     material_keys(m.name, {"youngs_modulus", "poisson_ratio"})),
              fmt::format("\"paper_text\" needs all cohesive materials to have equal youngs_modulus and "
                          "poisson_ratio, but {} and {} differ; use \"standard\"",
                          quoted_string(cohesive->name), quoted_string(m.name)));
        }
      }
    }
    s.jkr = j;
  } else if (cohesive != nullptr) {
    rep.fail_derived(contact.key("jkr"), contact.v, material_keys(cohesive->name, {"cohesive"}),
             fmt::format("missing: material {} is cohesive, so the scene needs [contact.jkr]",
                         quoted_string(cohesive->name)));
  }

  // [walls]
  if (auto walls = top.table("walls")) {
    if (auto bottom = walls->table("bottom")) {
      BottomWallSettings b;
      b.stiffness_n_per_m =
          positive(*bottom, "stiffness", number_or(*bottom, "stiffness", "N/m", s.linear.stiffness_n_per_m),
                   "stiffness in N/m");
      s.bottom_wall = b;
    }
    if (auto topw = walls->table("top")) {
      s.top_wall = TopWallSettings{positive(*topw, "z", req_number(*topw, "z", "m"), "height in m")};
    }
  }

  // [vibration]
  if (auto vib = top.table("vibration")) {
    if (!s.bottom_wall)
      vib->fail_self("[vibration] moves the bottom wall, but the scene has no [walls.bottom]");
    VibrationSettings v;
    v.frequency_hz = positive(*vib, "frequency", req_number(*vib, "frequency", "Hz"), "frequency in Hz");
    const auto phi = opt_number(*vib, "phi", "");
    const auto amplitude = opt_number(*vib, "amplitude", "m");
    if (phi && amplitude) {
      vib->fail_derived("amplitude", {vib->key("phi")},
                "vibration.phi and vibration.amplitude are both given; give exactly one of them");
    }
    if (!phi && !amplitude)
      vib->fail_self("give exactly one of vibration.phi (energy ratio) or vibration.amplitude (m)");
    if (phi) {
      non_negative(*vib, "phi", *phi, "energy ratio");
      if (cohesive == nullptr) {
        vib->fail_derived("phi", cohesive_flags,
                  "phi is defined by the cohesive material's d, gamma and m, but no material is cohesive; "
                  "give vibration.amplitude instead");
      }
      const double d = cohesive->diameter_m;
      const double scale = std::numbers::pi * d * d * cohesive->surface_energy_j_per_m2 / cohesive->mass_kg();
      v.phi = *phi;
      v.amplitude_m = std::sqrt(*phi * scale) / (2.0 * std::numbers::pi * v.frequency_hz);
      if (!std::isfinite(v.amplitude_m)) {
        vib->fail_derived("phi",
                  joined({vib->key("frequency")},
                         material_keys(cohesive->name, {"diameter", "density", "surface_energy"})),
                  fmt::format("gives an amplitude A = sqrt(phi pi d^2 gamma / m) / (2 pi f) = {} m, not a "
                              "usable number",
                              num(v.amplitude_m)));
      }
      out.comments[vib->key("phi")] =
          fmt::format("derived amplitude A = {:.6g} m (from material {}; not read back)", v.amplitude_m,
                      quoted_string(cohesive->name));
    } else {
      v.amplitude_m = non_negative(*vib, "amplitude", *amplitude, "amplitude in m");
    }
    // start = "rest": the wall starts at rest at its lowest point, z_w(0) = 0, and never goes
    // below it (phase -pi/2, offset A); "moving": offset + A sin(2 pi f t + phase) as given.
    if (choice(*vib, "start", {"moving", "rest"}, "moving") == "rest") {
      for (const char* k : {"phase", "offset"})
        if (vib->has(k))
          vib->fail_derived(
              k, {vib->key("start")},
              fmt::format("vibration.start = \"rest\" sets the phase (-pi/2) and the offset (the amplitude); "
                          "give no vibration.{} with it",
                          k));
      v.phase_rad = -0.5 * std::numbers::pi;
      v.offset_m = v.amplitude_m;
    } else {
      v.phase_rad = number_or(*vib, "phase", "rad", 0.0);
      v.offset_m = number_or(*vib, "offset", "m", 0.0);
    }
    s.vibration = v;
  }
  // The keys that place the bottom wall: compared with the top wall and the particles.
  std::vector<std::string> wall_keys;
  if (s.vibration) {
    for (const char* k : {"frequency", "phi", "amplitude", "phase", "offset", "start"})
      wall_keys.push_back(join_key("vibration", k));
    if (s.vibration->phi)
      wall_keys = joined(wall_keys, material_keys(cohesive->name, {"diameter", "density", "surface_energy"}));
  }
  const double wall_z0 =
      s.vibration ? s.vibration->offset_m + s.vibration->amplitude_m * std::sin(s.vibration->phase_rad) : 0.0;
  if (s.top_wall && s.bottom_wall) {
    const double highest = s.vibration ? s.vibration->offset_m + s.vibration->amplitude_m : 0.0;
    auto walls = top.table("walls");
    const Node topw = *walls->table("top");
    if (!(s.top_wall->z_m > highest)) {
      topw.fail_derived("z", wall_keys,
                        fmt::format("expected a height above the highest bottom wall position {} m (vibration.offset + "
                                    "amplitude), got walls.top.z = {}",
                                    num(highest), num(s.top_wall->z_m)));
    }
  }

  // [particles]
  const Node particles = top.required_table("particles");
  // Checks one particle against the box and the walls; `k` names what placed it (and
  // `placing`, the other keys that did, e.g. the lattice's counts and spacing) and who()
  // describes the particle (called only for a message).
  auto check_particle = [&](const ParticleSpec& p, const Node& n, std::string_view k,
                            const std::vector<std::string>& placing, const auto& who) {
    const Material& material = s.materials[p.material];
    const double radius = material.radius_m();
    const Vec3& x = p.position_m;
    if (!(x.x >= 0.0 && x.x < s.x_length_m)) {
      n.fail_derived(k, joined(placing, {"domain.x_length"}),
                     fmt::format("{} at x = {} m is outside the box: need 0 <= x < domain.x_length = {} m", who(),
                                 num(x.x), num(s.x_length_m)));
    }
    if (!(x.y >= 0.0 && x.y < s.y_length_m)) {
      n.fail_derived(k, joined(placing, {"domain.y_length"}),
                     fmt::format("{} at y = {} m is outside the box: need 0 <= y < domain.y_length = {} m", who(),
                                 num(x.y), num(s.y_length_m)));
    }
    if (s.bottom_wall && !(x.z > wall_z0)) {
      n.fail_derived(k, joined(placing, wall_keys),
                     fmt::format("{} at z = {} m is not above the bottom wall at z_w(0) = {} m", who(), num(x.z),
                                 num(wall_z0)));
    }
    if (s.top_wall && !(x.z + radius <= s.top_wall->z_m)) {
      n.fail_derived(k, joined(joined(placing, {"walls.top.z"}), material_keys(material.name, {"diameter"})),
                     fmt::format("{} at z = {} m with radius {} m reaches above the top wall at walls.top.z = {} m",
                                 who(), num(x.z), num(radius), num(s.top_wall->z_m)));
    }
  };

  // The particle count is checked before anything is allocated for the particles.
  Value* const list = particles.find("list");
  const auto list_count = static_cast<std::int64_t>(list != nullptr ? list->as_array().size() : 0);
  if (list_count > kMaxParticles) {
    particles.fail(
        "list", fmt::format("{} entries; a scene may have at most {} particles", list_count, kMaxParticles));
  }
  // particles.from_file: every particle from a CSV table or a LAMMPS data file, instead of a
  // lattice and a list. dem/scene/particle_file.hpp reads the file; here it is checked
  // against the scene as the list is.
  const auto from_file = opt_string(particles, "from_file");
  std::string from_file_path;  // absolute
  if (from_file) {
    if (from_file->empty())
      particles.fail("from_file", "expected the path of a particle file (CSV or LAMMPS data), got an empty string");
    for (const char* k : {"lattice", "list"}) {
      if (particles.has(k)) {
        particles.fail("from_file", fmt::format("particles.from_file gives all the particles; give no {} with it",
                                                std::string_view(k) == "lattice" ? "[particles.lattice]"
                                                                                 : "[[particles.list]]"));
      }
    }
    // Relative to the scene file's folder, so that a scene and its bed travel together. The
    // resolved scene holds the absolute path, which a resumed run reads again.
    std::filesystem::path path(*from_file);
    if (path.is_relative()) path = std::filesystem::path(rep.display()).parent_path() / path;
    path = std::filesystem::absolute(path).lexically_normal();
    from_file_path = path.string();  // written into the tree at the end, so that errors keep the line
    const auto implied = format_from_extension(*from_file);
    if (!implied && !particles.has("file_format")) {
      particles.fail("from_file",
                     fmt::format("cannot tell the format of {} from its extension (.csv: CSV; .data, .lmp, .dat: "
                                 "LAMMPS data): give particles.file_format",
                                 shown_string(*from_file)));
    }
    ParticleFileRequest request;
    request.path = path.string();
    request.max_particles = static_cast<std::size_t>(kMaxParticles);
    const bool csv = choice(particles, "file_format", {"csv", "lammps-data"},
                            implied == ParticleFileFormat::csv ? "csv" : "lammps-data") == "csv";
    request.format = csv ? ParticleFileFormat::csv : ParticleFileFormat::lammps_data;
    if (const Value* t = particles.find("type_materials")) {
      if (csv)
        particles.fail_derived("type_materials", {particles.key("file_format")},
                               "maps LAMMPS atom types to materials; it goes with file_format = \"lammps-data\"");
      if (!t->is_array() || t->as_array().empty())
        particles.fail("type_materials", fmt::format("expected an array of material names (type 1 first), got {}",
                                                     describe(*t)));
      for (const Value& name : t->as_array()) {
        const auto m = std::find_if(s.materials.begin(), s.materials.end(), [&](const Material& x) {
          return name.is_string() && x.name == name.as_string().str;
        });
        if (m == s.materials.end()) {
          particles.fail("type_materials", fmt::format("expected material names, got {} (materials: {})",
                                                       describe(name), [&] {
                                                         std::vector<std::string> names;
                                                         for (const Material& x : s.materials) names.push_back(x.name);
                                                         return choices_text(names);
                                                       }()));
        }
        request.type_materials.push_back(static_cast<std::uint32_t>(m - s.materials.begin()));
      }
    } else {
      for (std::uint32_t m = 0; m < s.materials.size(); ++m) request.type_materials.push_back(m);  // scene order
    }
    ImportedParticles imported;
    try {
      imported = read_particle_file(request, s.materials);
    } catch (const ParticleFileError& e) {
      particles.fail("from_file", e.what());
    }
    // A LAMMPS box must be the scene's periodic box, [0, x_length) x [0, y_length).
    const auto check_extent = [&](const std::optional<ImportedParticles::Extent>& e, char axis, double length) {
      if (!e) return;
      if (!(std::abs(e->lo) <= 1e-9 * length && std::abs(e->hi - e->lo - length) <= 1e-9 * length)) {
        particles.fail_derived(
            "from_file", {fmt::format("domain.{}_length", axis)},
            fmt::format("{}:{}: the data file's box {}lo {}hi = {} {} m is not the scene's periodic box 0 "
                        "domain.{}_length = {} m (within a relative 1e-9)",
                        request.path, e->line, axis, axis, num(e->lo), num(e->hi), axis, num(length)));
      }
    };
    check_extent(imported.x_box, 'x', s.x_length_m);
    check_extent(imported.y_box, 'y', s.y_length_m);
    s.particles = std::move(imported.particles);
    for (std::size_t k = 0; k < s.particles.size(); ++k) {
      check_particle(s.particles[k], particles, "from_file", {}, [&] {
        return fmt::format("{}:{}: particle {}", request.path, imported.lines[k], k);
      });
    }

    // The agglomerate among imported particles: centred on the particle nearest
    // particles.agglomerate.centre, the particles of that particle's material within the radius
    // (minimum image), or the `count` nearest (select = "nearest").
    if (auto agg = particles.table("agglomerate")) {
      const std::uint32_t agg_material = material_ref(*agg, "material", s.materials);
      if (!s.materials[agg_material].cohesive) {
        agg->fail_derived("material", material_keys(s.materials[agg_material].name, {"cohesive"}),
                          fmt::format("material {} is not cohesive; the agglomerate needs a material with "
                                      "cohesive = true",
                                      quoted_string(s.materials[agg_material].name)));
      }
      if (agg->has("centre_index")) {
        agg->fail("centre_index", "is a lattice index; with particles.from_file give particles.agglomerate.centre "
                                  "(m): the particle nearest it is the centre");
      }
      const Vec3 centre = req_vec3(*agg, "centre", "m");
      const double radius = positive(*agg, "radius", req_number(*agg, "radius", "m"), "length in m");
      const auto distance = [&](const Vec3& a, const Vec3& b) {
        return norm(minimum_image(a - b, s.x_length_m, s.y_length_m));
      };
      std::uint32_t centre_id = 0;
      for (std::uint32_t i = 1; i < s.particles.size(); ++i) {
        if (distance(s.particles[i].position_m, centre) < distance(s.particles[centre_id].position_m, centre))
          centre_id = i;
      }
      const std::uint32_t bed_material = s.particles[centre_id].material;
      const Vec3 centre_position = s.particles[centre_id].position_m;
      std::size_t selected = 0;
      for (ParticleSpec& p : s.particles) {
        if (p.material == bed_material && distance(p.position_m, centre_position) <= radius * (1.0 + 1e-9)) {
          p.material = agg_material;
          ++selected;
        }
      }
      s.agglomerate_nearest = read_nearest_selection(*agg, centre_id, selected, s.particles.size(), "file's", {},
                                                     agg_material, bed_material);
    }
  } else {
    for (const char* k : {"file_format", "type_materials"})
      if (particles.has(k)) particles.fail(k, "goes with particles.from_file, which is not given");
  }

  auto lattice = particles.table("lattice");
  if (lattice) {
    const auto counts = req_int3(*lattice, "counts");
    for (const auto c : counts) {
      if (c < 1) lattice->fail("counts", fmt::format("expected integers >= 1, got {}", c));
    }
    // Divisions, not products, so that nothing overflows on the way.
    const std::int64_t room = kMaxParticles - list_count;
    if (counts[0] > room / counts[1] || counts[0] * counts[1] > room / counts[2]) {
      const double lattice_count = static_cast<double>(counts[0]) * static_cast<double>(counts[1]) *
                                   static_cast<double>(counts[2]);  // only for the message
      lattice->fail("counts",
                    fmt::format("[{}, {}, {}] is {:.4g} particles{}; a scene may have at most {}", counts[0],
                                counts[1], counts[2], lattice_count,
                                list_count > 0 ? fmt::format(", and particles.list adds {}", list_count) : "",
                                kMaxParticles));
    }
    const double spacing = positive(*lattice, "spacing", req_number(*lattice, "spacing", "m"), "length in m");
    const Vec3 origin = req_vec3(*lattice, "origin", "m");
    const std::uint32_t material = material_ref(*lattice, "material", s.materials);
    const auto nx = static_cast<std::size_t>(counts[0]);
    const auto ny = static_cast<std::size_t>(counts[1]);
    const auto nz = static_cast<std::size_t>(counts[2]);
    // Optional randomisation, reproducible from the seed: each coordinate displaced
    // uniformly within +-jitter, each velocity of magnitude `speed` in a uniformly random
    // direction (dem/random.hpp: SplitMix64, fixed algorithm, the same on every platform).
    const double jitter = non_negative(*lattice, "jitter", number_or(*lattice, "jitter", "m", 0.0), "length in m");
    const double speed = non_negative(*lattice, "speed", number_or(*lattice, "speed", "m/s", 0.0), "speed in m/s");
    std::int64_t seed = 1;
    if (const Value* x = lattice->find("seed")) {
      if (!x->is_integer() || x->as_integer() < 0)
        lattice->fail("seed", fmt::format("expected a non-negative integer, got {}", describe(*x)));
      seed = x->as_integer();
    } else {
      lattice->put_default("seed", Value(seed));
    }
    SplitMix64 random(static_cast<std::uint64_t>(seed));
    // The keys that place the lattice's particles, besides its origin.
    const std::vector<std::string> lattice_keys = {lattice->key("counts"), lattice->key("spacing"),
                                                   lattice->key("jitter"), lattice->key("seed")};
    s.particles.reserve(nx * ny * nz);
    for (std::size_t k = 0; k < nz; ++k) {
      for (std::size_t j = 0; j < ny; ++j) {
        for (std::size_t i = 0; i < nx; ++i) {
          ParticleSpec p;
          p.position_m =
              Vec3{origin.x + spacing * static_cast<double>(i), origin.y + spacing * static_cast<double>(j),
                   origin.z + spacing * static_cast<double>(k)};
          if (jitter > 0.0) {
            p.position_m += Vec3{random.uniform(-jitter, jitter), random.uniform(-jitter, jitter),
                                 random.uniform(-jitter, jitter)};
            // x and y are periodic: a displacement across the box edge wraps.
            p.position_m.x -= s.x_length_m * std::floor(p.position_m.x / s.x_length_m);
            p.position_m.y -= s.y_length_m * std::floor(p.position_m.y / s.y_length_m);
            if (p.position_m.x >= s.x_length_m) p.position_m.x = 0.0;
            if (p.position_m.y >= s.y_length_m) p.position_m.y = 0.0;
          }
          if (speed > 0.0) p.velocity_m_per_s = random.unit_vector() * speed;
          p.material = material;
          s.particles.push_back(p);
        }
      }
    }

    if (auto agg = particles.table("agglomerate")) {
      if (agg->has("centre"))
        agg->fail("centre", "goes with particles.from_file; the lattice's agglomerate is centred by centre_index");
      const std::uint32_t agg_material = material_ref(*agg, "material", s.materials);
      if (!s.materials[agg_material].cohesive) {
        agg->fail_derived("material", material_keys(s.materials[agg_material].name, {"cohesive"}),
                  fmt::format("material {} is not cohesive; the agglomerate needs a material with "
                              "cohesive = true",
                              quoted_string(s.materials[agg_material].name)));
      }
      const auto centre = req_int3(*agg, "centre_index");
      for (std::size_t a = 0; a < 3; ++a) {
        if (centre[a] < 0 || centre[a] >= counts[a]) {
          agg->fail_derived("centre_index", {lattice->key("counts")},
                    fmt::format("index {} along axis {} is outside the lattice: need 0 <= index < "
                                "particles.lattice.counts[{}] = {}",
                                centre[a], "xyz"[a], a, counts[a]));
        }
      }
      const double radius = positive(*agg, "radius", req_number(*agg, "radius", "m"), "length in m");
      const double limit = radius * (1.0 + 1e-9);
      std::size_t selected = 0;
      for (std::size_t k = 0; k < nz; ++k) {
        for (std::size_t j = 0; j < ny; ++j) {
          for (std::size_t i = 0; i < nx; ++i) {
            const auto di = static_cast<std::int64_t>(i) - centre[0];
            const auto dj = static_cast<std::int64_t>(j) - centre[1];
            const auto dk = static_cast<std::int64_t>(k) - centre[2];
            const double distance = spacing * std::sqrt(static_cast<double>(di * di + dj * dj + dk * dk));
            if (distance <= limit) {
              s.particles[i + nx * (j + ny * k)].material = agg_material;
              ++selected;
            }
          }
        }
      }
      // select = "nearest": the `count` particles nearest the centre particle in the initial
      // state (after particles.from_run), applied by select_nearest_agglomerate().
      s.agglomerate_nearest = read_nearest_selection(
          *agg, static_cast<std::uint32_t>(centre[0] + counts[0] * (centre[1] + counts[1] * centre[2])), selected,
          nx * ny * nz, "lattice's", {lattice->key("counts")}, agg_material, material);
    }
    for (std::size_t k = 0; k < nz; ++k) {
      for (std::size_t j = 0; j < ny; ++j) {
        for (std::size_t i = 0; i < nx; ++i) {
          const std::size_t index = i + nx * (j + ny * k);
          check_particle(s.particles[index], *lattice, "origin", lattice_keys, [&] {
            return fmt::format("lattice particle {} (index ({}, {}, {}); origin + spacing * index)", index, i,
                               j, k);
          });
        }
      }
    }
  } else if (particles.has("agglomerate") && !from_file) {
    rep.fail(particles.key("agglomerate"), particles.find("agglomerate"),
             "[particles.agglomerate] selects lattice (or particles.from_file) particles, but there is no "
             "[particles.lattice]");
  }

  if (list != nullptr) {
    Array& entries = list->as_array();
    for (std::size_t e = 0; e < entries.size(); ++e) {
      const Node entry{&rep, &entries[e], fmt::format("{}[{}]", particles.key("list"), e)};
      ParticleSpec p;
      p.position_m = req_vec3(entry, "position", "m");
      p.velocity_m_per_s = opt_vec3(entry, "velocity", "m/s").value_or(Vec3{});
      p.material = material_ref(entry, "material", s.materials);
      p.prescribed = opt_bool(entry, "prescribed").value_or(false);
      if (p.prescribed && s.gravity_m_per_s2)
        entry.fail_derived("prescribed", {"gravity.acceleration"},
                           "a prescribed particle keeps its velocity, which gravity would change: "
                           "prescribed particles need a scene without [gravity]");
      check_particle(p, entry, "position", {}, [&] { return fmt::format("particle {}", s.particles.size()); });
      s.particles.push_back(p);
    }
  }
  if (s.particles.empty()) {
    particles.fail_self("no particles: give [particles.lattice] and/or [[particles.list]] entries, or "
                        "particles.from_file");
  }
  if (auto from = opt_string(particles, "from_run")) {
    if (from->empty()) particles.fail("from_run", "expected the path of an earlier run's HDF5 file, got an empty string");
    s.initial_state_path = *from;
    // "zero": the earlier run's positions with every particle at rest (a quench: a settled
    // bed's residual motion removed before the agglomerate is formed in it).
    s.initial_velocities_zero = choice(particles, "from_run_velocity", {"carried", "zero"}, "carried") == "zero";
  } else if (particles.has("from_run_velocity")) {
    particles.fail("from_run_velocity", "goes with particles.from_run, which is not given");
  }

  // Diameters of the materials in use.
  double d_min = std::numeric_limits<double>::infinity();
  double d_max = 0.0;
  std::vector<std::string> grid_keys = {"neighbor.skin"};  // what sizes the neighbour cells
  {
    std::vector<bool> used(s.materials.size(), false);
    for (const auto& p : s.particles) used[p.material] = true;
    for (std::size_t i = 0; i < s.materials.size(); ++i) {
      if (!used[i]) continue;
      grid_keys.push_back(material_keys(s.materials[i].name, {"diameter"}).front());
      d_min = std::min(d_min, s.materials[i].diameter_m);
      d_max = std::max(d_max, s.materials[i].diameter_m);
    }
  }

  // [integrator]
  {
    const Node integrator = top.ensure_table("integrator");
    const std::string kind = choice(integrator, "kind", {"fixed", "multirate", "hybrid"}, "fixed");
    s.integrator = kind == "fixed" ? IntegratorKind::fixed
                   : kind == "multirate" ? IntegratorKind::multirate
                                         : IntegratorKind::hybrid;
    if (auto dt = opt_number(integrator, "dt", "s"))
      s.dt_s = positive(integrator, "dt", *dt, "time step in s");
    if (s.integrator == IntegratorKind::fixed) {
      // The adaptive settings mean nothing to the fixed step: refuse them, not ignore them.
      for (const char* key : {"max_dt", "tolerance", "min_dt"})
        if (integrator.find(key) != nullptr)
          integrator.fail(key, "is a setting of the adaptive integrators (kind = \"multirate\" or \"hybrid\"), "
                               "not of kind = \"fixed\"");
    } else {
      if (auto max_dt = opt_number(integrator, "max_dt", "s")) {
        s.max_dt_s = positive(integrator, "max_dt", *max_dt, "time step in s");
        if (s.dt_s && *s.max_dt_s < *s.dt_s)
          integrator.fail_derived("max_dt", {integrator.key("dt")},
                                  fmt::format("must be at least integrator.dt = {}", num(*s.dt_s)));
      }
      s.tolerance = number_or(integrator, "tolerance", "", s.tolerance);
      require(s.tolerance > 0.0 && s.tolerance < 1.0, integrator, "tolerance",
              "a relative tolerance with 0 < tolerance < 1", s.tolerance);
      s.min_dt_s = positive(integrator, "min_dt", number_or(integrator, "min_dt", "s", s.min_dt_s), "time step in s");
    }
  }

  // [neighbor]
  {
    const Node neighbor = top.ensure_table("neighbor");
    s.skin_m = positive(neighbor, "skin", number_or(neighbor, "skin", "m", 0.1 * d_min), "length in m");
    const double cell = d_max + s.skin_m;
    const double need = 3.0 * cell;
    if (s.x_length_m < need) {
      domain.fail_derived("x_length", grid_keys,
                          fmt::format("the box is too small for the neighbour grid: need x_length >= 3 * "
                                      "(largest diameter + neighbor.skin) = {} m, got {} m",
                                      num(need), num(s.x_length_m)));
    }
    if (s.y_length_m < need) {
      domain.fail_derived("y_length", grid_keys,
                          fmt::format("the box is too small for the neighbour grid: need y_length >= 3 * "
                                      "(largest diameter + neighbor.skin) = {} m, got {} m",
                                      num(need), num(s.y_length_m)));
    }
    // The engine's neighbour grid is dense: cells of (largest diameter + skin) across the box
    // in x and y and across the particles' extent in z. Its size at t = 0 is bounded here.
    const double cells_x = std::floor(s.x_length_m / cell);
    const double cells_y = std::floor(s.y_length_m / cell);
    if (cells_x * cells_y > kMaxGridCells) {
      domain.fail_derived(
          cells_x >= cells_y ? "x_length" : "y_length", grid_keys,
          fmt::format("the box is too large for the neighbour grid: {:.3g} x {:.3g} cells of (largest "
                      "diameter + neighbor.skin) = {} m in x and y; at most {:.0e} cells",
                      cells_x, cells_y, num(cell), kMaxGridCells));
    }
    const auto by_z = [](const ParticleSpec& a, const ParticleSpec& b) {
      return a.position_m.z < b.position_m.z;
    };
    const auto [lowest, highest] = std::minmax_element(s.particles.begin(), s.particles.end(), by_z);
    const double cells_z = std::floor((highest->position_m.z - lowest->position_m.z) / cell) + 1.0;
    if (cells_x * cells_y * cells_z > kMaxGridCells) {
      const std::string reason = fmt::format(
          "the particles span z = {} to {} m: the neighbour grid would have {:.3g} x {:.3g} x {:.3g} cells "
          "of {} m; "
          "at most {:.0e} cells",
          num(lowest->position_m.z), num(highest->position_m.z), cells_x, cells_y, cells_z, num(cell),
          kMaxGridCells);
      // Named at what placed the highest particle: the lattice or a list entry.
      const auto index = static_cast<std::size_t>(highest - s.particles.begin());
      if (from_file) particles.fail_derived("from_file", grid_keys, reason);
      const std::size_t lattice_count = s.particles.size() - static_cast<std::size_t>(list_count);
      if (index < lattice_count)
        lattice->fail_derived("origin", joined({lattice->key("counts"), lattice->key("spacing")}, grid_keys), reason);
      const std::size_t entry = index - lattice_count;
      Node{&rep, &list->as_array()[entry], fmt::format("{}[{}]", particles.key("list"), entry)}.fail_derived(
          "position", grid_keys, reason);
    }
  }

  // [run]
  const Node run = top.required_table("run");
  const auto periods = opt_number(run, "periods", "");
  const auto time = opt_number(run, "time", "s");
  if (periods && time) run.fail("time", "run.periods and run.time are both given; give exactly one of them");
  if (!periods && !time) run.fail_self("give exactly one of run.periods (vibration periods) or run.time (s)");
  const char* const run_key = periods ? "periods" : "time";  // the key that sets the end time
  // The keys that set the end time besides run_key.
  const std::vector<std::string> end_time_keys =
      periods ? std::vector<std::string>{"vibration.frequency"} : std::vector<std::string>{};
  if (periods) {
    positive(run, "periods", *periods, "number of periods");
    if (!s.vibration) {
      run.fail("periods",
               "run.periods counts vibration periods, but the scene has no [vibration]; use run.time (s)");
    }
    s.end_time_s = *periods / s.vibration->frequency_hz;
    if (!(s.end_time_s > 0.0 && std::isfinite(s.end_time_s))) {
      run.fail_derived("periods", {"vibration.frequency"},
               fmt::format("gives an end time run.periods / vibration.frequency = {} s, not a usable number",
                           num(s.end_time_s)));
    }
    out.comments[run.key("periods")] = fmt::format("end time = {} s", num(s.end_time_s));
  } else {
    s.end_time_s = positive(run, "time", *time, "time in s");
  }
  if (s.integrator == IntegratorKind::fixed && s.dt_s) {
    // A fixed step is known here: a run must take at least one, and not so many that the
    // time, a double, could no longer advance by one (t + dt == t beyond about 1e15 steps).
    const double steps = s.end_time_s / *s.dt_s;
    if (steps < 1.0) {
      run.fail_derived(run_key, joined({"integrator.dt"}, end_time_keys),
               fmt::format("the run (end time {} s) is shorter than one step of integrator.dt = {} s; it "
                           "would take no step",
                           num(s.end_time_s), num(*s.dt_s)));
    }
    if (steps > kMaxSteps) {
      run.fail_derived(run_key, joined({"integrator.dt"}, end_time_keys),
               fmt::format("the run (end time {} s) would take {:.3g} steps of integrator.dt = {} s; at most "
                           "{:.0e}",
                           num(s.end_time_s), steps, num(*s.dt_s), kMaxSteps));
    }
  }

  // [output]
  {
    const Node output = top.ensure_table("output");
    const bool interval_given = output.has("series_interval");
    const double period = s.vibration ? 1.0 / s.vibration->frequency_hz : 0.0;
    const double fallback = s.vibration ? period / 100.0 : s.end_time_s / 100.0;
    s.series_interval_s = positive(output, "series_interval",
                                   number_or(output, "series_interval", "s", fallback), "interval in s");
    // An interval longer than the run is allowed: /series then holds the first and last state.
    const double rows = s.end_time_s / s.series_interval_s;
    if (rows > kMaxSeriesRows) {
      const std::string reason = fmt::format(
          "the run (end time {} s) would write {:.3g} rows of /series at output.series_interval = {} s{}; "
          "at most {:.0e}",
          num(s.end_time_s), rows, num(s.series_interval_s),
          interval_given ? "" : (s.vibration ? " (the default, period / 100)" : " (the default)"),
          kMaxSeriesRows);
      // With the default interval of period / 100 and run.time, the frequency sets the rows.
      if (interval_given) output.fail_derived("series_interval", joined({run.key(run_key)}, end_time_keys), reason);
      run.fail_derived(
          run_key,
          periods || !s.vibration ? std::vector<std::string>{} : std::vector<std::string>{"vibration.frequency"},
          reason);
    }
    if (auto snap = opt_number(output, "snapshot_interval", "s")) {
      s.snapshot_interval_s = positive(output, "snapshot_interval", *snap, "interval in s");
      const double snapshots = s.end_time_s / *s.snapshot_interval_s;
      if (snapshots > kMaxSnapshots) {
        output.fail_derived("snapshot_interval", joined({run.key(run_key)}, end_time_keys),
                    fmt::format("the run (end time {} s) would write {:.3g} snapshots; at most {:.0e}",
                                num(s.end_time_s), snapshots, kMaxSnapshots));
      }
    }
    s.checkpoint_interval_s =
        positive(output, "checkpoint_interval",
                 number_or(output, "checkpoint_interval", "s", 100.0 * s.series_interval_s), "interval in s");
  }
  // The resolved scene names the particle file by its absolute path (a resumed run reads it
  // from any folder).
  if (from_file) particles.v->as_table()["from_file"] = Value(from_file_path);
  return out;
}

// ----------------------------------------------------------------------------------------
// The resolved scene as TOML text, in schema order.

std::string format_value(const Value& v) {
  switch (v.type()) {
    case toml::value_t::boolean:
      return v.as_boolean() ? "true" : "false";
    case toml::value_t::integer:
      return std::to_string(v.as_integer());
    case toml::value_t::floating:
      return toml_float(v.as_floating());
    case toml::value_t::string:
      return quoted_string(v.as_string().str);
    case toml::value_t::array: {
      std::string t = "[";
      const Array& a = v.as_array();
      for (std::size_t i = 0; i < a.size(); ++i) {
        if (i > 0) t += ", ";
        t += format_value(a[i]);
      }
      return t + "]";
    }
    case toml::value_t::table: {
      std::string t = "{";
      bool first = true;
      for (const auto& [k, x] : v.as_table()) {
        t += first ? " " : ", ";
        first = false;
        t += format_key(k) + " = " + format_value(x);
      }
      return t + (first ? "}" : " }");
    }
    default:
      break;
  }
  // Dates and times are refused by the readers before a scene is resolved.
  throw std::logic_error("scene serializer: unexpected TOML value type");
}

std::string dotted(const std::vector<std::string>& parts) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (i > 0) out += '.';
    out += parts[i];
  }
  return out;
}
std::string header_path(const std::vector<std::string>& parts) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (i > 0) out += '.';
    out += format_key(parts[i]);
  }
  return out;
}

class ResolvedWriter {
 public:
  explicit ResolvedWriter(const std::map<std::string, std::string>& comments) : comments_(comments) {}

  void leaves(const Value& t, const Schema& schema, const std::string& key_path) {
    for (const auto& [k, s] : schema.children) {
      if (s.kind != Schema::Kind::leaf || !t.contains(k)) continue;
      out_ += format_key(k) + " = " + format_value(t.as_table().at(k));
      auto c = comments_.find(join_key(key_path, k));
      if (c != comments_.end()) out_ += "  # " + c->second;
      out_ += '\n';
    }
  }

  void table(const Value& t, const Schema& schema, const std::vector<std::string>& parts) {
    bool has_leaves = false;
    bool has_subtables = false;
    for (const auto& [k, s] : schema.children) {
      if (!t.contains(k)) continue;
      (s.kind == Schema::Kind::leaf ? has_leaves : has_subtables) = true;
    }
    if (!parts.empty() && (has_leaves || !has_subtables)) out_ += "\n[" + header_path(parts) + "]\n";
    leaves(t, schema, dotted(parts));
    for (const auto& [k, s] : schema.children) {
      if (s.kind == Schema::Kind::leaf || !t.contains(k)) continue;
      const Value& child = t.as_table().at(k);
      std::vector<std::string> sub = parts;
      sub.push_back(k);
      if (s.kind == Schema::Kind::table) {
        table(child, s, sub);
      } else if (s.kind == Schema::Kind::named_tables) {
        for (const auto& [name, entry] : child.as_table()) {
          std::vector<std::string> named = sub;
          named.push_back(name);
          table(entry, s, named);  // the entry keys are the named_tables node's children
        }
      } else {
        const Array& a = child.as_array();
        for (std::size_t i = 0; i < a.size(); ++i) {
          out_ += "\n[[" + header_path(sub) + "]]\n";
          leaves(a[i], s, fmt::format("{}[{}]", dotted(sub), i));
        }
      }
    }
  }

  std::string take() { return std::move(out_); }

 private:
  const std::map<std::string, std::string>& comments_;
  std::string out_;
};

std::string resolved_text(const Value& root, const std::map<std::string, std::string>& comments) {
  ResolvedWriter w(comments);
  w.table(root, scene_schema(), {});
  return "# Resolved dem scene: the scene file after --set overrides, every default filled in.\n" + w.take();
}

// The text of the scene file at `path`. Only a regular file is read, so that a directory,
// a FIFO or a device such as /dev/zero is refused instead of blocking or reading forever:
// the file is opened without blocking (a FIFO without a writer would block) and examined
// through the open descriptor. At most kMaxSceneBytes are read.
std::string read_scene_text(const std::string& path) {
  const auto reason_of = [](int error) { return std::error_code(error, std::generic_category()).message(); };
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) throw SceneError(path, "", fmt::format("cannot open file: {}", reason_of(errno)));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};

  struct stat info {};
  if (::fstat(fd, &info) != 0)
    throw SceneError(path, "", fmt::format("cannot read file: {}", reason_of(errno)));
  if (S_ISDIR(info.st_mode)) throw SceneError(path, "", "cannot open file (it is a directory)");
  if (!S_ISREG(info.st_mode)) {
    const char* kind = S_ISFIFO(info.st_mode)   ? "a FIFO"
                       : S_ISCHR(info.st_mode)  ? "a character device"
                       : S_ISBLK(info.st_mode)  ? "a block device"
                       : S_ISSOCK(info.st_mode) ? "a socket"
                                                : "not a regular file";
    throw SceneError(path, "", fmt::format("cannot read file ({}); a scene must be a regular file", kind));
  }
  const SceneError too_large(
      path, "",
      fmt::format("the file is larger than {} bytes ({} MiB), the most a scene may have", kMaxSceneBytes,
                  kMaxSceneBytes >> 20));
  if (static_cast<std::uintmax_t>(info.st_size) > kMaxSceneBytes) throw too_large;

  // Read to the end (a file may grow while it is read), one chunk past the limit at most.
  std::string text;
  std::vector<char> chunk(std::size_t{1} << 16);
  while (text.size() <= kMaxSceneBytes) {
    const ::ssize_t got = ::read(fd, chunk.data(), chunk.size());
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) throw SceneError(path, "", fmt::format("cannot read file: {}", reason_of(errno)));
    if (got == 0) return text;
    text.append(chunk.data(), static_cast<std::size_t>(got));
  }
  throw too_large;
}

}  // namespace

// ------------------------------------------------------------------------------------------

Scene load_scene_text(const std::string& toml_text, const std::string& display_name,
                      const std::vector<std::string>& overrides) {
  Reporter rep(display_name);
  check_text(toml_text, display_name);
  Value root;
  try {
    std::istringstream in(toml_text);
    root = parse_toml(in, display_name);
  } catch (const toml::exception& e) {
    throw SceneError(display_name, "", fmt::format("TOML syntax error: {}", readable_toml_message(e.what())),
                     static_cast<unsigned>(e.location().line()));
  } catch (const std::exception& e) {
    throw SceneError(display_name, "", fmt::format("cannot read TOML: {}", readable_toml_message(e.what())));
  }
  if (!root.is_table()) throw SceneError(display_name, "", "the scene is not a TOML table");

  for (const std::string& o : overrides) apply_override(root, o, rep);
  check_structure(root, scene_schema(), "", rep);

  Loaded loaded = build_scene(root, rep);
  loaded.scene.source_path = display_name;
  loaded.scene.overridden_keys.assign(rep.set_keys().begin(), rep.set_keys().end());
  loaded.scene.resolved_toml = resolved_text(root, loaded.comments);
  // Without particles.from_run the initial state is complete here.
  if (!loaded.scene.initial_state_path) select_nearest_agglomerate(loaded.scene);
  return std::move(loaded.scene);
}

Scene load_scene_file(const std::string& path, const std::vector<std::string>& overrides) {
  Scene scene = load_scene_text(read_scene_text(path), path, overrides);
  if (scene.initial_state_path) {
    import_initial_state(scene, *scene.initial_state_path);
    select_nearest_agglomerate(scene);
  }
  return scene;
}

}  // namespace dem
