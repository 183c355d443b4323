// The initial state from an earlier run (dem/scene/initial_state.hpp).
#include "dem/scene/initial_state.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <fmt/format.h>
#include <vector>

#include "dem/io/run_writer.hpp"
#include "dem/periodic_box.hpp"
#include "dem/scene/scene_loader.hpp"

namespace dem {

void import_initial_state(Scene& scene, const std::string& run_file) {
  auto fail = [&](const std::string& reason) {
    throw SceneError(scene.file_of("particles.from_run"), "particles.from_run", fmt::format("{}: {}", run_file, reason));
  };
  // Read first in a child: a damaged file can crash HDF5 rather than make it report.
  if (const auto problem = read_problem_in_child(run_file, false))
    fail(fmt::format("cannot take the initial state from it: {}", *problem));
  RunFile file;
  try {
    file = read_run_file(run_file);
  } catch (const std::exception& e) {
    fail(fmt::format("cannot take the initial state from it: {}", e.what()));
  }
  if (!file.checkpoint) fail("the file holds no checkpoint to take the initial state from");
  const StateRecord& state = file.checkpoint->system;
  std::vector<std::uint32_t> id;
  std::vector<Vec3> position, velocity;
  try {
    id = state.get<std::vector<std::uint32_t>>("id");
    position = state.get<std::vector<Vec3>>("position");
    velocity = state.get<std::vector<Vec3>>("velocity");
  } catch (const std::exception& e) {
    fail(e.what());
  }
  const std::size_t n = scene.particles.size();
  if (id.size() != n || position.size() != n || velocity.size() != n)
    fail(fmt::format("its checkpoint holds {} particles, this scene {}", id.size(), n));
  std::vector<bool> seen(n, false);
  const double z_top = scene.top_wall ? scene.top_wall->z_m : INFINITY;
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t i = id[k];
    if (i >= n || seen[i]) fail(fmt::format("its checkpoint lists particle id {} twice or out of range", i));
    seen[i] = true;
    Vec3 x = position[k];
    const Vec3 v = velocity[k];
    // The engine wraps x and y into the periodic box only at neighbour rebuilds: a checkpoint
    // may hold a particle a little outside [0, L). Its periodic image inside is the same state.
    // Beyond one box length it is not drift but another box: refused below.
    if (x.x >= -scene.x_length_m && x.x < 2.0 * scene.x_length_m && x.y >= -scene.y_length_m &&
        x.y < 2.0 * scene.y_length_m) {
      x.x -= scene.x_length_m * std::floor(x.x / scene.x_length_m);
      x.y -= scene.y_length_m * std::floor(x.y / scene.y_length_m);
      if (x.x >= scene.x_length_m) x.x = 0.0;  // -1e-20 wraps to L in round-off
      if (x.y >= scene.y_length_m) x.y = 0.0;
    }
    if (!(x.x >= 0.0 && x.x < scene.x_length_m && x.y >= 0.0 && x.y < scene.y_length_m && x.z < z_top) ||
        !std::isfinite(x.z) || !std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
      fail(fmt::format("particle {} at ({}, {}, {}) m with velocity ({}, {}, {}) m/s does not fit this scene's box "
                       "(0 <= x < {} m, 0 <= y < {} m, below the top wall)",
                       i, x.x, x.y, x.z, v.x, v.y, v.z, scene.x_length_m, scene.y_length_m));
    scene.particles[i].position_m = x;
    scene.particles[i].velocity_m_per_s = scene.initial_velocities_zero ? Vec3{} : v;
  }
  scene.initial_bonds.clear();
  scene.bonds_carried_over = state.has("bond_i");
  if (state.has("bond_i")) {
    const auto& bi = state.get<std::vector<std::uint32_t>>("bond_i");
    const auto& bj = state.get<std::vector<std::uint32_t>>("bond_j");
    const auto& max_overlap = state.get<std::vector<double>>("bond_max_overlap");
    if (bj.size() != bi.size() || max_overlap.size() != bi.size()) fail("its checkpoint's bond arrays differ in length");
    for (std::size_t k = 0; k < bi.size(); ++k) {
      const bool cohesive_pair = bi[k] < n && bj[k] < n && bi[k] < bj[k] && scene.jkr &&
                                 scene.materials[scene.particles[bi[k]].material].cohesive &&
                                 scene.materials[scene.particles[bj[k]].material].cohesive;
      if (!cohesive_pair)
        fail(fmt::format("it has a JKR bond between particles {} and {}, which are not both cohesive in this scene",
                         bi[k], bj[k]));
      scene.initial_bonds.push_back({bi[k], bj[k], max_overlap[k]});
    }
  }
}

void select_nearest_agglomerate(Scene& scene) {
  if (!scene.agglomerate_nearest) return;
  const Scene::NearestAgglomerate& sel = *scene.agglomerate_nearest;
  const Vec3 centre = scene.particles.at(sel.centre_id).position_m;
  // A particle that changes material takes the new material's diameter; polydisperse
  // materials have the same distribution here (the scene reader requires it), so a drawn
  // diameter stays.
  const auto set_material = [&](ParticleSpec& p, std::uint32_t material) {
    p.material = material;
    if (!scene.materials[material].diameter_min_m) p.diameter_m = scene.materials[material].diameter_m;
  };
  std::vector<std::pair<double, std::uint32_t>> by_distance;
  for (std::uint32_t i = 0; i < scene.particles.size(); ++i) {
    ParticleSpec& p = scene.particles[i];
    if (p.material == sel.material) set_material(p, sel.other_material);
    if (p.material != sel.other_material || p.prescribed) continue;  // only the lattice's own particles
    by_distance.emplace_back(norm(minimum_image(p.position_m - centre, scene.x_length_m, scene.y_length_m)), i);
  }
  const std::size_t count = std::min(sel.count, by_distance.size());
  std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(count), by_distance.end());
  for (std::size_t k = 0; k < count; ++k) set_material(scene.particles[by_distance[k].second], sel.material);
}

}  // namespace dem
