#include "reference_problems.hpp"

#include <chrono>
#include <cmath>
#include <numbers>

#include "dem/contact/pair_models.hpp"
#include "dem/integrators/arkode_reference.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/system.hpp"

namespace dem::problems {

namespace {

constexpr double kDiameter = 1e-4;
constexpr double kRadius = 0.5 * kDiameter;

Material grain(bool cohesive) {
  Material m;
  m.name = cohesive ? "grain" : "bed";
  m.diameter_m = kDiameter;
  m.density_kg_per_m3 = 1500.0;
  m.youngs_modulus_pa = 1e8;
  m.poisson_ratio = 0.3;
  m.cohesive = cohesive;
  m.surface_energy_j_per_m2 = cohesive ? 0.25e-3 : 0.0;
  return m;
}

Scene base_scene(double box_m, JkrDamping damping) {
  Scene s;
  s.source_path = "<problem>";
  s.x_length_m = s.y_length_m = box_m;
  s.materials = {grain(true)};
  s.linear = {1540.9512, 0.9};
  JkrContactSettings jkr;
  jkr.damping = damping;
  s.jkr = jkr;
  s.skin_m = 0.1 * kDiameter;
  s.series_interval_s = 1e-4;
  return s;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

double sticking_velocity() {
  const Scene s = base_scene(1e-3, JkrDamping::none);
  const PairModel model = pair_model(s, 0, 0);
  const HertzJkr law(*model.jkr);
  const double work = -law.elastic_work(law.rupture_overlap(), 0.0);
  return std::sqrt(2.0 * work / model.reduced_mass_kg);
}

std::vector<double> head_on_speeds() {
  std::vector<double> speeds;
  const double v = sticking_velocity();
  for (int k = 0; k < 20; ++k) speeds.push_back(0.5 * v * std::pow(2000.0, k / 19.0));
  return speeds;
}

Scene head_on_jkr(double speed, JkrDamping damping) {
  Scene s = base_scene(1e-3, damping);
  const double c = 5e-4, half = 0.5 * (kDiameter + 1e-9);
  s.particles = {{{c - half, c, c}, {0.5 * speed, 0, 0}, 0, false, kDiameter, {}}, {{c + half, c, c}, {-0.5 * speed, 0, 0}, 0, false, kDiameter, {}}};
  s.end_time_s = head_on_end_time(speed);
  return s;
}

double head_on_end_time(double speed) {
  // Touch after 1e-9 m / speed; a contact lasts at most ~3e-5 s at these speeds (JKR
  // oscillation half-period 1.2e-5 s); stop when the pair is well apart or, for a sticking
  // pair, after several oscillations.
  return 1e-9 / speed + 1e-4;
}

Scene pulled_dimer(double speed) {
  Scene s = base_scene(1e-3, JkrDamping::none);
  const double c = 5e-4;
  s.particles = {{{c - kRadius, c, c}, {-0.5 * speed, 0, 0}, 0, true, kDiameter, {}}, {{c + kRadius, c, c}, {0.5 * speed, 0, 0}, 0, true, kDiameter, {}}};
  s.end_time_s = 2e-9 / speed;
  return s;
}

Scene chain_on_wall() {
  Scene s = base_scene(1e-3, JkrDamping::tsuji);
  s.gravity_m_per_s2 = 9.81;
  s.bottom_wall = BottomWallSettings{};
  s.bottom_wall->stiffness_n_per_m = 1540.9512;
  VibrationSettings vib;
  vib.frequency_hz = 100.0;
  vib.amplitude_m = 6.5623e-4;  // phi = 17
  vib.phi = 17.0;
  s.vibration = vib;
  const double c = 5e-4;
  for (int k = 0; k < 5; ++k)
    s.particles.push_back({{c, c, kRadius + 0.2 * kDiameter + k * kDiameter}, {}, 0, false, kDiameter, {}});
  s.end_time_s = kChainEndTime;
  return s;
}

Outcome run_engine(const Scene& scene, double end_time_s) {
  const auto start = std::chrono::steady_clock::now();
  System system(scene);
  auto integrator = make_integrator(scene, system);
  while (integrator->advance_to(system, end_time_s, 1'000'000) > 0) {
  }
  Outcome out;
  out.wall_seconds = seconds_since(start);
  const ParticleArrays& p = system.particles();
  out.velocity.resize(p.size());
  out.position.resize(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    out.velocity[p.id[i]] = p.velocity[i];
    out.position[p.id[i]] = p.position[i];
  }
  if (system.bonds()) out.bond_events.assign(system.bonds()->events().begin(), system.bonds()->events().end());
  return out;
}

Outcome run_reference(const Scene& scene, double end_time_s) {
  const auto start = std::chrono::steady_clock::now();
  ArkodeReference reference(scene);
  reference.advance_to(end_time_s);
  Outcome out;
  out.wall_seconds = seconds_since(start);
  out.velocity = reference.velocities();
  out.position = reference.positions();
  out.bond_events = reference.bond_events();
  return out;
}

}  // namespace dem::problems
