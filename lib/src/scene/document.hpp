#pragma once
// The document rules of a scene file (docs/scene.md), shared by the section readers of
// lib/src/scene/: the TOML tree (tables in file order), the limits, the schema type, error
// reporting (which file, which line, which key), and the readers that check a value's type
// and range and write its default back into the tree. Internal to the scene loader.
#include <fmt/format.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <iosfwd>
#include <iterator>
#include <list>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <toml.hpp>
#include <tuple>
#include <utility>
#include <vector>

#include "dem/scene/scene.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/vec3.hpp"

namespace dem::scene_reader {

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

Value parse_toml(std::istream& in, const std::string& name);

// The source name given to --set snippets, so that errors can tell where a value came from.
inline constexpr const char* kSetSource = "--set";

// ----------------------------------------------------------------------------------------
// Limits (docs/scene.md, "Limits"). Within them any text is read in at most about 2 s and
// 150 MB (a real scene in milliseconds); beyond them a scene is refused before it is parsed
// or anything is allocated for it.

// The text. toml11 3.7 reads 0.6 to 2 MB/s and keeps up to 250 bytes per value: 1 MiB of
// the worst text costs 2 s and 150 MB. (An explicit list of 15 000 particles fits.)
inline constexpr std::size_t kMaxSceneBytes = std::size_t{1} << 20;
// toml11 recurses once per nested array or inline table, and a dotted key builds one table
// per part: deep nesting would overflow the stack. The schema needs 3 and 3.
inline constexpr std::size_t kMaxNesting = 16;
inline constexpr std::size_t kMaxKeyParts = 8;
// toml11 scans the whole line of every value it reads (for comments), so a line of n
// values costs n times its length; bounding n keeps reading linear in the size.
inline constexpr std::size_t kMaxValuesPerLine = 128;
// What a scene may ask for.
inline constexpr std::int64_t kMaxParticles = 10'000'000;  // lattice and list together
inline constexpr std::size_t kMaxMaterials = 64;
inline constexpr std::size_t kMaxNameBytes = 64;  // a material name
inline constexpr std::size_t kMaxDescriptionBytes = 4096;
inline constexpr double kMaxSeriesRows = 1e7;  // rows of /series over the run
inline constexpr double kMaxSnapshots = 1e5;   // snapshots over the run
inline constexpr double kMaxSteps = 1e12;      // steps of a fixed integrator.dt over the run

// ----------------------------------------------------------------------------------------
// Text helpers for messages and for the resolved text.

// `s` cut to at most `max_bytes` (at a UTF-8 character boundary) with "..." when cut.
std::string abbreviate(std::string_view s, std::size_t max_bytes);
// The candidate closest to `word` within edit distance 2, if any.
std::optional<std::string> closest(std::string_view word, const std::vector<std::string>& candidates);
bool is_bare_key(std::string_view s);
std::string quoted_string(std::string_view s);
// A string value in a message: quoted, escaped and shortened.
std::string shown_string(std::string_view s);
// A key as it is written in TOML: bare if it can be, else quoted.
std::string format_key(const std::string& k);
// A dotted key in a message: each part as it is written in TOML (`materials."fine powder"`),
// a long part shortened.
std::string join_key(std::string_view path, std::string_view key);
// A number in an error message: shortest text that reads back to the same double.
std::string num(double x);
// A float as TOML text: shortest round-trip form, always with a '.' or exponent.
std::string toml_float(double x);
std::string describe(const Value& v);
std::string trim(std::string_view s);
// "a", "b" or "c"
std::string choices_text(const std::vector<std::string>& choices);
std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b);

// ----------------------------------------------------------------------------------------
// The text, before toml11 reads it (text_check.cpp).

struct TextProblem {
  unsigned line = 0;
  unsigned column = 0;  // in characters, 1-based
  std::string reason;
};
// UTF-8 without control characters, lines ending in LF or CRLF, the nesting and per-line limits.
std::optional<TextProblem> first_text_problem(std::string_view text);
// Refuses text over the size limit, or with a text problem, as a SceneError about `file`
// (and `key`, for a --set value).
void check_text(std::string_view text, const std::string& file, const std::string& key = "");
// toml11's message, fit to print.
std::string readable_toml_message(std::string_view message);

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

using Entries = std::vector<Schema::Entry>;
inline Schema leaf() { return {}; }
inline Schema table(Entries children) { return {Schema::Kind::table, std::move(children)}; }
inline Schema named_tables(Entries children) { return {Schema::Kind::named_tables, std::move(children)}; }
inline Schema array_of_tables(Entries children) { return {Schema::Kind::array_of_tables, std::move(children)}; }

// "unknown key" with the near match if there is one ("did you mean"), else the keys the
// table has, so that the message always shows what can be written there.
std::string unknown_key_reason(std::string_view word, const Schema& table, const std::string& table_path);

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
// The document passes: --set overrides (overrides.cpp), the structure pass (unknown keys,
// tables that are not tables), the resolved text (resolved_text.cpp), the file's text.

void apply_override(Value& root, const std::string& text, Reporter& rep, const Schema& schema);
void check_structure(const Value& v, const Schema& schema, const std::string& path, const Reporter& rep);
std::string resolved_text(const Value& root, const Schema& schema, const std::map<std::string, std::string>& comments);
std::string read_scene_text(const std::string& path);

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


// toml11 clamps numbers beyond a double or an int64 silently; this tells (or nullopt).
std::optional<std::string> number_problem(const Value& x);
std::string number_phrase(std::string_view unit);
double number_value(const Node& n, std::string_view k, const Value& x, std::string_view unit);
std::optional<double> opt_number(const Node& n, std::string_view k, std::string_view unit);
double req_number(const Node& n, std::string_view k, std::string_view unit);
double number_or(const Node& n, std::string_view k, std::string_view unit, double fallback);

// Range checks: `expected` completes "expected ..., got x".
void require(bool ok, const Node& n, std::string_view k, std::string_view expected, double got);
double positive(const Node& n, std::string_view k, double x, std::string_view what);
double non_negative(const Node& n, std::string_view k, double x, std::string_view what);
double restitution(const Node& n, std::string_view k, double e);

std::optional<std::string> opt_string(const Node& n, std::string_view k);
std::string req_string(const Node& n, std::string_view k);
// An enumeration: one of `choices`, written back with its default when absent.
std::string choice(const Node& n, std::string_view k, const std::vector<std::string>& choices,
                   const std::string& fallback);
std::optional<bool> opt_bool(const Node& n, std::string_view k);
std::optional<Vec3> opt_vec3(const Node& n, std::string_view k, std::string_view unit);
Vec3 req_vec3(const Node& n, std::string_view k, std::string_view unit);
std::array<std::int64_t, 3> req_int3(const Node& n, std::string_view k);

}  // namespace dem::scene_reader
