#include "dem/scene/scene.hpp"

#include <fmt/format.h>

#include <numbers>
#include <utility>

#include "dem/scene/scene_loader.hpp"

namespace dem {

double Material::mass_kg() const {
  return density_kg_per_m3 * std::numbers::pi * diameter_m * diameter_m * diameter_m / 6.0;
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
