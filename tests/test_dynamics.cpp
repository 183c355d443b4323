// Dynamics of the fixed-step engine against analytic results and conservation laws.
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

// Two equal particles on the x axis approaching head-on with relative speed v_rel.
Scene head_on_pair(Scene s, double v_rel, std::uint32_t material, double gap_m) {
  const double c = 0.5 * s.x_length_m;
  const double half = 0.5 * (kDiameter + gap_m);
  s.particles = {particle({c - half, c, c}, {0.5 * v_rel, 0, 0}, material),
                 particle({c + half, c, c}, {-0.5 * v_rel, 0, 0}, material)};
  return s;
}

double relative_velocity_x(const System& sys) {
  return sys.particles().velocity[1].x - sys.particles().velocity[0].x;  // > 0 separating
}
// The paper's step: t_c/50 of the linear pair contact (m* = m/2, e = 0.9), 3.17e-8 s.
double paper_step() {
  const double m_star = 0.5 * paper_mass();
  const double k = paper_stiffness();
  return linear_contact_time(k, linear_damping_for_restitution(0.9, m_star, k), m_star) / 50.0;
}

double centre_distance(const System& sys) {
  return sys.particles().position[1].x - sys.particles().position[0].x;
}

}  // namespace

TEST_CASE("binary linear collision gives the scene's restitution at dt = t_c/50") {
  const double v_rel = 0.1;  // m/s, a typical bed impact speed
  Scene scene = head_on_pair(empty_box(0.9), v_rel, 0, 1e-3 * kDiameter);
  System sys(scene);
  const double dt = sys.default_time_step();
  CHECK(dt == doctest::Approx(1.5868e-6 / 50.0).epsilon(1e-4));
  VelocityVerlet verlet(dt);
  // Run until the pair has touched and separated again.
  bool touched = false;
  for (int k = 0; k < 100000; ++k) {
    verlet.step(sys);
    const double r = centre_distance(sys);
    if (r < kDiameter) touched = true;
    if (touched && r > kDiameter) break;
  }
  REQUIRE(touched);
  const double e = relative_velocity_x(sys) / v_rel;
  // 0.1% is the bound; the discretisation error of the contact's start and end
  // (at most one step of t_c/50 each) must stay inside it.
  CHECK(std::abs(e - 0.9) < 0.9e-3);
  MESSAGE("restitution at dt = t_c/50: " << e);
}

TEST_CASE("undamped head-on JKR collision sticks below and separates above the sticking velocity") {
  // Sticking velocity of the undamped law with force-minimum rupture: sqrt(2 W / m*),
  // W = 5.5801e-17 J (DESIGN.md), 5.331e-4 m/s. A 2% margin on either side: the fixed
  // step (t_c/50 of the linear contact, 1/570 of the JKR oscillation period) locates touch
  // and rupture within one step, an energy error of about F_c v dt ~ 1% of W.
  const double v_stick = 5.331e-4;
  for (const double factor : {0.98, 1.02}) {
    CAPTURE(factor);
    Scene scene = empty_box();
    add_cohesion(scene, JkrDamping::none);
    scene = head_on_pair(scene, factor * v_stick, 1, 1e-9);
    System sys(scene);
    REQUIRE(sys.bonds() != nullptr);
    VelocityVerlet verlet(paper_step());
    // JKR oscillation period at zero load is ~2e-5 s; 4e-4 s covers many oscillations.
    for (double t = 0.0; t < 4e-4; t += verlet.step(sys)) {
    }
    const auto events = sys.bonds()->events();
    REQUIRE(events.size() >= 1);
    CHECK(events[0].kind == graph::BondEventKind::formed);
    if (factor < 1.0) {
      CHECK(sys.bonds()->bond_count() == 1);
      CHECK(events.size() == 1);
      CHECK(centre_distance(sys) < kDiameter + 1e-8);
    } else {
      CHECK(sys.bonds()->bond_count() == 0);
      REQUIRE(events.size() == 2);
      CHECK(events[1].kind == graph::BondEventKind::ruptured);
      CHECK(relative_velocity_x(sys) > 0.0);
      // Energy balance: (1/2) m* v_out^2 = (1/2) m* v_in^2 - W, to the same 2% of W.
      const double m_star = 0.5 * paper_mass();
      const double w = 0.5 * m_star * v_stick * v_stick;
      const double v_in = factor * v_stick;
      const double v_out = relative_velocity_x(sys);
      CHECK(std::abs(0.5 * m_star * (v_in * v_in - v_out * v_out) - w) < 0.02 * w);
    }
  }
}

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
  scene.bottom_wall = BottomWallSettings{paper_stiffness()};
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

TEST_CASE("momentum is conserved in a periodic box without walls or gravity") {
  Scene scene = empty_box(0.9);
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // A dense-ish granular gas on a jittered lattice: 10 x 10 x 6 particles, spacing 1.5 d
  // in x, y... packing so that collisions, also across the periodic boundaries, happen.
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 13; ++j)
      for (int i = 0; i < 13; ++i) {
        const Vec3 x{(i + 0.5) * scene.x_length_m / 13.0, (j + 0.5) * scene.y_length_m / 13.0, (k + 0.5) * 1.5 * kDiameter};
        const Vec3 v{0.2 * (unit(rng) - 0.5), 0.2 * (unit(rng) - 0.5), 0.2 * (unit(rng) - 0.5)};
        scene.particles.push_back(particle(x, v));
      }
  System sys(scene);
  const auto momentum = [&] {
    Vec3 p{};
    double scale = 0.0;
    for (std::size_t i = 0; i < sys.particles().size(); ++i) {
      p += sys.particles().velocity[i] * (1.0 / sys.particles().inverse_mass[i]);
      scale += norm(sys.particles().velocity[i]) / sys.particles().inverse_mass[i];
    }
    return std::pair{p, scale};
  };
  const auto [p0, scale0] = momentum();
  VelocityVerlet verlet(sys.default_time_step());
  std::size_t contacts_seen = 0;
  for (int k = 0; k < 20000; ++k) {
    verlet.step(sys);
    if (k % 20 == 0)
      for (const auto& term : sys.pair_terms()) contacts_seen += term->count_contacts(sys.particles(), sys.images());
  }
  const auto [p1, scale1] = momentum();
  CHECK(contacts_seen > 100);  // the gas did collide
  // Pair forces are applied as +f and -f, so momentum changes only by round-off:
  // ~1e-16 per step relative, 2e4 steps -> well under 1e-12 of sum m|v|.
  CHECK(norm(p1 - p0) <= 1e-12 * scale0);
  MESSAGE("momentum change / sum m|v| = " << norm(p1 - p0) / scale0);
}

TEST_CASE("a scene without cohesive particles builds no bond network and no JKR term") {
  Scene scene = empty_box();
  scene.particles = {particle({5e-4, 5e-4, 5e-4}), particle({5e-4 + kDiameter, 5e-4, 5e-4})};
  System sys(scene);
  CHECK(sys.bonds() == nullptr);
  CHECK(sys.cohesive_particles().empty());
  REQUIRE(sys.pair_terms().size() == 1);
  CHECK_FALSE(sys.pair_terms()[0]->cohesive());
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
  CHECK(with_jkr.pair_terms()[0]->cohesive());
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
