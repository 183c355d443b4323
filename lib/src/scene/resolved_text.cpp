// The resolved scene as TOML text (stored with every output): the document tree after
// --set overrides and with every default written in, in schema order, with the comments
// the section readers left (derived values, "not read back").
#include <fmt/format.h>

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "document.hpp"

namespace dem::scene_reader {
namespace {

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

}  // namespace

std::string resolved_text(const Value& root, const Schema& schema, const std::map<std::string, std::string>& comments) {
  ResolvedWriter w(comments);
  w.table(root, schema, {});
  return "# Resolved dem scene: the scene file after --set overrides, every default filled in.\n" + w.take();
}

}  // namespace dem::scene_reader
