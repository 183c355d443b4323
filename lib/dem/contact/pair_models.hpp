#pragma once
// Which normal law acts between two materials of a scene (or a material and the bottom
// wall), with its parameters at the materials' nominal sizes: the one place where scene
// settings become normal-law parameters (the engine, the ARKODE reference and the tools use
// it). A pair's own sizes rescale them (the laws' rescaled()).
#include <cstdint>
#include <optional>
#include <string>

#include "dem/contact/hertz.hpp"
#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/law_context.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/scene/scene.hpp"

namespace dem {

struct PairModel {
  // Exactly one is set: Hertz-JKR between two cohesive materials when the scene has
  // [contact.jkr], else the scene's normal law ([contact] normal).
  std::optional<LinearSpringDashpotParams> linear;
  std::optional<HertzParams> hertz;
  std::optional<HertzJkrParams> jkr;
  double reduced_mass_kg = 0.0;
  PairScales scales;  // at the materials' nominal diameters
};

PairModel pair_model(const Scene& scene, std::uint32_t material_a, std::uint32_t material_b);

// The bottom wall's normal law against a particle of `material` ([walls.bottom] normal):
// the contact distance is the particle's radius, R* its radius, m* its mass.
PairModel wall_model(const Scene& scene, std::uint32_t material);

// What the tangential and rolling laws are built from, for a material pair or a material and
// the wall (material_b = nullopt).
LawContext law_context(const Scene& scene, const ContactModelChoice& choice, std::uint32_t material_a,
                       std::optional<std::uint32_t> material_b);

// The paper's wall: the elastic linear spring of the first material (for the ARKODE
// reference, which supports only that wall), or nullopt without a wall.
std::optional<LinearSpringDashpot> bottom_wall_law(const Scene& scene);

// Inverse mass of a scene particle: 0 for a prescribed particle (it keeps its velocity).
double inverse_mass(const Scene& scene, const ParticleSpec& particle);
// A scene particle's diameter: its own, or (diameter_m = 0, a particle built in code) its material's.
double particle_diameter(const Scene& scene, const ParticleSpec& particle);

}  // namespace dem
