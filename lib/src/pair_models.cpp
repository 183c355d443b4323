#include "dem/contact/pair_models.hpp"

#include <cmath>
#include <limits>

#include "dem/scene/scene_loader.hpp"

namespace dem {

namespace {

bool has_elastic_constants(const Material& m) { return m.youngs_modulus_pa > 0.0; }

// E* of two materials by the standard mixing rule; refuses a material without E and nu.
double hertz_modulus(const Scene& scene, const Material& a, const Material& b, const char* why) {
  for (const Material* m : {&a, &b}) {
    if (!has_elastic_constants(*m)) {
      const std::string key = "materials." + m->name + ".youngs_modulus";
      throw SceneError(scene.file_of(key), key, std::string("required by ") + why);
    }
  }
  return mixed_modulus(a.youngs_modulus_pa, a.poisson_ratio, b.youngs_modulus_pa, b.poisson_ratio);
}

}  // namespace

PairModel pair_model(const Scene& scene, std::uint32_t material_a, std::uint32_t material_b) {
  const Material& a = scene.materials[material_a];
  const Material& b = scene.materials[material_b];
  PairModel model;
  model.reduced_mass_kg = reduced(a.mass_kg(), b.mass_kg());
  const double contact_distance = a.radius_m() + b.radius_m();
  model.scales = {contact_distance, reduced(a.radius_m(), b.radius_m()), model.reduced_mass_kg};
  if (a.cohesive && b.cohesive && scene.jkr) {
    const JkrContactSettings& settings = *scene.jkr;
    HertzJkrParams p;
    p.effective_modulus_pa =
        settings.modulus_mixing == ModulusMixing::standard
            ? mixed_modulus(a.youngs_modulus_pa, a.poisson_ratio, b.youngs_modulus_pa, b.poisson_ratio)
            : a.youngs_modulus_pa / (1.0 - a.poisson_ratio * a.poisson_ratio);
    p.effective_radius_m = model.scales.effective_radius_m;
    // Unequal cohesive materials: geometric mean of the surface energies (equal ones: gamma).
    p.surface_energy_j_per_m2 = std::sqrt(a.surface_energy_j_per_m2 * b.surface_energy_j_per_m2);
    p.contact_distance_m = contact_distance;
    p.reduced_mass_kg = model.reduced_mass_kg;
    p.rupture = settings.rupture == RuptureCriterion::force_minimum ? JkrRuptureAt::force_minimum
                                                                    : JkrRuptureAt::fixed_grip;
    p.damping_beta = settings.damping == JkrDamping::tsuji ? tsuji_beta_for_restitution(settings.restitution) : 0.0;
    model.jkr = p;
  } else if (scene.normal_law == NormalLawKind::hertz) {
    HertzParams p;
    p.effective_modulus_pa = hertz_modulus(scene, a, b, "[contact] normal = \"hertz\"");
    p.effective_radius_m = model.scales.effective_radius_m;
    p.reduced_mass_kg = model.reduced_mass_kg;
    p.contact_distance_m = contact_distance;
    p.damping_beta = tsuji_beta_for_restitution(scene.hertz.restitution);
    model.hertz = p;
  } else {
    const double k = scene.linear.stiffness_n_per_m;
    const double e = scene.linear.restitution;
    model.linear = LinearSpringDashpotParams{
        k, linear_damping_for_restitution(e, model.reduced_mass_kg, k), contact_distance, e};
  }
  return model;
}

PairModel wall_model(const Scene& scene, std::uint32_t material) {
  const Material& a = scene.materials[material];
  const BottomWallSettings& wall = *scene.bottom_wall;
  PairModel model;
  model.reduced_mass_kg = a.mass_kg();
  model.scales = {a.radius_m(), a.radius_m(), a.mass_kg()};
  if (wall.normal == NormalLawKind::hertz) {
    if (!has_elastic_constants(a)) {
      const std::string key = "materials." + a.name + ".youngs_modulus";
      throw SceneError(scene.file_of(key), key, "required by walls.bottom.normal = \"hertz\"");
    }
    HertzParams p;
    p.effective_modulus_pa = mixed_modulus(a.youngs_modulus_pa, a.poisson_ratio, wall.youngs_modulus_pa.value_or(0.0),
                                           wall.poisson_ratio.value_or(0.0));
    p.effective_radius_m = a.radius_m();
    p.reduced_mass_kg = a.mass_kg();
    p.contact_distance_m = a.radius_m();
    p.damping_beta = tsuji_beta_for_restitution(wall.restitution);
    model.hertz = p;
  } else {
    // The paper's wall has restitution 1: no dashpot.
    const double k = wall.stiffness_n_per_m;
    const double damping = wall.restitution == 1.0 ? 0.0 : linear_damping_for_restitution(wall.restitution, a.mass_kg(), k);
    model.linear = LinearSpringDashpotParams{k, damping, a.radius_m(), wall.restitution};
  }
  return model;
}

LawContext law_context(const Scene& scene, const ContactModelChoice& choice, std::uint32_t material_a,
                       std::optional<std::uint32_t> material_b) {
  const Material& a = scene.materials[material_a];
  LawContext c;
  c.choice = &choice;
  if (material_b) {
    const Material& b = scene.materials[*material_b];
    c.bodies = "materials " + a.name + " and " + b.name;
    if (has_elastic_constants(a) && has_elastic_constants(b))
      c.effective_shear_modulus_pa =
          mixed_shear_modulus(a.youngs_modulus_pa, a.poisson_ratio, b.youngs_modulus_pa, b.poisson_ratio);
  } else {
    const BottomWallSettings& wall = *scene.bottom_wall;
    c.bodies = "material " + a.name + " and the bottom wall";
    if (has_elastic_constants(a) && wall.youngs_modulus_pa)
      c.effective_shear_modulus_pa = mixed_shear_modulus(a.youngs_modulus_pa, a.poisson_ratio,
                                                         *wall.youngs_modulus_pa, wall.poisson_ratio.value_or(0.0));
  }
  return c;
}

std::optional<LinearSpringDashpot> bottom_wall_law(const Scene& scene) {
  if (!scene.bottom_wall) return std::nullopt;
  return LinearSpringDashpot({scene.bottom_wall->stiffness_n_per_m, 0.0, 0.0});
}

double inverse_mass(const Scene& scene, const ParticleSpec& particle) {
  return particle.prescribed ? 0.0 : 1.0 / scene.materials[particle.material].mass_kg(particle_diameter(scene, particle));
}

double particle_diameter(const Scene& scene, const ParticleSpec& particle) {
  return particle.diameter_m > 0.0 ? particle.diameter_m : scene.materials[particle.material].diameter_m;
}

}  // namespace dem
