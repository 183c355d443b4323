// The physics checks every integrator must pass, written once over the integrator kinds
// (tests/integrator_kinds.hpp) and run through make_integrator.
#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <random>
#include <string>

#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/system.hpp"
#include "integrator_kinds.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;


TEST_CASE_TEMPLATE("binary linear collision gives the scene's restitution at the default step", K,
                   DEM_INTEGRATOR_KINDS) {
  const double v_rel = 0.1;  // m/s, a typical bed impact speed
  const Scene scene = with_integrator<K>(head_on_pair(empty_box(0.9), v_rel, 0, 1e-3 * kDiameter));
  System sys(scene);
  const auto integrator = make_integrator(scene, sys);
  // Touch after 1e-6 s, contact t_c = 1.59e-6 s: 100 steps of t_c/50; the budget is 1e4.
  bool touched = false, separated = false;
  for (int k = 0; k < 10000 && !separated; ++k) {
    integrator->step(sys);
    const double r = centre_distance(sys);
    touched = touched || r < kDiameter;
    separated = touched && r > kDiameter;
  }
  REQUIRE(separated);
  const double e = relative_velocity_x(sys) / v_rel;
  // 0.1% is the bound: the contact's start and end fall inside steps of t_c/50.
  CHECK(std::abs(e - 0.9) < 0.9e-3);
  MESSAGE(std::string(K::name) << ": restitution " << e);
}

TEST_CASE_TEMPLATE("momentum is conserved in a periodic box without walls or gravity", K, DEM_INTEGRATOR_KINDS) {
  Scene scene = with_integrator<K>(empty_box(0.9));
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // A granular gas of 1014 particles (13 x 13 x 6, 1.54 d apart in x and y, 1.5 d in z)
  // with speeds up to 0.17 m/s: collisions, also across the periodic boundaries.
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 13; ++j)
      for (int i = 0; i < 13; ++i) {
        const Vec3 x{(i + 0.5) * scene.x_length_m / 13.0, (j + 0.5) * scene.y_length_m / 13.0, (k + 0.5) * 1.5 * kDiameter};
        const Vec3 v{0.2 * (unit(rng) - 0.5), 0.2 * (unit(rng) - 0.5), 0.2 * (unit(rng) - 0.5)};
        scene.particles.push_back(particle(x, v));
      }
  System sys(scene);
  const auto integrator = make_integrator(scene, sys);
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
  // 2e4 default steps (6.3e-4 s), in blocks of 20 steps' time with a contact count after each.
  const double block = 20.0 * sys.default_time_step();
  std::size_t contacts_seen = 0;
  for (int b = 1; b <= 1000; ++b) {
    integrator->advance_to(sys, b * block, 100000);
    REQUIRE(sys.time() >= b * block * (1.0 - 1e-12));
    for (const auto& term : sys.pair_terms()) contacts_seen += term->count_contacts(sys.particles(), sys.images());
  }
  const auto [p1, scale1] = momentum();
  CHECK(contacts_seen > 100);  // the gas did collide
  // Pair forces are applied as +f and -f, so momentum changes only by round-off, about
  // 1e-16 of sum m|v| per step: 2e4 steps stay well under 1e-12.
  CHECK(norm(p1 - p0) <= 1e-12 * scale0);
  MESSAGE(std::string(K::name) << ": momentum change / sum m|v| = " << norm(p1 - p0) / scale0 << ", contacts seen "
                  << contacts_seen);
}

TEST_CASE_TEMPLATE("a particle bouncing on the elastic wall at rest keeps its energy over 100 bounces", K,
                   DEM_INTEGRATOR_KINDS) {
  // Dropped from h = 0.1 d (surface above the wall) with gravity; each bounce lasts the
  // wall contact time pi sqrt(m/k) = 2.2e-6 s, each flight 2 sqrt(2h/g) = 2.9e-3 s.
  const double drop = 0.1 * kDiameter;
  Scene scene = empty_box();
  scene.gravity_m_per_s2 = 9.81;
  scene.bottom_wall = linear_wall(paper_stiffness());
  scene.particles = {particle({1e-3, 1e-3, kRadius + drop})};
  // The paper's step, as in test_dynamics. The scene's default, t_c/50 of the wall contact
  // (4.49e-8 s), makes the contact last a whole number of steps; its entry and exit errors
  // then cancel unusually well (docs/validation.md) and the check would say less.
  scene.dt_s = paper_step();
  scene = with_integrator<K>(scene);
  System sys(scene);
  const auto integrator = make_integrator(scene, sys);
  const double m = paper_mass();
  const auto energy = [&] {
    const Vec3& x = sys.particles().position[0];
    const double overlap = std::max(0.0, kRadius - x.z);
    return 0.5 * m * norm_squared(sys.particles().velocity[0]) + m * 9.81 * x.z +
           0.5 * paper_stiffness() * overlap * overlap;
  };
  const double e0 = energy();
  // A bounce is a turn of v_z from down to up; its energy is read at the first step end
  // after it out of contact (whatever the integrator's steps, a bounce turns v_z).
  double worst = 0.0;
  int bounces = 0;
  bool rising = false, pending = false;
  std::uint64_t steps = 0;
  const std::uint64_t budget = 20'000'000;  // 100 bounces are 0.29 s, 9e6 steps of 3.17e-8 s
  while (bounces < 100 && steps < budget) {
    integrator->step(sys);
    ++steps;
    const bool now_rising = sys.particles().velocity[0].z > 0.0;
    if (now_rising && !rising) pending = true;
    rising = now_rising;
    if (pending && sys.particles().position[0].z >= kRadius) {
      pending = false;
      ++bounces;
      worst = std::max(worst, std::abs(energy() - e0) / (m * 9.81 * drop));
    }
  }
  REQUIRE(bounces == 100);
  // 5e-3 of the bounce energy m g h is the bound (test_dynamics: 1.8e-3 for Verlet).
  CHECK(worst < 5e-3);
  MESSAGE(std::string(K::name) << ": worst energy error over 100 bounces " << worst << " of m g h, " << steps << " steps");
}

TEST_CASE_TEMPLATE("undamped head-on JKR collision sticks at 0.98 and separates at 1.02 of the sticking velocity",
                   K, DEM_INTEGRATOR_KINDS) {
  // Sticking velocity of the undamped law with force-minimum rupture: sqrt(2 W / m*),
  // W = 5.5801e-17 J (docs/physics.md), 5.331e-4 m/s.
  const double v_stick = 5.331e-4;
  const double m_star = 0.5 * paper_mass();
  const double w = 0.5 * m_star * v_stick * v_stick;
  for (const double factor : {0.98, 1.02}) {
    CAPTURE(factor);
    Scene scene = empty_box();
    add_cohesion(scene, JkrDamping::none);
    scene = head_on_pair(scene, factor * v_stick, 1, 1e-9);
    scene.dt_s = paper_step();  // the bed's step (a JKR-only scene would default to its own)
    scene = with_integrator<K>(scene);
    System sys(scene);
    REQUIRE(sys.bonds() != nullptr);
    const auto integrator = make_integrator(scene, sys);
    // The JKR oscillation period at zero load is about 3e-5 s; 4e-4 s covers many of
    // them. 1.3e4 steps of 3.17e-8 s; the budget is 1e6 macro steps.
    integrator->advance_to(sys, 4e-4, 1'000'000);
    REQUIRE(sys.time() >= 4e-4);
    const auto events = sys.bonds()->events();
    REQUIRE(events.size() >= 1);
    CHECK(events[0].kind == graph::BondEventKind::formed);
    if (factor < 1.0) {
      CHECK(sys.bonds()->bond_count() == 1);
      CHECK(events.size() == 1);
      // Bonded: the centres stay within the rupture overlap (9.9e-10 m) of contact.
      CHECK(centre_distance(sys) < kDiameter + 1e-9);
    } else {
      CHECK(sys.bonds()->bond_count() == 0);
      REQUIRE(events.size() == 2);
      CHECK(events[1].kind == graph::BondEventKind::ruptured);
      const double v_out = relative_velocity_x(sys);
      CHECK(v_out > 0.0);
      // Energy balance: (1/2) m* v_out^2 = (1/2) m* v_in^2 - W.
      const double v_in = factor * v_stick;
      const double error = std::abs(0.5 * m_star * (v_in * v_in - v_out * v_out) - w) / w;
      CHECK(error < K::jkr_work_tolerance);
      MESSAGE(std::string(K::name) << ": work of separation error " << error << " of W");
    }
  }
}
