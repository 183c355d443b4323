#include "dem/scene/scene.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <numbers>
#include <stdexcept>
#include <utility>

#include "dem/scene/scene_loader.hpp"

namespace dem {

double Material::mass_kg() const {
  return density_kg_per_m3 * std::numbers::pi * diameter_m * diameter_m * diameter_m / 6.0;
}

double Material::mass_kg(double diameter) const {
  return density_kg_per_m3 * std::numbers::pi * diameter * diameter * diameter / 6.0;
}

double ContactModelChoice::parameter(std::string_view key) const {
  for (const auto& [k, value] : parameters)
    if (k == key) return value;
  throw std::out_of_range(fmt::format("contact model {}: no parameter {}", model, key));
}

std::string Scene::file_of(std::string_view key) const {
  for (std::string_view prefix = key; !prefix.empty();) {
    if (std::find(overridden_keys.begin(), overridden_keys.end(), prefix) != overridden_keys.end())
      return source_path + " (--set)";
    const auto dot = prefix.rfind('.');
    prefix = dot == std::string_view::npos ? std::string_view{} : prefix.substr(0, dot);
  }
  return source_path;
}

std::string Scene::blamed_key(const std::string& key, const std::vector<std::string>& others) const {
  if (file_of(key) == source_path) {
    for (const std::string& other : others)
      if (file_of(other) != source_path) return other;
  }
  return key;
}

const Material* Scene::cohesive_material() const {
  for (const Material& m : materials) {
    if (m.cohesive) return &m;
  }
  return nullptr;
}

namespace {

// "file:line: key: reason", leaving out the parts that are empty.
std::string compose_message(const std::string& file, unsigned line, const std::string& key,
                            const std::string& reason) {
  std::string message;
  if (!file.empty()) message = line > 0 ? fmt::format("{}:{}: ", file, line) : fmt::format("{}: ", file);
  if (!key.empty()) message += fmt::format("{}: ", key);
  message += reason;
  return message;
}

}  // namespace

SceneError::SceneError(std::string file, std::string key, std::string reason)
    : SceneError(std::move(file), std::move(key), std::move(reason), 0) {}

SceneError::SceneError(std::string file, std::string key, std::string reason, unsigned line)
    : std::runtime_error(compose_message(file, line, key, reason)),
      file_(std::move(file)),
      key_(std::move(key)),
      reason_(std::move(reason)),
      line_(line) {}

}  // namespace dem
