// Dynamics of the fixed-step engine against analytic results and conservation laws: what is
// specific to velocity Verlet or to the engine's bookkeeping. The physics checks every
// integrator must pass are written once in tests/test_integrators_shared.cpp.
#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/velocity_verlet.hpp"
#include "dem/system.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;


namespace {

// Energy of one particle over the elastic wall at rest (z_w = 0), with gravity.
double wall_particle_energy(const System& sys) {
  const double m = paper_mass();
  const Vec3& x = sys.particles().position[0];
  const double overlap = std::max(0.0, kRadius - x.z);
  return 0.5 * m * norm_squared(sys.particles().velocity[0]) + m * 9.81 * x.z +
         0.5 * paper_stiffness() * overlap * overlap;
}

Scene particle_over_wall(double height_of_surface_m, double vz) {
  Scene scene = empty_box();
  scene.gravity_m_per_s2 = 9.81;
  scene.bottom_wall = BottomWallSettings{.stiffness_n_per_m = paper_stiffness()};
  scene.particles = {particle({1e-3, 1e-3, kRadius + height_of_surface_m}, {0.0, 0.0, vz})};
  return scene;
}

bool touching_wall(const System& sys) { return sys.particles().position[0].z < kRadius; }

// Worst |E - E0| / (m g h) over 100 consecutive bounces of a particle dropped from h = 0.1 d.
double worst_energy_error_over_100_bounces(double dt) {
  const double drop = 0.1 * kDiameter;
  System sys(particle_over_wall(drop, 0.0));
  VelocityVerlet verlet(dt);
  const double e0 = wall_particle_energy(sys);
  double worst = 0.0;
  int bounces = 0;
  bool in_contact = false;
  while (bounces < 100) {
    verlet.step(sys);
    const bool touching = touching_wall(sys);
    if (in_contact && !touching) {
      ++bounces;
      worst = std::max(worst, std::abs(wall_particle_energy(sys) - e0) / (paper_mass() * 9.81 * drop));
    }
    in_contact = touching;
  }
  return worst;
}

// Energy error of a single bounce, averaged over where in a step the contact begins: 100
// bounces at impact speed sqrt(2 g h), each entering contact at a different fraction
// (k + 1/2)/100 of a step. The per-bounce error depends on that phase, so this average (a
// quadrature over the phase) is the deterministic measure of the step's accuracy.
double phase_averaged_bounce_error(double dt) {
  const double impact_speed = std::sqrt(2.0 * 9.81 * 0.1 * kDiameter);
  double sum = 0.0;
  for (int k = 0; k < 100; ++k) {
    System sys(particle_over_wall(impact_speed * (k + 0.5) / 100.0 * dt, -impact_speed));
    VelocityVerlet verlet(dt);
    const double e0 = wall_particle_energy(sys);
    bool in_contact = false;
    for (;;) {
      verlet.step(sys);
      const bool touching = touching_wall(sys);
      if (in_contact && !touching) break;
      in_contact = touching;
    }
    sum += std::abs(wall_particle_energy(sys) - e0) / (0.5 * paper_mass() * impact_speed * impact_speed);
  }
  return sum / 100.0;
}

}  // namespace

TEST_CASE("a particle bouncing on the elastic wall at rest keeps its energy; the error falls with dt") {
  const double dt = paper_step();
  CHECK(dt == doctest::Approx(3.17e-8).epsilon(2e-3));
  // Over 100 bounces at the paper's step the energy stays within 5e-3 of the bounce energy
  // (the bound; measured about 3.3e-3).
  const double worst = worst_energy_error_over_100_bounces(dt);
  MESSAGE("worst energy error over 100 bounces at t_c/50: " << worst);
  CHECK(worst < 5e-3);
  // Halving the step at least halves the per-bounce error (velocity Verlet across the
  // contact's force kink: second order, measured ratio about 3.6).
  const double coarse = phase_averaged_bounce_error(dt);
  const double fine = phase_averaged_bounce_error(0.5 * dt);
  MESSAGE("phase-averaged bounce energy error: " << coarse << " at t_c/50, " << fine << " at t_c/100");
  CHECK(coarse < 5e-3);
  CHECK(2.0 * fine <= coarse);
}

TEST_CASE("a scene without cohesive particles builds no bond network and no JKR term") {
  Scene scene = empty_box();
  scene.particles = {particle({5e-4, 5e-4, 5e-4}), particle({5e-4 + kDiameter, 5e-4, 5e-4})};
  System sys(scene);
  CHECK(sys.bonds() == nullptr);
  CHECK(sys.cohesive_particles().empty());
  REQUIRE(sys.pair_terms().size() == 1);
  CHECK_FALSE(sys.pair_terms()[0]->bonding());
  CHECK(sys.pair_terms()[0]->name().find("hertz_jkr") == std::string::npos);
  CHECK(sys.bottom_wall() == nullptr);
  CHECK(sys.top_wall() == nullptr);
  CHECK_FALSE(sys.has_gravity());

  Scene cohesive = scene;
  add_cohesion(cohesive, JkrDamping::tsuji);
  cohesive.particles[0].material = 1;
  cohesive.particles[1].material = 1;
  System with_jkr(cohesive);
  REQUIRE(with_jkr.bonds() != nullptr);
  REQUIRE(with_jkr.pair_terms().size() == 1);
  CHECK(with_jkr.pair_terms()[0]->bonding());
  // The two touch at t = 0 (round-off allowance): one bond formed at t = 0.
  CHECK(with_jkr.bonds()->bond_count() == 1);
  REQUIRE(with_jkr.bonds()->event_count() == 1);
  CHECK(with_jkr.bonds()->events()[0].time_s == 0.0);
}

TEST_CASE("a bond's edge carries its formation time and the largest overlap it reached") {
  // An undamped pair at 0.5 v_stick: it sticks and oscillates about the zero-load overlap;
  // the largest overlap must equal the largest overlap seen in the trajectory.
  Scene scene = empty_box();
  add_cohesion(scene, JkrDamping::none);
  const double c = 0.5 * scene.x_length_m;
  const double half = 0.5 * (kDiameter + 1e-9);
  scene.particles = {particle({c - half, c, c}, {1.3e-4, 0, 0}, 1), particle({c + half, c, c}, {-1.3e-4, 0, 0}, 1)};
  System sys(scene);
  VelocityVerlet verlet(paper_step());
  double largest = 0.0;
  for (int k = 0; k < 5000; ++k) {
    verlet.step(sys);
    largest = std::max(largest, kDiameter - centre_distance(sys));
  }
  const graph::Bond* bond = sys.bonds()->bond(0, 1);
  REQUIRE(bond != nullptr);
  CHECK(bond->formed_at_s > 0.0);
  CHECK(bond->formed_at_s == sys.bonds()->events()[0].time_s);
  // Same arithmetic on the same positions: equal to round-off of the distance (1e-18 m).
  CHECK(std::abs(bond->max_overlap_m - largest) < 1e-18);
  // Snapped in with its approach energy, the pair overshoots the zero-load overlap delta0.
  CHECK(bond->max_overlap_m > 2.48386e-9);
}

// The fused kick-drift pass (System::kick_drift, vectorised over contiguous particles): one
// particle in a bed at rest moves by exactly v h, all forces are cleared, and the pass asks for
// a neighbour rebuild exactly when that particle's displacement from the list's reference
// positions exceeds skin/2 (or is not finite). The moving particle is put first, in the middle
// and last (the vector body and its remainder), in a bed of 37 particles (one thread: under the
// grain) and of 2101 (above it, on 1 and 2 threads). Exact comparisons: x + v h is the same
// operation in the test and in the pass; the bound is crossed by 1e-6 of skin/2 either way,
// far above the rounding of a squared distance (1e-16 relative).
TEST_CASE("the kick-drift moves, clears and asks for a rebuild exactly past skin/2") {
  for (const int particles : {37, 2101}) {
    for (const int threads : {1, 2}) {
      if (particles < 2048 && threads > 1) continue;
      set_thread_count(threads);
      for (const double side : {-1.0, 1.0}) {
        for (const int moving : {0, particles / 2, particles - 1}) {
          CAPTURE(particles);
          CAPTURE(threads);
          CAPTURE(side);
          CAPTURE(moving);
          Scene scene = empty_box();
          for (int k = 0; k < particles; ++k)  // 10 x 10 per layer at spacing 2 d: no contacts
            scene.particles.push_back(particle({(1.0 + 2.0 * (k % 10)) * kDiameter, (1.0 + 2.0 * ((k / 10) % 10)) * kDiameter,
                                                (1.0 + 2.0 * (k / 100)) * kDiameter}));
          const double h = 1e-7;
          const double displacement = 0.5 * scene.skin_m * (1.0 + side * 1e-6);
          scene.particles[static_cast<std::size_t>(moving)].velocity_m_per_s = {0.6 * displacement / h, 0.0,
                                                                                 -0.8 * displacement / h};
          System system(scene);
          const std::vector<Vec3> x0 = system.particles().position;
          const std::vector<Vec3> v0 = system.particles().velocity;
          for (Vec3& f : system.particles().force) f = {1.0, 2.0, 3.0};  // forces the pass reads, then clears
          const bool due = system.kick_drift(0.0, h);
          CHECK(due == (side > 0.0));
          const ParticleArrays& p = system.particles();
          std::size_t moved = 0, uncleared = 0;
          for (std::size_t i = 0; i < p.size(); ++i) {
            moved += !(p.position[i] == x0[i] + v0[i] * h);
            uncleared += !(p.force[i] == Vec3{});
          }
          CHECK(moved == 0);
          CHECK(uncleared == 0);
        }
      }
      // A NaN velocity: due whatever the bound.
      Scene scene = empty_box();
      for (int k = 0; k < particles; ++k)
        scene.particles.push_back(particle({(1.0 + 2.0 * (k % 10)) * kDiameter, (1.0 + 2.0 * ((k / 10) % 10)) * kDiameter,
                                            (1.0 + 2.0 * (k / 100)) * kDiameter}));
      System system(scene);
      system.particles().velocity[static_cast<std::size_t>(particles / 3)].y = std::nan("");
      CHECK(system.kick_drift(0.0, 1e-12));
      set_thread_count(1);
    }
  }
}
