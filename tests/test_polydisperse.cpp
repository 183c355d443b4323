// Polydisperse particles (issue 10, point 3): per-particle diameters within one material, the
// pair laws rescaled to each pair's own R* and m*, the neighbour grid sized for the largest
// particle. Scenes are built in code (tests/scene_builders.hpp); diameters are drawn from a
// fixed seed with the engine's raw output (mt19937_64 is specified bit for bit by the C++
// standard, std::uniform_real_distribution is not), so the beds are the same everywhere.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numbers>
#include <random>
#include <string>

#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/velocity_verlet.hpp"
#include "dem/neighbor/pair_list.hpp"
#include "dem/numerical_error.hpp"
#include "dem/system.hpp"
#include "integrator_kinds.hpp"
#include "random_beds.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {

// Uniform in [0, 1) from 53 bits of the engine's output (portable, unlike the distributions).

// A diameter uniform in [0.8 d, 1.2 d].
double polydisperse_diameter(std::mt19937_64& rng) { return kDiameter * (0.8 + 0.4 * unit_draw(rng)); }

double mass_of(const System& sys, std::size_t i) { return 1.0 / sys.particles().inverse_mass[i]; }

Vec3 total_momentum(const System& sys) {
  Vec3 p{};
  for (std::size_t i = 0; i < sys.particles().size(); ++i) p += sys.particles().velocity[i] * mass_of(sys, i);
  return p;
}

// sum m_i |v_i|: the scale a round-off of the momentum sum is relative to.
double momentum_scale(const System& sys) {
  double s = 0.0;
  for (std::size_t i = 0; i < sys.particles().size(); ++i) s += mass_of(sys, i) * norm(sys.particles().velocity[i]);
  return s;
}

double kinetic_energy(const System& sys) {
  double e = 0.0;
  const ParticleArrays& p = sys.particles();
  for (std::size_t i = 0; i < p.size(); ++i) {
    e += 0.5 * mass_of(sys, i) * norm_squared(p.velocity[i]);
    if (p.rotates()) e += 0.5 * norm_squared(p.angular_velocity[i]) / p.inverse_moment_of_inertia[i];
  }
  return e;
}

// Largest overlap / contact distance over the listed pairs now (each pair's own R_i + R_j).
double worst_pair_overlap_fraction(const System& sys) {
  const ParticleArrays& p = sys.particles();
  double worst = 0.0;
  for (const auto& term : sys.pair_terms()) {
    for_each_listed_pair(*term->pair_list(), p.position.data(), sys.images(), [&](const ListedPair& q) {
      const double cd = p.radius[q.i] + p.radius[q.j];
      worst = std::max(worst, (cd - norm(q.d)) / cd);
    });
  }
  return worst;
}

// The paper's friction laws (issue 10, point 6): Coulomb friction mu = 0.3 on a tangential
// spring k_t = 2/7 k_n (the ratio that gives the tangential oscillation of two spheres the
// period of the normal one), sds rolling resistance mu_r = 0.01 with k_r = k_n.
void add_friction(Scene& s, double k_n) {
  s.tangential = {"linear_coulomb", {{"friction", 0.3}, {"stiffness", 2.0 / 7.0 * k_n}, {"damping", 0.0}}};
  s.rolling = {"sds", {{"stiffness", k_n}, {"damping", 0.0}, {"friction", 0.01}}};
}

}  // namespace

// Under the sanitizers (DEM_TEST_SHORT) the settling (1.2e6 steps of 288 particles, 18 s of
// CPU in Release) would take many minutes: Release only; the same pair loop runs there in the
// other cases.
#ifdef DEM_TEST_SHORT
constexpr bool kSkipLongRuns = true;
#else
constexpr bool kSkipLongRuns = false;
#endif

TEST_CASE("a polydisperse bed (0.8-1.2 d) settles on the wall under gravity" * doctest::skip(kSkipLongRuns)) {
  // 6 x 6 x 8 = 288 particles on a loose lattice, 1.3 d apart, each moved sideways by up to
  // 0.04 d in x and y (no two touch: the largest contact distance is 1.2 d), in a periodic
  // box 7.8 d wide; paper material, linear contacts k_n = 2e7 m g / d with e = 0.9, the wall
  // with the same k_n and e = 0.9, gravity 9.81. (Without the sideways offsets the lattice's
  // columns fall straight down and stand: frictionless spheres exactly above each other feel
  // no sideways force. Such a bed of 8 d tall columns also comes to rest, at a packing
  // fraction of 0.32, which the check on the packing fraction below rejects.)
  constexpr int kSide = 6, kLayers = 8;
  constexpr double kSpacing = 1.3 * kDiameter;
  Scene scene = empty_box(0.9);
  scene.x_length_m = scene.y_length_m = kSide * kSpacing;
  scene.gravity_m_per_s2 = 9.81;
  scene.bottom_wall = BottomWallSettings{.stiffness_n_per_m = paper_stiffness()};
  scene.bottom_wall->restitution = 0.9;
  std::mt19937_64 rng(20240610);
  for (int k = 0; k < kLayers; ++k)
    for (int j = 0; j < kSide; ++j)
      for (int i = 0; i < kSide; ++i) {
        const double dx = 0.04 * kDiameter * (2.0 * unit_draw(rng) - 1.0);
        const double dy = 0.04 * kDiameter * (2.0 * unit_draw(rng) - 1.0);
        ParticleSpec p =
            particle({(i + 0.5) * kSpacing + dx, (j + 0.5) * kSpacing + dy, (k + 0.5) * kSpacing + 0.1 * kDiameter});
        p.diameter_m = polydisperse_diameter(rng);
        scene.particles.push_back(p);
      }
  System sys(scene);
  const ParticleArrays& p = sys.particles();
  // The material is not uniform in size: one pair class, its law rescaled to each pair.
  REQUIRE(sys.pair_terms().size() == 1);
  CHECK_FALSE(sys.rotates());
  // The default step is t_c/50 of the lightest pair (two 0.8 d spheres, m* = 0.256 m):
  // below the paper's step by sqrt(0.256 / 0.5) at most. The settling runs at t_c/20 of that
  // pair (omega0 dt = 0.16, far below velocity Verlet's stability limit omega0 dt = 2; the
  // bed's end state is at rest, where the step does not matter), 2.5 times fewer steps.
  CHECK(sys.default_time_step() < paper_step());
  const double dt = 2.5 * sys.default_time_step();
  VelocityVerlet verlet(dt);

  auto potential_energy = [&] {
    double u = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) u += mass_of(sys, i) * 9.81 * p.position[i].z;
    return u;
  };
  const double u0 = potential_energy();
  // Run in blocks of 1e-3 s until the kinetic energy is below 1e-4 of the potential energy
  // released so far, at most 0.15 s (a free fall from the top layer takes 0.013 s).
  // Overlaps: an impact at the largest free-fall speed v = sqrt(2 g h) with h = 10.5 d (0.14
  // m/s) compresses a pair by v sqrt(m*/k_n) and the wall by v sqrt(m/k_n): at most 1.3e-7 m
  // for a 1.2 d sphere on the wall, 2.2e-3 of its radius. A sphere at the bottom of the
  // settled bed carries at most the weight of the ~10 layers above it, overlap 10 m g / k_n
  // = 5e-7 d. The bound 1e-2 of the contact distance leaves room for several impacts meeting
  // on one pair and is ten times below the engine's own limit (System::kOverlapLimitFraction).
  constexpr double kKineticFraction = 1e-4;
  constexpr double kOverlapBound = 1e-2;
  double worst_pair = 0.0, worst_wall = 0.0, ratio = INFINITY, t_settled = 0.0;
  const int steps_per_block = static_cast<int>(std::ceil(1e-3 / dt));
  for (int block = 0; block < 150 && ratio >= kKineticFraction; ++block) {
    for (int s = 0; s < steps_per_block; ++s) {
      verlet.step(sys);
      if (s % 2 == 0) {  // every 2nd step: an impact lasts about 15 steps
        worst_pair = std::max(worst_pair, worst_pair_overlap_fraction(sys));
        for (std::size_t i = 0; i < p.size(); ++i) worst_wall = std::max(worst_wall, (p.radius[i] - p.position[i].z) / p.radius[i]);
      }
    }
    ratio = kinetic_energy(sys) / (u0 - potential_energy());
    t_settled = sys.time();
  }
  const double drop = u0 - potential_energy();
  MESSAGE("settled at t = " << t_settled << " s: KE / (U0 - U) = " << ratio << ", U0 - U = " << drop << " J");
  MESSAGE("largest overlap: pairs " << worst_pair << " of R_i + R_j, wall " << worst_wall << " of R_i");
  CHECK(ratio < kKineticFraction);
  CHECK(worst_pair < kOverlapBound);
  CHECK(worst_wall < kOverlapBound);
  // The bed's top surface: the highest particle's top.
  double z_top = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) z_top = std::max(z_top, p.position[i].z + p.radius[i]);

  // The bed's height from its volume-weighted mean centre height zbar: for a slab of uniform
  // packing fraction between the wall and H, zbar = H/2 (the centres start a radius above the
  // wall and stop a radius below the top: the two offsets cancel). The packing fraction
  // phi = V / (A H) must be that of a random packing: above random loose packing of
  // frictional spheres (0.55) and below 0.68 (random close packing of 0.8-1.2 d spheres is
  // about 0.65; an ordered bed, up to 0.74, would exceed it). A bed of only ~4 layers on a
  // flat wall is layered near the wall, which moves phi by a few percent at most.
  double volume = 0.0, weighted_z = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double v = 4.0 / 3.0 * std::numbers::pi * std::pow(p.radius[i], 3);
    volume += v;
    weighted_z += v * p.position[i].z;
  }
  const double height = 2.0 * weighted_z / volume;
  const double packing = volume / (scene.x_length_m * scene.y_length_m * height);
  MESSAGE("bed height " << height / kDiameter << " d (top surface " << z_top / kDiameter << " d), packing fraction "
                        << packing);
  CHECK(packing > 0.55);
  CHECK(packing < 0.68);
  CHECK(z_top < height + 1.5 * kDiameter);
}

namespace {

// A polydisperse granular gas in the periodic box, no walls, no gravity: 8 x 8 x 4 = 256
// particles 1.25 d apart in a 10 d box, diameters 0.8-1.2 d, velocities uniform in
// +-0.1 m/s per component plus a common drift (0.02, -0.01, 0.005) m/s (so the momentum is
// not zero), angular velocities uniform in +-2000 rad/s (R w up to 0.12 m/s) when rotating.
Scene polydisperse_gas(bool friction) {
  Scene scene = empty_box(0.9);
  scene.x_length_m = scene.y_length_m = 10.0 * kDiameter;
  if (friction) add_friction(scene, paper_stiffness());
  std::mt19937_64 rng(77);
  auto centred = [&](double half_width) { return half_width * (2.0 * unit_draw(rng) - 1.0); };
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 8; ++i) {
        const Vec3 x{(i + 0.5) * 1.25 * kDiameter, (j + 0.5) * 1.25 * kDiameter, (k + 0.5) * 1.25 * kDiameter};
        const Vec3 v = Vec3{centred(0.1), centred(0.1), centred(0.1)} + Vec3{0.02, -0.01, 0.005};
        ParticleSpec s = particle(x, v);
        s.diameter_m = polydisperse_diameter(rng);
        s.angular_velocity_rad_per_s = {centred(2000.0), centred(2000.0), centred(2000.0)};
        scene.particles.push_back(s);
      }
  return scene;
}

// Number of contacts that began during the run: rises of the contact count between steps (a
// lower bound: a contact ending and another beginning in the same step count once).
struct ContactCounter {
  std::size_t previous = 0, begun = 0;
  void see(const System& sys) {
    const std::size_t now = sys.pair_terms()[0]->count_contacts(sys.particles(), sys.images());
    if (now > previous) begun += now - previous;
    previous = now;
  }
};

}  // namespace

TEST_CASE("total momentum of a polydisperse gas in the periodic box is conserved to round-off") {
  // The pair loop adds +F to i and -F to j (pair_term.hpp), torques do not enter the linear
  // momentum, there is no wall and no gravity: sum m v changes only by the round-off of
  // m (h F / m) against h F, about 1e-16 of each particle's momentum change per kick, a random
  // walk over the steps. With ~1e5 kicks of 256 particles that is of order
  // sqrt(1e5 / 256) x 1e-16 = 2e-15 of sum m|v|: 1e-12 (the bound) is far above it.
  for (const bool friction : {false, true}) {
    CAPTURE(friction);
    const Scene scene = polydisperse_gas(friction);
    System sys(scene);
    CHECK(sys.rotates() == friction);
    VelocityVerlet verlet(sys.default_time_step());
    const Vec3 p0 = total_momentum(sys);
    const double scale = momentum_scale(sys);
    double worst = 0.0;
    ContactCounter contacts;
    const int steps = static_cast<int>(std::ceil(2e-3 / sys.default_time_step()));
    for (int s = 0; s < steps; ++s) {
      verlet.step(sys);
      contacts.see(sys);
      if (s % 100 == 0 || s == steps - 1) worst = std::max(worst, norm(total_momentum(sys) - p0) / scale);
    }
    MESSAGE(std::string(friction ? "linear_coulomb + sds" : "frictionless") << ": " << steps << " steps, " << contacts.begun
                                                                  << " contacts begun, worst |P - P0| / sum m|v| = "
                                                                  << worst);
    // Many collisions: at least two per particle.
    CHECK(contacts.begun > 2 * scene.particles.size());
    CHECK(worst < 1e-12);
  }
  // With friction the angular momentum about a point is not conserved in a periodic box:
  // a pair that meets across the boundary exerts its forces at positions a box length apart
  // from where its minimum-image vector puts them (the box is not invariant under rotations,
  // only under translations). Only the linear momentum is; the angular momentum of an
  // isolated pair is checked below.
}

TEST_CASE("an isolated oblique collision of 0.8 d on 1.2 d with friction conserves the angular momentum") {
  // Two spheres of 0.8 d and 1.2 d at the box centre, in their centre-of-mass frame, meeting
  // obliquely (impact parameter 0.5 (R1 + R2), relative speed 0.1 m/s) with spins, under
  // Coulomb friction mu = 0.3 and sds rolling resistance.
  Scene scene = empty_box(0.9);
  add_friction(scene, paper_stiffness());
  const double r1 = 0.4 * kDiameter, r2 = 0.6 * kDiameter;
  const double m1 = bed_material().mass_kg(2.0 * r1), m2 = bed_material().mass_kg(2.0 * r2);
  const double c = 0.5 * scene.x_length_m;
  const double v_rel = 0.1, b = 0.5 * (r1 + r2), gap = 0.02 * kDiameter;
  const double x_apart = std::sqrt((r1 + r2 + gap) * (r1 + r2 + gap) - b * b);
  // Centre of mass at the box centre, at rest.
  const Vec3 x1{c - m2 / (m1 + m2) * x_apart, c - m2 / (m1 + m2) * b, c};
  const Vec3 x2{c + m1 / (m1 + m2) * x_apart, c + m1 / (m1 + m2) * b, c};
  ParticleSpec p1 = particle(x1, {m2 / (m1 + m2) * v_rel, 0, 0});
  ParticleSpec p2 = particle(x2, {-m1 / (m1 + m2) * v_rel, 0, 0});
  p1.diameter_m = 2.0 * r1;
  p2.diameter_m = 2.0 * r2;
  p1.angular_velocity_rad_per_s = {300.0, -800.0, 1500.0};
  p2.angular_velocity_rad_per_s = {-200.0, 400.0, -500.0};
  scene.particles = {p1, p2};
  System sys(scene);
  REQUIRE(sys.rotates());
  const ParticleArrays& p = sys.particles();
  const Vec3 centre{c, c, c};
  // L = sum m (x - c) x v + I w, about the centre of mass (the pair stays far from the box's
  // edges: no position is wrapped).
  auto angular_momentum = [&] {
    Vec3 l{};
    for (std::size_t i = 0; i < 2; ++i)
      l += cross(p.position[i] - centre, p.velocity[i]) * mass_of(sys, i) +
           p.angular_velocity[i] * (1.0 / p.inverse_moment_of_inertia[i]);
    return l;
  };
  const Vec3 l0 = angular_momentum();
  const double dt = sys.default_time_step();
  VelocityVerlet verlet(dt);
  double worst_overlap = 0.0, tangential_impulse = 0.0, worst = 0.0;
  bool touched = false, separated = false;
  int steps_in_contact = 0;
  for (int s = 0; s < 20000 && !separated; ++s) {
    verlet.step(sys);
    const Vec3 d = p.position[0] - p.position[1];
    const double overlap = r1 + r2 - norm(d);
    worst_overlap = std::max(worst_overlap, overlap);
    if (overlap > 0.0) {
      const Vec3 n = d * (1.0 / norm(d));
      tangential_impulse += norm(p.force[0] - n * dot(p.force[0], n)) * dt;
      ++steps_in_contact;
    }
    worst = std::max(worst, norm(angular_momentum() - l0));
    touched = touched || overlap > 0.0;
    separated = touched && overlap < 0.0;
  }
  REQUIRE(separated);
  const double scale = norm(l0);
  MESSAGE("|L0| = " << scale << " kg m^2/s; worst |L - L0| / |L0| over the collision " << worst / scale << " ("
                    << steps_in_contact << " steps in contact, tangential impulse " << tangential_impulse
                    << " N s, largest overlap " << worst_overlap / (r1 + r2) << " of R1 + R2)");
  // Friction acted: a tangential impulse of at least 1e-3 of m* v_rel.
  CHECK(tangential_impulse > 1e-3 * m1 * m2 / (m1 + m2) * v_rel);
  // The torque of the pair's forces about any point: F_i = -F_j act a distance r n apart,
  // the tangential force's torques have arms a_i and a_j (contact_law.hpp), the rolling
  // torques are a couple. Sum: r n x F_t - (a_i + a_j) n x F_t, zero when the arms sum to the
  // centre distance (a_i = R_i - delta/2, a_j = R_j - delta/2: the contact point in the middle
  // of the overlap, as LAMMPS pair granular). Velocity Verlet kicks with h/2 of these forces
  // and torques at each end of a step and drifts, which changes no m x x v (the displacement
  // is parallel to the velocity): L changes only by round-off, about 1e-16 of the terms of
  // L (each up to about m* v_rel (R1 + R2) = 1.6e-15 kg m^2/s, |L0| similar) per kick, over
  // about 70 steps in contact: of order 1e-14 |L0|. Bound 1e-12 |L0|. (Arms R_i and R_j would
  // leave the torque -delta n x F_t: a change of up to delta_max J_t, 1e-4 |L0| here.)
  CHECK(worst < 1e-12 * scale);
}

namespace {

// Two spheres of the bed material with diameters 0.8 d and 1.2 d on the x axis, touching at
// t = 0 (centre distance R1 + R2 exactly), approaching head-on at v_rel in their
// centre-of-mass frame.
Scene bidisperse_head_on(double v_rel, double restitution) {
  Scene s = empty_box(restitution);
  const double d1 = 0.8 * kDiameter, d2 = 1.2 * kDiameter;
  const double m1 = bed_material().mass_kg(d1), m2 = bed_material().mass_kg(d2);
  const double c = 0.5 * s.x_length_m;
  ParticleSpec a = particle({c - 0.5 * d1, c, c}, {m2 / (m1 + m2) * v_rel, 0, 0});
  ParticleSpec b = particle({c + 0.5 * d2, c, c}, {-m1 / (m1 + m2) * v_rel, 0, 0});
  a.diameter_m = d1;
  b.diameter_m = d2;
  s.particles = {a, b};
  return s;
}

struct CollisionOutcome {
  double restitution = 0.0;
  double contact_time_s = 0.0;
};

// The collision at step dt: restitution -v_out/v_in and the contact duration, from t = 0
// (touch, on the step grid) to the zero of the overlap interpolated linearly between the two
// steps around the separation.
CollisionOutcome bidisperse_collision(double dt, double v_rel, double restitution) {
  Scene scene = bidisperse_head_on(v_rel, restitution);
  System sys(scene);
  VelocityVerlet verlet(dt);
  const double contact_distance = 0.5 * (scene.particles[0].diameter_m + scene.particles[1].diameter_m);
  double overlap_before = 0.0, t_before = 0.0;
  for (int k = 0; k < 100000; ++k) {
    verlet.step(sys);
    const double overlap = contact_distance - centre_distance(sys);
    if (overlap < 0.0) {
      CollisionOutcome o;
      o.restitution = relative_velocity_x(sys) / v_rel;
      o.contact_time_s = t_before + (sys.time() - t_before) * overlap_before / (overlap_before - overlap);
      return o;
    }
    overlap_before = overlap;
    t_before = sys.time();
  }
  FAIL("the pair did not separate");
  return {};
}

}  // namespace

TEST_CASE("a bidisperse head-on collision (0.8 d on 1.2 d) has the scene's restitution and its own m*'s contact time") {
  const double e = 0.9, v_rel = 0.1;
  const Material bed = bed_material();
  const double m1 = bed.mass_kg(0.8 * kDiameter), m2 = bed.mass_kg(1.2 * kDiameter);
  const double m_star = m1 * m2 / (m1 + m2);  // 0.395 m, the nominal pair's is 0.5 m
  const double k = paper_stiffness();
  const double gamma = linear_damping_for_restitution(e, m_star, k);
  const double t_c = linear_contact_time(k, gamma, m_star);
  {
    System sys(bidisperse_head_on(v_rel, e));
    // The pair's class is not uniform in size: the law is rescaled to the pair.
    CHECK(sys.pair_terms()[0]->contact_distance() == doctest::Approx(kDiameter).epsilon(1e-15));
  }
  const double dt = t_c / 50.0;
  const CollisionOutcome coarse = bidisperse_collision(dt, v_rel, e);
  const CollisionOutcome fine = bidisperse_collision(0.5 * dt, v_rel, e);
  const double error_coarse = coarse.restitution - e, error_fine = fine.restitution - e;
  MESSAGE("restitution at t_c/50: " << coarse.restitution << " (error " << error_coarse << "), at t_c/100: "
                                    << fine.restitution << " (error " << error_fine << ")");
  MESSAGE("contact time at t_c/50: " << coarse.contact_time_s << " s, at t_c/100: " << fine.contact_time_s
                                     << " s, linear_contact_time(k, gamma(m*), m*) = " << t_c << " s");
  // Velocity Verlet's error here is first order in dt, from the dashpot: its force jumps
  // at touch (the evaluation at delta = 0 gives none, the law gamma v_in) and at separation
  // (from -gamma v_out to 0), each applied for a fraction of a step too long or too short,
  // and it sees the half-step velocity (a lag of dt/2). Each is a relative error of order
  // gamma dt / m* = 2 zeta omega0 dt = 4.2e-3 at t_c/50 (zeta = 0.0335 for e = 0.9,
  // omega0 dt = pi/50); Verlet's smooth error, (omega0 dt)^2 / 24 = 1.6e-4, is below them.
  // Bound 5e-3 e at t_c/50 (measured 1.9e-3 e). With the nominal m* (0.5 m) the dashpot
  // would be sqrt(0.5/0.395) = 1.13 times too strong and e = 0.889: 1.2% off, caught.
  CHECK(std::abs(error_coarse) < 5e-3 * e);
  // Halving the step at least halves the error (first order, plus a smaller second-order part).
  CHECK(std::abs(error_fine) <= 0.5 * std::abs(error_coarse) + 1e-12);
  // Contact time (from touch on the step grid to the overlap's zero, interpolated linearly:
  // an interpolation error of zeta (omega0 dt)^2 / (4 pi) = 1e-5 t_c). The dashpot's
  // half-step lag adds (gamma dt / 2m*) k delta to the restoring force: the contact is
  // stiffer by that fraction and shorter by half of it, zeta omega0 dt / 2 = 1.05e-3 t_c;
  // Verlet's phase error, (omega0 dt)^2 / 24 = 1.6e-4 t_c. Bound 2e-3 t_c at t_c/50
  // (measured 1.2e-3 t_c), halved at t_c/100. The nominal m* would give a contact time
  // sqrt(0.5/0.395) = 1.125 times longer.
  CHECK(std::abs(coarse.contact_time_s - t_c) < 2e-3 * t_c);
  CHECK(std::abs(fine.contact_time_s - t_c) <= 0.5 * std::abs(coarse.contact_time_s - t_c));
}

TEST_CASE("the neighbour grid is sized for the largest particle: large and small ones meet across cells") {
  // One material, diameters 1.2 d and 0.8 d besides the nominal d. Two pairs approach along
  // x from a centre distance 0.05 d beyond contact at 0.1 m/s: a 1.2 d pair (contact
  // distance 1.2 d) and a 1.2 d / 0.8 d pair (1.0 d, its law rescaled to the pair). A grid
  // sized for the nominal d (cells of 20 d / floor(20 d / 1.1 d) = 1.111 d) would put the
  // 1.2 d pair's two particles two cells apart (the first just below the first cell
  // boundary, the second beyond the next one) and miss it; the grid sized for the largest
  // contact distance (1.2 d + skin: cells of 20 d / 15 = 1.333 d) puts them in neighbouring
  // cells. The particles move 0.0375 d before touch, less than skin/2: the lists of t = 0
  // are the ones that must hold the pairs.
  Scene scene = empty_box(0.9);
  const double nominal_cell = scene.x_length_m / std::floor(scene.x_length_m / (kDiameter + scene.skin_m));
  const double gap = 0.05 * kDiameter, v_rel = 0.1;
  struct Pair {
    double d_left, d_right, y;
  };
  const Pair pairs[] = {{1.2 * kDiameter, 1.2 * kDiameter, 5.0 * kDiameter}, {1.2 * kDiameter, 0.8 * kDiameter, 12.0 * kDiameter}};
  for (const Pair& q : pairs) {
    const double x_left = nominal_cell - 0.01 * kDiameter;
    const double x_right = x_left + 0.5 * (q.d_left + q.d_right) + gap;
    // The nominal grid would have the 1.2 d pair two cells apart at t = 0.
    if (q.d_right == q.d_left)
      REQUIRE(static_cast<int>(x_right / nominal_cell) - static_cast<int>(x_left / nominal_cell) == 2);
    ParticleSpec a = particle({x_left, q.y, 5.0 * kDiameter}, {0.5 * v_rel, 0, 0});
    ParticleSpec b = particle({x_right, q.y, 5.0 * kDiameter}, {-0.5 * v_rel, 0, 0});
    a.diameter_m = q.d_left;
    b.diameter_m = q.d_right;
    scene.particles.push_back(a);
    scene.particles.push_back(b);
  }
  // A nominal-size particle far away, so that the material has all three sizes.
  scene.particles.push_back(particle({15.0 * kDiameter, 15.0 * kDiameter, 15.0 * kDiameter}));
  System sys(scene);
  // The class's list range is the largest contact distance, 1.2 d.
  REQUIRE(sys.neighbor_search().config().class_range_m.size() == 1);
  CHECK(sys.neighbor_search().config().class_range_m[0] == doctest::Approx(1.2 * kDiameter).epsilon(1e-15));
  const double dt = sys.default_time_step();
  VelocityVerlet verlet(dt);
  // Free flight until touch at t = gap / v_rel = 5e-5 s; then a repulsive force at once.
  const double t_touch = gap / v_rel;
  bool found[2] = {false, false};
  for (int s = 0; s < static_cast<int>(1.5 * t_touch / dt); ++s) {
    verlet.step(sys);
    const ParticleArrays& p = sys.particles();
    for (int q = 0; q < 2; ++q) {
      const std::size_t i = 2 * q, j = 2 * q + 1;
      const double overlap = p.radius[i] + p.radius[j] - (p.position[j].x - p.position[i].x);
      if (overlap <= 0.0) {
        CHECK(p.force[i].x == 0.0);
      } else if (!found[q]) {
        // The first step in contact: touch was within the last step, and the force pushes i back.
        CHECK(sys.time() >= t_touch * (1.0 - 1e-9));
        CHECK(sys.time() <= t_touch + dt * (1.0 + 1e-9));
        CHECK(p.force[i].x < 0.0);
        CHECK(p.force[j].x == -p.force[i].x);
        found[q] = true;
        MESSAGE("pair " << q << " (" << 2.0 * p.radius[i] / kDiameter << " d, " << 2.0 * p.radius[j] / kDiameter
                        << " d): force " << p.force[i].x << " N at t = " << sys.time() << " s (touch at " << t_touch
                        << " s)");
      }
    }
  }
  CHECK(found[0]);
  CHECK(found[1]);
}

namespace {

// Two cohesive spheres of 0.8 d and 1.2 d (the JKR law rescaled to the pair), touching at
// t = 0 (bonded from the start), with spins that make their contact slide and roll: Coulomb
// friction 0.3 and sds rolling friction on the JKR contact, which the multirate scheme
// evaluates at its macro step (the slow group, docs/architecture.md). No linear contact.
Scene spinning_jkr_pair() {
  Scene scene = empty_box(0.9);
  add_cohesion(scene, JkrDamping::tsuji);
  add_friction(scene, paper_stiffness());
  const double r1 = 0.4 * kDiameter, r2 = 0.6 * kDiameter;
  const double c = 0.5 * scene.x_length_m;
  ParticleSpec p1 = particle({c - r1, c, c}, {}, 1);
  ParticleSpec p2 = particle({c + r2, c, c}, {}, 1);
  p1.diameter_m = 2.0 * r1;
  p2.diameter_m = 2.0 * r2;
  p1.angular_velocity_rad_per_s = {50.0, 0.0, 120.0};
  p2.angular_velocity_rad_per_s = {0.0, -80.0, 0.0};
  scene.particles = {p1, p2};
  return scene;
}

struct SpinningPairRun {
  std::uint64_t steps = 0;
  double worst_l = 0.0, l0 = 0.0;  // |L - L0| and |L0|, about the centre of mass
  double largest_gain_j = 0.0, e0_j = 0.0;
  Vec3 w0;  // the small sphere's spin at the end
  bool bonded = false;
};

// Runs the pair to t = 2e-4 s with `integrator` (or velocity Verlet at `dt` when given).
SpinningPairRun run_spinning_pair(const Scene& scene, double dt = 0.0) {
  System sys(scene);
  const std::unique_ptr<Integrator> integrator =
      dt > 0.0 ? std::make_unique<VelocityVerlet>(dt) : make_integrator(scene, sys);
  const ParticleArrays& p = sys.particles();
  const double m1 = mass_of(sys, 0), m2 = mass_of(sys, 1);
  const Vec3 com = (p.position[0] * m1 + p.position[1] * m2) * (1.0 / (m1 + m2));
  auto angular_momentum = [&] {
    Vec3 l{};
    for (std::size_t i = 0; i < 2; ++i)
      l += cross(p.position[i] - com, p.velocity[i]) * mass_of(sys, i) +
           p.angular_velocity[i] * (1.0 / p.inverse_moment_of_inertia[i]);
    return l;
  };
  SpinningPairRun r;
  const Vec3 l0 = angular_momentum();
  r.l0 = norm(l0);
  r.e0_j = sys.mechanical_energy();
  r.largest_gain_j = -INFINITY;
  while (sys.time() < 2e-4) {
    integrator->step(sys);
    r.worst_l = std::max(r.worst_l, norm(angular_momentum() - l0));
    r.largest_gain_j = std::max(r.largest_gain_j, sys.mechanical_energy() - r.e0_j);
  }
  r.steps = integrator->stats().macro_steps;
  r.w0 = p.angular_velocity[0];
  r.bonded = sys.bonds()->bond_count() == 1;
  return r;
}

std::string text(const Vec3& v) {
  return "(" + std::to_string(v.x) + ", " + std::to_string(v.y) + ", " + std::to_string(v.z) + ")";
}

}  // namespace

TEST_CASE_TEMPLATE("a bidisperse JKR pair with friction, bonded and spinning, keeps its angular momentum", K,
                   DEM_INTEGRATOR_KINDS) {
  const SpinningPairRun r = run_spinning_pair(with_integrator<K>(spinning_jkr_pair()));
  MESSAGE(std::string(K::name) << ": " << r.steps << " macro steps to 2e-4 s; |L - L0| / |L0| = " << r.worst_l / r.l0
                  << "; largest E - E0 = " << r.largest_gain_j << " J (E0 = " << r.e0_j << " J); bonded " << r.bonded
                  << "; spin of the small sphere at the end " << text(r.w0) << " rad/s");
  CHECK(r.bonded);
  // The same argument as for the oblique collision: the torques of the pair cancel about
  // any point (arms summing to the centre distance, rolling torques a couple), and every
  // integrator kicks with forces and torques of one configuration; the multirate scheme's
  // sub-steps move the pair under its central JKR force, which exerts no torque. Round-off:
  // 1e-12.
  CHECK(r.worst_l < 1e-12 * r.l0);
  // Tsuji damping and the friction slider only take energy; the springs of the tangential
  // and rolling laws hold some that System::mechanical_energy does not count, and can give
  // it back: at most (mu F_N)^2 / (2 k_t) + (mu_r F_N)^2 / (2 k_r) with F_N the friction load
  // |F_JKR + 2 F_c| (no_tangential.hpp, contact_force.hpp): 2 F_c at zero load, below 5 F_c
  // with the snap-in's overshoot (F_c = 3 pi gamma R* = 5.7e-8 N): 8e-18 J + 2.5e-21 J.
  // Bound 1e-17 J (measured: the energy never rises above E0).
  CHECK(r.largest_gain_j < 1e-17);
}

// With no linear contact active the multirate scheme grows its macro step, up to max_dt
// (100 dt by default: 2.3e-5 s here), and the tangential and rolling springs of the JKR
// pairs are in its slow group, integrated explicitly at the macro step. Their frequency is
// that of the tangential spring k_t = 440 N/m on the pair: omega_t = sqrt(3.5 k_t / m*) =
// 2.2e6 rad/s with rotation (m* = 3.1e-10 kg), omega_t h = 49 at the grown step (velocity
// Verlet needs omega h < 2; the fixed step's is 0.5). Before main's c492649 (a bond with
// friction counts as an active linear contact, so the step stays at its base) the run took
// 9 macro steps and ended with the spin (50.0, 78.7, 30.3) rad/s; the Coulomb and rolling
// sliders capped the forces, so nothing blew up, but the spins were wrong. Velocity Verlet at
// dt and at dt/4 agree on the spin at the end; the multirate run must agree with them to
// the same tolerance.
TEST_CASE("multirate: friction on a JKR pair alone gives the spins of velocity Verlet") {
  Scene scene = spinning_jkr_pair();
  double dt = 0.0;
  {
    System sys(scene);
    dt = sys.default_time_step();
  }
  const SpinningPairRun coarse = run_spinning_pair(scene, dt);
  const SpinningPairRun fine = run_spinning_pair(scene, 0.25 * dt);
  scene.integrator = IntegratorKind::multirate;
  const SpinningPairRun multirate = run_spinning_pair(scene);
  const double reference_error = norm(coarse.w0 - fine.w0);
  MESSAGE("spin of the small sphere at 2e-4 s: velocity Verlet at dt = " << dt << " s " << text(coarse.w0)
                                                                        << ", at dt/4 " << text(fine.w0)
                                                                        << ", multirate (" << multirate.steps
                                                                        << " macro steps) " << text(multirate.w0));
  // The bonded pair with friction keeps the macro step at its base dt: no fewer steps than
  // velocity Verlet at dt.
  CHECK(multirate.steps >= coarse.steps);
  // Velocity Verlet converges: its error at dt, estimated by the difference to dt/4, is the
  // tolerance (times 4 for the margin).
  CHECK(norm(multirate.w0 - fine.w0) <= 4.0 * reference_error);
}
