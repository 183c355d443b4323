#pragma once
// Small scenes built in code for the physics tests (the same scenes exist as TOML files in
// data/scenes/ for `dem run`). Paper parameters unless a test says otherwise.
#include <cmath>
#include <numbers>

#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/scene/scene.hpp"

namespace dem::test {

constexpr double kDiameter = 1e-4;
constexpr double kRadius = 0.5 * kDiameter;
constexpr double kDensity = 1500.0;
inline double paper_mass() { return kDensity * std::numbers::pi * kDiameter * kDiameter * kDiameter / 6.0; }
inline double paper_stiffness() { return 2e7 * paper_mass() * 9.81 / kDiameter; }

inline Material bed_material() {
  Material m;
  m.name = "bed";
  m.diameter_m = kDiameter;
  m.density_kg_per_m3 = kDensity;
  m.youngs_modulus_pa = 1e8;
  m.poisson_ratio = 0.3;
  return m;
}

inline Material agglomerate_material() {
  Material m = bed_material();
  m.name = "agglomerate";
  m.cohesive = true;
  m.surface_energy_j_per_m2 = 0.25e-3;
  return m;
}

// An empty periodic box 20 d x 20 d with the paper's linear contacts; no gravity, no walls.
inline Scene empty_box(double restitution = 0.9) {
  Scene s;
  s.source_path = "<test>";
  s.x_length_m = 20.0 * kDiameter;
  s.y_length_m = 20.0 * kDiameter;
  s.materials = {bed_material()};
  s.linear = {paper_stiffness(), restitution};
  s.skin_m = 0.1 * kDiameter;
  s.end_time_s = 1e-3;
  s.series_interval_s = 1e-4;
  return s;
}

inline void add_cohesion(Scene& s, JkrDamping damping, RuptureCriterion rupture = RuptureCriterion::force_minimum) {
  s.materials.push_back(agglomerate_material());
  JkrContactSettings jkr;
  jkr.damping = damping;
  jkr.rupture = rupture;
  s.jkr = jkr;
}

// diameter_m 0: these scenes give no per-particle size (the engine sizes particles by material).
inline ParticleSpec particle(Vec3 x, Vec3 v = {}, std::uint32_t material = 0) {
  ParticleSpec p;
  p.position_m = x;
  p.velocity_m_per_s = v;
  p.material = material;
  return p;
}

// A linear bottom wall of stiffness k (the other settings at their defaults).
inline BottomWallSettings linear_wall(double stiffness_n_per_m) {
  BottomWallSettings w;
  w.stiffness_n_per_m = stiffness_n_per_m;
  return w;
}

// Two equal particles on the x axis approaching head-on with relative speed v_rel, with a
// gap between their surfaces.
inline Scene head_on_pair(Scene s, double v_rel, std::uint32_t material, double gap_m) {
  const double c = 0.5 * s.x_length_m;
  const double half = 0.5 * (kDiameter + gap_m);
  s.particles = {particle({c - half, c, c}, {0.5 * v_rel, 0, 0}, material),
                 particle({c + half, c, c}, {-0.5 * v_rel, 0, 0}, material)};
  return s;
}

// The paper's step: t_c/50 of the linear pair contact (m* = m/2, e = 0.9), 3.17e-8 s.
inline double paper_step() {
  const double m_star = 0.5 * paper_mass();
  const double k = paper_stiffness();
  return linear_contact_time(k, linear_damping_for_restitution(0.9, m_star, k), m_star) / 50.0;
}

// For a two-particle scene along x: relative velocity (> 0 separating) and centre distance.
template <class SystemT>
double relative_velocity_x(const SystemT& sys) {
  return sys.particles().velocity[1].x - sys.particles().velocity[0].x;
}
template <class SystemT>
double centre_distance(const SystemT& sys) {
  return sys.particles().position[1].x - sys.particles().position[0].x;
}

}  // namespace dem::test
