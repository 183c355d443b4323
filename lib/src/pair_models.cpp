#include "dem/contact/pair_models.hpp"

#include <cmath>

namespace dem {

namespace {

double reduced(double a, double b) { return a * b / (a + b); }

}  // namespace

PairModel pair_model(const Scene& scene, std::uint32_t material_a, std::uint32_t material_b) {
  const Material& a = scene.materials[material_a];
  const Material& b = scene.materials[material_b];
  PairModel model;
  model.reduced_mass_kg = reduced(a.mass_kg(), b.mass_kg());
  const double contact_distance = a.radius_m() + b.radius_m();
  if (a.cohesive && b.cohesive && scene.jkr) {
    const JkrContactSettings& settings = *scene.jkr;
    HertzJkrParams p;
    p.effective_modulus_pa =
        settings.modulus_mixing == ModulusMixing::standard
            ? mixed_modulus(a.youngs_modulus_pa, a.poisson_ratio, b.youngs_modulus_pa, b.poisson_ratio)
            : a.youngs_modulus_pa / (1.0 - a.poisson_ratio * a.poisson_ratio);
    p.effective_radius_m = reduced(a.radius_m(), b.radius_m());
    // Unequal cohesive materials: geometric mean of the surface energies (equal ones: gamma).
    p.surface_energy_j_per_m2 = std::sqrt(a.surface_energy_j_per_m2 * b.surface_energy_j_per_m2);
    p.contact_distance_m = contact_distance;
    p.reduced_mass_kg = model.reduced_mass_kg;
    p.rupture = settings.rupture == RuptureCriterion::force_minimum ? JkrRuptureAt::force_minimum
                                                                    : JkrRuptureAt::fixed_grip;
    p.damping_beta = settings.damping == JkrDamping::tsuji ? tsuji_beta_for_restitution(settings.restitution) : 0.0;
    model.jkr = p;
  } else {
    const double k = scene.linear.stiffness_n_per_m;
    model.linear = LinearSpringDashpotParams{
        k, linear_damping_for_restitution(scene.linear.restitution, model.reduced_mass_kg, k), contact_distance};
  }
  return model;
}

std::optional<LinearSpringDashpot> bottom_wall_law(const Scene& scene) {
  if (!scene.bottom_wall) return std::nullopt;
  return LinearSpringDashpot({scene.bottom_wall->stiffness_n_per_m, 0.0, 0.0});
}

double inverse_mass(const Scene& scene, const ParticleSpec& particle) {
  return particle.prescribed ? 0.0 : 1.0 / scene.materials[particle.material].mass_kg();
}

}  // namespace dem
