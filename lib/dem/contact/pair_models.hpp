#pragma once
// Which contact law acts between two materials of a scene, with its parameters: the one
// place where scene settings become law parameters (the engine and the ARKODE reference
// both use it).
#include <cstdint>
#include <optional>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/scene/scene.hpp"

namespace dem {

struct PairModel {
  // Exactly one is set: JKR between two cohesive materials when the scene has
  // [contact.jkr], the linear spring-dashpot otherwise.
  std::optional<LinearSpringDashpotParams> linear;
  std::optional<HertzJkrParams> jkr;
  double reduced_mass_kg = 0.0;
};

PairModel pair_model(const Scene& scene, std::uint32_t material_a, std::uint32_t material_b);

// The bottom wall's law (elastic linear spring; the contact distance is the particle's
// radius, so the law's own is unused), or nullopt without a wall.
std::optional<LinearSpringDashpot> bottom_wall_law(const Scene& scene);

// Inverse mass of a scene particle: 0 for a prescribed particle (it keeps its velocity).
double inverse_mass(const Scene& scene, const ParticleSpec& particle);

}  // namespace dem
