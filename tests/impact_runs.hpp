#pragma once
// Single impacts built in code and stepped with velocity Verlet, for the impact benchmarks
// (tests/test_impact_benchmarks.cpp) and the rolling test (tests/test_rolling.cpp): a sphere
// against the bottom wall (at rest, z = 0, n = +z) or two spheres along x, with the scene's
// normal law and a tangential law chosen by name. The measured quantities are what the
// Chung & Ooi (2011) benchmarks report: contact duration, peak overlap and force, the
// velocities and spins after separation.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "dem/integrators/velocity_verlet.hpp"
#include "dem/scene/scene.hpp"
#include "dem/system.hpp"

namespace dem::test {

// A benchmark material (a sphere of it): Chung & Ooi's tables.
struct ImpactMaterial {
  const char* name;
  double radius_m;
  double density_kg_per_m3;
  double youngs_modulus_pa;
  double poisson_ratio;
  double mass_kg() const { return density_kg_per_m3 * 4.0 / 3.0 * std::numbers::pi * radius_m * radius_m * radius_m; }
};

// E* of a sphere on a rigid plane, or of two equal spheres.
inline double wall_modulus(const ImpactMaterial& m) { return m.youngs_modulus_pa / (1.0 - m.poisson_ratio * m.poisson_ratio); }
inline double pair_modulus(const ImpactMaterial& m) { return 0.5 * wall_modulus(m); }

// Undamped Hertz impact at approach speed v (Johnson 1985, sec. 11.4):
//   delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),  F_max = (4/3) E* sqrt(R*) delta_max^(3/2),
//   t_c = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^(5/2)) = 2 (delta_max / v) sqrt(pi) Gamma(7/5) / Gamma(9/10)
//       = 2.9432 delta_max / v = 2.868 (m*^2 / (R* E*^2 v))^(1/5)   (the "2.87" of Chung & Ooi, rounded).
struct HertzImpact {
  double peak_overlap_m, peak_force_n, contact_time_s;
};
inline HertzImpact hertz_impact(double e_star, double r_star, double m_star, double v) {
  const double delta = std::pow(15.0 * m_star * v * v / (16.0 * e_star * std::sqrt(r_star)), 0.4);
  const double integral = std::sqrt(std::numbers::pi) * std::tgamma(1.4) / std::tgamma(0.9);
  return {delta, 4.0 / 3.0 * e_star * std::sqrt(r_star) * delta * std::sqrt(delta), 2.0 * integral * delta / v};
}

// The linear law used beside Hertz in the benchmarks: k_n = the Hertz secant stiffness at the
// peak overlap of the benchmark's impact, F_max / delta_max (the same peak force and overlap).
inline double secant_stiffness(const HertzImpact& h) { return h.peak_force_n / h.peak_overlap_m; }

inline ContactModelChoice no_tangential() { return {}; }
// Cundall-Strack spring, undamped.
inline ContactModelChoice linear_coulomb(double friction, double stiffness_n_per_m) {
  return {"linear_coulomb", {{"friction", friction}, {"stiffness", stiffness_n_per_m}, {"damping", 0.0}}};
}

struct ImpactSetup {
  ImpactMaterial material;
  NormalLawKind normal = NormalLawKind::hertz;
  double linear_stiffness_n_per_m = 0.0;  // for the linear law
  double restitution = 1.0;
  ContactModelChoice tangential;
  ContactModelChoice rolling;
  std::optional<double> gravity_m_per_s2;
};

inline Scene impact_scene(const ImpactSetup& s) {
  Scene scene;
  scene.source_path = "<test>";
  const double d = 2.0 * s.material.radius_m;
  scene.x_length_m = 40.0 * d;
  scene.y_length_m = 40.0 * d;
  Material m;
  m.name = s.material.name;
  m.diameter_m = d;
  m.density_kg_per_m3 = s.material.density_kg_per_m3;
  m.youngs_modulus_pa = s.material.youngs_modulus_pa;
  m.poisson_ratio = s.material.poisson_ratio;
  scene.materials = {m};
  scene.normal_law = s.normal;
  scene.linear = {s.linear_stiffness_n_per_m, s.restitution};
  scene.hertz.restitution = s.restitution;
  scene.tangential = s.tangential;
  scene.rolling = s.rolling;
  scene.gravity_m_per_s2 = s.gravity_m_per_s2;
  scene.skin_m = 0.1 * d;
  scene.end_time_s = 1.0;
  scene.series_interval_s = 1.0;
  return scene;
}

// What an impact measured. Velocities are after separation (free flight: exact at any later step).
struct ImpactOutcome {
  double contact_time_s = 0.0;  // first touch to separation (crossings interpolated within the step)
  double peak_overlap_m = 0.0;
  double peak_force_n = 0.0;    // largest normal contact force seen at a step
  // The integral of |F_n| dt as the steps applied it: velocity Verlet applies
  // (h/2) (F(t_k) + F(t_k+1)) over a step, so J = sum (h/2) (|F_n(t_k)| + |F_n(t_k+1)|). A
  // tangential force held at mu |F_n| at every step gives exactly mu J.
  double absolute_normal_impulse_n_s = 0.0;
  std::vector<Vec3> velocity, angular_velocity;
};

// Steps `system` with velocity Verlet at `dt` until the contact whose overlap and normal
// relative velocity `watch` returns has begun and ended.
template <class Watch>
ImpactOutcome run_impact(System& system, double dt, Watch&& watch) {
  VelocityVerlet verlet(dt);
  ImpactOutcome out;
  auto [overlap, normal_velocity, force] = watch(system);
  bool touched = overlap > 0.0;
  double touch_time = touched ? 0.0 : -1.0;
  for (long step = 0; step < 100000000; ++step) {
    const double t0 = system.time();
    const double overlap0 = overlap, force0 = force;
    verlet.step(system);
    std::tie(overlap, normal_velocity, force) = watch(system);
    out.absolute_normal_impulse_n_s += 0.5 * (system.time() - t0) * (std::abs(force0) + std::abs(force));
    if (!touched && overlap > 0.0) {
      touched = true;
      touch_time = t0 + (system.time() - t0) * (-overlap0) / (overlap - overlap0);
    }
    if (touched) {
      out.peak_overlap_m = std::max(out.peak_overlap_m, overlap);
      out.peak_force_n = std::max(out.peak_force_n, force);
      if (overlap <= 0.0 && overlap0 > 0.0) {
        out.contact_time_s = t0 + (system.time() - t0) * overlap0 / (overlap0 - overlap) - touch_time;
        break;
      }
    }
  }
  const ParticleArrays& p = system.particles();
  out.velocity = p.velocity;
  out.angular_velocity = p.rotates() ? p.angular_velocity : std::vector<Vec3>(p.size());
  return out;
}

// A sphere against the wall at rest (z_w = 0): approach speed v_n, tangential velocity v_t
// along x, spin w; it starts a quarter of a step's travel above the wall.
inline ImpactOutcome wall_impact(const ImpactSetup& s, double normal_speed, double tangential_speed, Vec3 spin,
                                 double dt) {
  Scene scene = impact_scene(s);
  BottomWallSettings wall;
  wall.normal = s.normal;
  wall.stiffness_n_per_m = s.linear_stiffness_n_per_m;
  wall.restitution = s.restitution;
  wall.youngs_modulus_pa = std::numeric_limits<double>::infinity();  // Chung & Ooi's rigid plane
  wall.poisson_ratio = s.material.poisson_ratio;
  scene.bottom_wall = wall;
  const double r = s.material.radius_m, c = 0.5 * scene.x_length_m;
  ParticleSpec p{{c, c, r + 0.25 * normal_speed * dt}, {tangential_speed, 0.0, -normal_speed}, 0, false};
  p.angular_velocity_rad_per_s = spin;
  scene.particles = {p};
  System system(scene);
  return run_impact(system, dt, [r](const System& sys) {
    const ParticleArrays& q = sys.particles();
    return std::tuple{r - q.position[0].z, q.velocity[0].z, q.force[0].z};
  });
}

// Two equal spheres on the x axis approaching at relative speed v_rel (each at v_rel/2),
// spins w0 and w1; they start a quarter of a step's travel apart.
inline ImpactOutcome pair_impact(const ImpactSetup& s, double relative_speed, Vec3 spin0, Vec3 spin1, double dt) {
  Scene scene = impact_scene(s);
  const double r = s.material.radius_m, c = 0.5 * scene.x_length_m;
  const double half = r + 0.125 * relative_speed * dt;
  ParticleSpec a{{c - half, c, c}, {0.5 * relative_speed, 0.0, 0.0}, 0, false};
  ParticleSpec b{{c + half, c, c}, {-0.5 * relative_speed, 0.0, 0.0}, 0, false};
  a.angular_velocity_rad_per_s = spin0;
  b.angular_velocity_rad_per_s = spin1;
  scene.particles = {a, b};
  System system(scene);
  return run_impact(system, dt, [r](const System& sys) {
    const ParticleArrays& q = sys.particles();
    const Vec3 d = q.position[1] - q.position[0];
    const Vec3 n = d * (1.0 / norm(d));
    // Normal relative velocity (> 0 separating) and the force on 1 along the normal from 0.
    return std::tuple{2.0 * r - norm(d), dot(q.velocity[1] - q.velocity[0], n), dot(q.force[1], n)};
  });
}

}  // namespace dem::test
