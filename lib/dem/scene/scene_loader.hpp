#pragma once
// Reading a scene: TOML text -> validated Scene. Every key is checked against the schema
// (docs/scene.md): unknown keys, wrong types, out-of-range or non-physical values and
// contradictory keys are refused with a SceneError naming the file, the key and the reason.
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/scene/scene.hpp"

namespace dem {

class SceneError : public std::runtime_error {
 public:
  SceneError(std::string file, std::string key, std::string reason);
  // The same with the line in `file` the error points at (0: no line); what() then reads
  // "file:line: key: reason".
  SceneError(std::string file, std::string key, std::string reason, unsigned line);
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }      // dotted key, empty if none applies
  const std::string& reason() const { return reason_; }
  unsigned line() const { return line_; }              // 1-based, 0 if not known

 private:
  std::string file_, key_, reason_;
  unsigned line_ = 0;
};

// `overrides` are "dotted.key=value" strings (the --set arguments); the value is read as a
// TOML value (number, string in quotes or bare word, boolean, array). An override may name
// any key of the schema, including one the file does not have.
Scene load_scene_file(const std::string& path, const std::vector<std::string>& overrides = {});
Scene load_scene_text(const std::string& toml_text, const std::string& display_name,
                      const std::vector<std::string>& overrides = {});

}  // namespace dem
