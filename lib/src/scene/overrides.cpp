// --set overrides (docs/scene.md, "--set overrides"): each "dotted.key=value" is checked
// against the schema, read as a TOML value (or a bare word as a string) and written into the
// document tree before the structure pass; the Reporter remembers it, so that an error about
// it names "SCENE.toml (--set)".
#include <fmt/format.h>

#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "document.hpp"

namespace dem::scene_reader {
namespace {

// Checks `parts` against the schema; refuses unknown keys and the entries of [[particles.list]].
void check_override_key(const std::vector<std::string>& parts, const std::string& key, const Reporter& rep,
                        const Schema& schema) {
  const Schema* node = &schema;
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

}  // namespace

void apply_override(Value& root, const std::string& text, Reporter& rep, const Schema& schema) {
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
  check_override_key(parts, key, rep, schema);

  // The value: a TOML value, or else a bare word taken as a string.
  Value value;
  const std::string snippet = "v = " + value_text + "\n";
  if (snippet.size() > kMaxSceneBytes) {
    throw SceneError(rep.set_file(), key,
                     fmt::format("a value of {} bytes; at most {}", value_text.size(), kMaxSceneBytes));
  }
  if (auto problem = first_text_problem(snippet)) {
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

}  // namespace dem::scene_reader
