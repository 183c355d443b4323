#pragma once
// Particle state as arrays (one entry per particle). The arrays may be reordered by the
// engine; `id` keeps each particle's stable identity (its index in the scene).
#include <cstdint>
#include <vector>

#include "dem/graph/bond_event.hpp"
#include "dem/vec3.hpp"

namespace dem {

using graph::ParticleId;

struct ParticleArrays {
  std::vector<ParticleId> id;
  std::vector<std::uint32_t> material;  // index into Scene::materials
  std::vector<Vec3> position;           // m; x and y wrapped into the box at neighbour rebuilds
  std::vector<Vec3> velocity;           // m/s
  std::vector<Vec3> force;              // N, from contacts and walls (gravity is applied in the kick)
  std::vector<double> inverse_mass;     // 1/kg
  std::vector<double> radius;           // m
  // Rotation: present (one entry per particle) only when some contact law has a tangential
  // or rolling part; a frictionless scene allocates none of these and runs no code for them.
  std::vector<Vec3> angular_velocity;   // rad/s
  std::vector<Vec3> torque;             // N m, from contacts and walls
  std::vector<double> inverse_moment_of_inertia;  // 1/(kg m^2): solid sphere I = (2/5) m R^2; 0 if prescribed

  std::size_t size() const { return position.size(); }
  bool rotates() const { return !angular_velocity.empty(); }
};

}  // namespace dem
