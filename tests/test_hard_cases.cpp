// Hard cases for every integrator (tests/integrator_kinds.hpp): scenes at the edges of the
// engine's stated range. Each asserts a finite state at every step, an energy that never
// gains more than a stated bound, and termination within a step budget, besides its own
// physics. Paper parameters (tests/scene_builders.hpp) unless a case says otherwise.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "integrator_kinds.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kG = 9.81;

bool all_finite(const System& sys) {
  const ParticleArrays& p = sys.particles();
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3& x = p.position[i];
    const Vec3& v = p.velocity[i];
    if (!std::isfinite(x.x) || !std::isfinite(x.y) || !std::isfinite(x.z) || !std::isfinite(v.x) ||
        !std::isfinite(v.y) || !std::isfinite(v.z))
      return false;
  }
  return true;
}

double kinetic_energy(const System& sys) {
  const ParticleArrays& p = sys.particles();
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) e += 0.5 * norm_squared(p.velocity[i]) / p.inverse_mass[i];
  return e;
}

// Overlap of the pair (0, 1) as the engine computes it: contact distance - |x_0 - x_1|.
double pair_overlap(const System& sys) {
  const Vec3 d = sys.particles().position[0] - sys.particles().position[1];
  return kDiameter - std::sqrt(norm_squared(d));
}
double closing_speed(const System& sys) {  // -(v_0 - v_1).n_01 for the pair on the x axis
  return sys.particles().velocity[0].x - sys.particles().velocity[1].x;
}

// The damped linear oscillator delta'' + 2 beta delta' + omega0^2 delta = 0 of a linear
// contact with reduced mass m*: omega0^2 = k/m*, beta = gamma/(2 m*).
struct LinearOscillator {
  double omega0, beta, omega_d;
  LinearOscillator(double k, double gamma, double m_star)
      : omega0(std::sqrt(k / m_star)), beta(gamma / (2.0 * m_star)), omega_d(std::sqrt(k / m_star - beta * beta)) {}
  // Largest overlap after entering at closing speed v (delta(0) = 0, delta'(0) = v).
  double max_overlap(double v) const {
    const double t = std::atan2(omega_d, beta) / omega_d;
    return v / omega_d * std::exp(-beta * t) * std::sin(omega_d * t);
  }
  // Speed at separation (delta = 0) after release at rest from overlap delta0.
  double release_speed(double delta0) const {
    const double t = (kPi - std::atan2(omega_d, beta)) / omega_d;
    return delta0 * omega0 * omega0 / omega_d * std::exp(-beta * t) * std::sin(omega_d * t);
  }
};

}  // namespace

// ---------------------------------------------------------------------------------------
// a. Head-on linear collision at 10 m/s, 100 times the bed's typical impact speed.
TEST_CASE_TEMPLATE("hard case a: head-on linear collision at 10 m/s", K, DEM_INTEGRATOR_KINDS) {
  const double v_rel = 10.0;
  const Scene scene = with_integrator<K>(head_on_pair(empty_box(0.9), v_rel, 0, 1e-3 * kDiameter));
  System sys(scene);
  const auto integrator = make_integrator(scene, sys);
  const double m_star = 0.5 * paper_mass();
  const double k = paper_stiffness();
  const LinearOscillator osc(k, linear_damping_for_restitution(0.9, m_star, k), m_star);
  const auto energy = [&] {
    const double overlap = std::max(0.0, pair_overlap(sys));
    return kinetic_energy(sys) + 0.5 * k * overlap * overlap;
  };
  const double ke0 = kinetic_energy(sys);
  CHECK(ke0 == doctest::Approx(0.5 * m_star * v_rel * v_rel).epsilon(1e-12));
  double worst_overlap = 0.0, worst_gain = -INFINITY;
  bool touched = false, separated = false, finite = true;
  int steps = 0;
  // Touch after 1e-8 s, contact 1.6e-6 s: 51 steps of t_c/50. Budget 1e4.
  for (; steps < 10000 && !separated && finite; ++steps) {
    integrator->step(sys);
    finite = all_finite(sys);
    const double overlap = pair_overlap(sys);
    worst_overlap = std::max(worst_overlap, overlap);
    worst_gain = std::max(worst_gain, energy() - ke0);
    touched = touched || overlap > 0.0;
    separated = touched && overlap < 0.0;
  }
  REQUIRE(finite);
  REQUIRE(separated);
  const double ke1 = kinetic_energy(sys);
  const double expected_overlap = osc.max_overlap(v_rel);
  const double omega_dt = osc.omega0 * integrator->next_step_size();
  MESSAGE(std::string(K::name) << ": max overlap " << worst_overlap / kDiameter << " d (damped oscillator: "
                  << expected_overlap / kDiameter << " d), KE after/before " << ke1 / ke0
                  << ", largest energy gain " << worst_gain / ke0 << " of KE0, " << steps << " steps");
  // The engine's bound is 0.1 d; the damped oscillator gives 0.0479 d (measured 0.04793 d).
  // Read at step ends, the peak is missed by at most (omega0 dt)^2/8 = 4.9e-4 of it; 2e-3
  // allows Verlet's own amplitude error, of the same order.
  CHECK(worst_overlap < System::kOverlapLimitFraction * kDiameter);
  CHECK(std::abs(worst_overlap - expected_overlap) < 2e-3 * expected_overlap);
  // The dashpot only dissipates: KE after <= KE before, and it is e^2 = 0.81 of it to 1%
  // (the brief's bound; measured 0.80935).
  CHECK(ke1 <= ke0);
  CHECK(std::abs(ke1 / ke0 - 0.81) < 0.01 * 0.81);
  // The energy KE + (1/2) k delta^2 read at step ends never exceeds KE0 by more than
  // (omega0 dt)^2 = 3.9e-3 of it. Verlet conserves the shadow energy
  // H = (1/2) m* v^2 + (1/2) k delta^2 (1 - (omega0 dt)^2/4) of the spring, so an elastic
  // contact entered at KE0 reads up to KE0 (1 + (omega0 dt)^2/4) at its deepest; the
  // entry step's own error is of the same order, and the dashpot only removes energy
  // (measured: never above KE0; the largest E - KE0 is -5.1e-3 KE0, after the first step,
  // the dashpot having worked since touch).
  CHECK(worst_gain <= omega_dt * omega_dt * ke0);
}

// ---------------------------------------------------------------------------------------
// b. Two particles placed with an overlap of 0.05 d, at rest: the spring pushes them apart.
TEST_CASE_TEMPLATE("hard case b: a pair released at rest from an overlap of 0.05 d separates", K,
                   DEM_INTEGRATOR_KINDS) {
  const double delta0 = 0.05 * kDiameter;
  for (const double restitution : {0.9, 1.0}) {
    CAPTURE(restitution);
    const Scene scene = with_integrator<K>(head_on_pair(empty_box(restitution), 0.0, 0, -delta0));
    System sys(scene);
    const auto integrator = make_integrator(scene, sys);
    const double m_star = 0.5 * paper_mass();
    const double k = paper_stiffness();
    const LinearOscillator osc(k, linear_damping_for_restitution(restitution, m_star, k), m_star);
    const double u0 = 0.5 * k * delta0 * delta0;  // 1.93e-8 J
    CHECK(pair_overlap(sys) == doctest::Approx(delta0).epsilon(1e-9));
    const auto energy = [&] {
      const double overlap = std::max(0.0, pair_overlap(sys));
      return kinetic_energy(sys) + 0.5 * k * overlap * overlap;
    };
    double worst_gain = -INFINITY;
    bool separated = false, finite = true;
    int steps = 0;
    // Half a contact, 25 steps of t_c/50. Budget 1e4.
    for (; steps < 10000 && !separated && finite; ++steps) {
      integrator->step(sys);
      finite = all_finite(sys);
      worst_gain = std::max(worst_gain, energy() - u0);
      separated = pair_overlap(sys) < 0.0;
    }
    REQUIRE(finite);
    REQUIRE(separated);
    CHECK(closing_speed(sys) < 0.0);  // moving apart
    const double ke1 = kinetic_energy(sys);
    const double v_expected = osc.release_speed(delta0);
    const double ke_expected = 0.5 * m_star * v_expected * v_expected;
    const double omega_dt = osc.omega0 * integrator->next_step_size();
    MESSAGE(std::string(K::name) << ", e = " << restitution << ": KE after / U0 = " << ke1 / u0 << " (oscillator: "
                    << ke_expected / u0 << "), largest energy gain " << worst_gain / u0 << " of U0, " << steps
                    << " steps");
    // The final KE matches the damped (or undamped) oscillator to (omega0 dt)^2 = 3.9e-3,
    // Verlet's second-order error over half an oscillation: starting at rest, its
    // full-step velocities misstate the conserved energy by (omega0 dt)^2/4 = 9.9e-4
    // (measured 9.7e-4 with e = 1), and the dashpot's half-step velocity adds an error of
    // the same order (measured 2.0e-3 with e = 0.9).
    CHECK(std::abs(ke1 - ke_expected) < omega_dt * omega_dt * ke_expected);
    // No energy from nowhere: the energy never exceeds U0 = (1/2) k delta0^2 beyond
    // round-off (1e-12 U0; the energy is a sum of a few terms of at most U0, each good to an
    // ulp). For the linear spring, velocity Verlet conserves exactly the shadow energy
    // H = (1/2) m* v^2 + (1/2) k delta^2 (1 - (omega0 dt)^2/4); released at rest that is
    // U0 (1 - 9.9e-4), and the energy read at step ends, H + (omega0 dt)^2/4 (1/2) k delta^2,
    // reaches U0 only at the release point. The dashpot (e = 0.9) only lowers it. The step
    // that crosses separation adds an error of its own, far below the 9.9e-4 margin here
    // (the crossing falls at 0.986 of the 25th step): measured KE/U0 = 0.99903 with e = 1.
    CHECK(worst_gain <= 1e-12 * u0);
    CHECK(ke1 <= u0 * (1.0 + 1e-12));
  }
}

// ---------------------------------------------------------------------------------------
// c. A JKR pair released exactly at its rupture overlap (the force minimum, -F_c): a gap
// of 9.86e-10 m, bonded by hand.
namespace {

struct RupturePair {
  HertzJkr law;
  std::unique_ptr<System> sys;
};

RupturePair pair_at_rupture_overlap(JkrDamping damping, IntegratorKind kind) {
  Scene scene = empty_box();
  add_cohesion(scene, damping);
  HertzJkr law(*pair_model(scene, 1, 1).jkr);
  const double delta_r = law.rupture_overlap();  // < 0: a gap
  scene = head_on_pair(scene, 0.0, 1, -delta_r);
  scene.dt_s = paper_step();
  scene.integrator = kind;
  auto sys = std::make_unique<System>(scene);
  REQUIRE(sys->bonds() != nullptr);
  REQUIRE(sys->bonds()->bond_count() == 0);  // a gap: no touch at construction
  // Positions are rounded to doubles; move particle 1 by ulps until the overlap the engine
  // computes is the rupture overlap or the nearest above it (a bond breaks strictly below).
  std::vector<Vec3> x = sys->particles().position;
  int ulps = 0;
  for (; ulps < 1000 && kDiameter - std::sqrt(norm_squared(x[0] - x[1])) < delta_r; ++ulps)
    x[1].x = std::nextafter(x[1].x, x[0].x);
  REQUIRE(kDiameter - std::sqrt(norm_squared(x[0] - x[1])) >= delta_r);
  MESSAGE("placed at overlap " << kDiameter - std::sqrt(norm_squared(x[0] - x[1])) << " m, rupture overlap " << delta_r
                               << " m (particle 1 moved by " << ulps << " ulps)");
  graph::BondEvent formed;
  formed.time_s = 0.0;
  formed.i = 0;
  formed.j = 1;
  formed.kind = graph::BondEventKind::formed;
  formed.overlap_m = kDiameter - std::sqrt(norm_squared(x[0] - x[1]));
  sys->bonds()->record(formed);
  sys->set_particle_state(x, sys->particles().velocity, 0.0);  // the pair terms re-read the bond
  return {law, std::move(sys)};
}

}  // namespace

TEST_CASE_TEMPLATE("hard case c: a JKR pair released at its rupture overlap stays bonded", K, DEM_INTEGRATOR_KINDS) {
  SUBCASE("undamped: it oscillates between the rupture overlap and the far turning point") {
    auto [law, sys] = pair_at_rupture_overlap(JkrDamping::none, K::kind);
    const auto integrator = make_integrator(sys->scene(), *sys);
    const double delta_r = law.rupture_overlap();
    REQUIRE(sys->bonds()->bond_count() == 1);
    // At the force minimum the force is -F_c: attractive, along +x on particle 0.
    CHECK(sys->particles().force[0].x == doctest::Approx(law.pull_off_force()).epsilon(1e-6));
    CHECK(sys->particles().force[1].x == doctest::Approx(-law.pull_off_force()).epsilon(1e-6));
    const double m_star = 0.5 * paper_mass();
    const double w = -law.elastic_work(delta_r, 0.0);  // work of separation, 5.58e-17 J
    // Energy relative to the start (at rest at delta_r): (1/2) m* v^2 + int_{delta_r}^{delta} F.
    const auto energy = [&] {
      const double v = closing_speed(*sys);
      return 0.5 * m_star * v * v + law.elastic_work(delta_r, pair_overlap(*sys));
    };
    const double e0 = energy();
    // The far turning point: the overlap above zero load where int_{delta_r}^{delta} F = 0
    // (bisection on the closed-form work).
    double lo = law.zero_load_overlap(), hi = 10.0 * law.zero_load_overlap();
    REQUIRE(law.elastic_work(delta_r, hi) > 0.0);
    for (int k = 0; k < 200; ++k) {
      const double mid = 0.5 * (lo + hi);
      (law.elastic_work(delta_r, mid) > 0.0 ? hi : lo) = mid;
    }
    const double turning = 0.5 * (lo + hi);
    double worst_error = 0.0, largest = -1.0, smallest = 1.0;
    bool finite = true, bonded = true;
    const double t_end = 3e-4;  // 12 oscillations (period 2.5e-5 s): 9500 steps
    std::uint64_t steps = 0;
    for (; steps < 1'000'000 && sys->time() < t_end && finite && bonded; ++steps) {
      integrator->step(*sys);
      finite = all_finite(*sys);
      bonded = sys->bonds()->bond_count() == 1;
      worst_error = std::max(worst_error, std::abs(energy() - e0));
      largest = std::max(largest, pair_overlap(*sys));
      smallest = std::min(smallest, pair_overlap(*sys));
    }
    REQUIRE(finite);
    CHECK(bonded);
    CHECK(sys->bonds()->event_count() == 1);  // only the formation recorded by hand
    REQUIRE(sys->time() >= t_end);
    MESSAGE(std::string(K::name) << ": energy error " << worst_error / w << " of W; overlap from "
                                 << smallest << " to " << largest << " m (rupture " << delta_r << ", turning point "
                                 << turning << ", missed by " << turning - largest << " m); " << steps << " steps");
    const double bound = K::jkr_oscillation_energy_bound(*integrator, law, w);
    MESSAGE(std::string(K::name) << ": energy bound " << bound / w << " of W");
    CHECK(worst_error <= bound);
    // The orbit reaches the far turning point (where the force is 1.66 F_c, repulsive).
    // Read at step ends, the peak is missed by at most (1/2) (F/m*) (dt/2)^2 = 3.1e-14 m;
    // an energy error dE moves the turning point by dE/F, at most 9.7e-14 m at the bound.
    const double f_turn = law.elastic_force(turning);
    const double dt = integrator->next_step_size();
    const double turning_bound =
        0.5 * f_turn / m_star * 0.25 * dt * dt + K::jkr_oscillation_energy_tolerance * w / f_turn;
    CHECK(std::abs(largest - turning) <= turning_bound);
    CHECK(smallest >= delta_r);  // bonded: never below the rupture overlap at a step end
  }
  SUBCASE("tsuji damping: it settles at the zero-load overlap") {
    auto [law, sys] = pair_at_rupture_overlap(JkrDamping::tsuji, K::kind);
    const auto integrator = make_integrator(sys->scene(), *sys);
    REQUIRE(sys->bonds()->bond_count() == 1);
    CHECK(law.zero_load_overlap() == doctest::Approx(2.48386e-9).epsilon(1e-5));
    const double m_star = 0.5 * paper_mass();
    const double delta_r = law.rupture_overlap();
    const double w = -law.elastic_work(delta_r, 0.0);
    const auto energy = [&] {
      const double v = closing_speed(*sys);
      return 0.5 * m_star * v * v + law.elastic_work(delta_r, pair_overlap(*sys));
    };
    const double e0 = energy();
    double worst_gain = -INFINITY;
    bool finite = true, bonded = true;
    const double t_end = 2e-3;
    std::uint64_t steps = 0;
    for (; steps < 10'000'000 && sys->time() < t_end && finite && bonded; ++steps) {
      integrator->step(*sys);
      finite = all_finite(*sys);
      bonded = sys->bonds()->bond_count() == 1;
      worst_gain = std::max(worst_gain, energy() - e0);
    }
    REQUIRE(finite);
    CHECK(bonded);
    REQUIRE(sys->time() >= t_end);
    const double offset = pair_overlap(*sys) - law.zero_load_overlap();
    MESSAGE(std::string(K::name) << ": after " << t_end << " s overlap - delta0 = " << offset << " m, speed "
                                 << closing_speed(*sys) << " m/s, largest energy gain " << worst_gain / w << " of W");
    // The Tsuji term damps the oscillation about zero load at the ratio
    // zeta = sqrt(5/6) beta sqrt(S_n/k) = 0.040 (beta = 0.0335 for e = 0.9, S_n = 2 E* a0
    // = 47.4 N/m, JKR stiffness k = 28.5 N/m there), an e-folding time of
    // 1/(zeta omega0) = 9.4e-5 s. 2e-3 s is 21 e-foldings: 3e-18 m of the initial 3.5e-9 m
    // amplitude remain, at the round-off of an overlap computed from positions of 1e-3 m
    // (2e-19 m). Bound 1e-14 m, and for the speed omega0 x 1e-14 m = 2.7e-9 m/s: 1e-8 m/s.
    CHECK(std::abs(offset) < 1e-14);
    CHECK(std::abs(closing_speed(*sys)) < 1e-8);
    CHECK(worst_gain <= K::jkr_oscillation_energy_tolerance * w);
  }
}

// ---------------------------------------------------------------------------------------
// d. The wall at Gamma = 60 under a small bed, for one period.
TEST_CASE_TEMPLATE("hard case d: a small bed on the wall vibrated at Gamma = 60", K, DEM_INTEGRATOR_KINDS) {
  const double f = 100.0;
  const double amplitude = 60.0 * kG / (4.0 * kPi * kPi * f * f);  // 1.49e-3 m = 14.9 d
  const double wall_speed = 2.0 * kPi * amplitude * f;              // 0.937 m/s
  Scene scene = empty_box(0.9);
  scene.x_length_m = 8.0 * kDiameter;
  scene.y_length_m = 8.0 * kDiameter;
  scene.gravity_m_per_s2 = kG;
  scene.bottom_wall = linear_wall(paper_stiffness());
  VibrationSettings vibration;
  vibration.frequency_hz = f;
  vibration.amplitude_m = amplitude;
  scene.vibration = vibration;
  scene.top_wall = TopWallSettings{2000.0 * kDiameter};
  // 4 x 4 x 4: columns 2 d apart in x and y, layers touching (spacing d), the bottom
  // layer touching the wall at z = R; the wall starts at z = 0 moving up at its top speed.
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i)
        scene.particles.push_back(particle({(2 * i + 1) * kDiameter, (2 * j + 1) * kDiameter, kRadius + k * kDiameter}));
  scene.end_time_s = 1.0 / f;
  scene = with_integrator<K>(scene);
  System sys(scene);
  const auto integrator = make_integrator(scene, sys);
  // Speed bound 4 V + g T = 3.85 m/s, V = 2 pi A f the wall's top speed. The columns stay
  // vertical (smooth spheres, normal forces only, no horizontal velocity: checked below),
  // so every collision is head-on; between equal particles with e <= 1 it leaves each
  // velocity a weighted mean of the two, never beyond the faster. A reflection off the
  // elastic wall moving at up to V gives v_out = 2 v_wall - v_in: at most 2 V more. So
  // speeds grow only through wall hits and gravity (g T = 0.1 V over the period). The bed
  // meets the wall's upward stroke once in the period, at the start (launched at about
  // 2 V it is still rising at t = T), but with soft contacts a particle can be struck
  // twice in that encounter: 4 V. Measured: 2.2 V.
  const double speed_bound = 4.0 * wall_speed + kG * scene.end_time_s;
  double fastest = 0.0, sideways = 0.0;
  bool finite = true;
  std::uint64_t steps = 0;
  // One period: 3.2e5 steps of 3.17e-8 s; budget 1e6.
  for (; steps < 1'000'000 && sys.time() < scene.end_time_s && finite; ++steps) {
    integrator->step(sys);
    finite = all_finite(sys);
    for (const Vec3& v : sys.particles().velocity) {
      fastest = std::max(fastest, norm(v));
      sideways = std::max(sideways, std::hypot(v.x, v.y));
    }
  }
  REQUIRE(finite);
  REQUIRE(sys.time() >= scene.end_time_s);
  MESSAGE(std::string(K::name) << ": A = " << amplitude / kDiameter << " d, V = " << wall_speed
                               << " m/s, fastest particle " << fastest << " m/s = " << fastest / wall_speed
                               << " V, fastest sideways " << sideways << " m/s, " << steps << " steps");
  CHECK(fastest <= speed_bound);
  CHECK(sideways <= 1e-9 * wall_speed);  // the columns stay vertical (round-off only)
  // The wall did drive the bed: the bottom layer, struck at V from rest, leaves at about 2 V.
  CHECK(fastest > wall_speed);
  // Bounded energy: every particle's kinetic energy is below (1/2) m (4 V + g T)^2 (the
  // speed bound), and no particle left the box through the top wall.
  for (const Vec3& x : sys.particles().position) CHECK(x.z < scene.top_wall->z_m);
}

// ---------------------------------------------------------------------------------------
// e. A column of 1000 particles resting under gravity on the wall at rest, released
// uncompressed (spacing d, the bottom one at z = R).
namespace {

// 3e8 particle-steps: about 5 s in Release, 170 s under the sanitizers. The sanitizer build
// (DEM_SANITIZE, tests/CMakeLists.txt) defines DEM_TEST_SHORT and runs 1/10 of the time;
// every bound below is computed for the time actually run.
#ifdef DEM_TEST_SHORT
constexpr double kColumnTime = 1e-3;
#else
constexpr double kColumnTime = 0.01;
#endif

}  // namespace

TEST_CASE_TEMPLATE("hard case e: a column of 1000 particles resting on the wall does not drift or gain energy", K,
                   DEM_INTEGRATOR_KINDS) {
  constexpr int n = 1000;
  Scene scene = empty_box(0.9);
  scene.x_length_m = 4.0 * kDiameter;
  scene.y_length_m = 4.0 * kDiameter;
  scene.gravity_m_per_s2 = kG;
  scene.bottom_wall = linear_wall(paper_stiffness());
  for (int i = 0; i < n; ++i) scene.particles.push_back(particle({2.0 * kDiameter, 2.0 * kDiameter, kRadius + i * kDiameter}));
  scene.end_time_s = kColumnTime;
  scene = with_integrator<K>(scene);
  System sys(scene);
  const auto integrator = make_integrator(scene, sys);

  const double m = paper_mass();
  const double k = paper_stiffness();  // pairs and wall
  const double mg = m * kG;
  // Static equilibrium: the wall carries N m g (compression N m g/k = 5.0e-9 m) and the
  // contact above particle j carries (N - 1 - j) m g, so
  // z_i = R - N m g/k + i d - sum_{j<i} (N - 1 - j) m g/k.
  double compression = n * mg / k;
  double e_eq = 0.5 * k * compression * compression, com_eq = 0.0;
  for (int i = 0; i < n; ++i) {
    const double z = kRadius + i * kDiameter - compression;
    com_eq += z;
    e_eq += mg * z;
    const double delta = (n - 1 - i) * mg / k;
    compression += delta;
    e_eq += 0.5 * k * delta * delta;
  }
  com_eq /= n;

  // Mechanical energy KE + m g z + spring energies, and the centre of mass. The contacts
  // are between consecutive ids (the engine may reorder its arrays: look them up).
  std::vector<double> z_of(n);
  const auto measure = [&](double& energy, double& com) {
    const ParticleArrays& p = sys.particles();
    double ke = 0.0, sum_z = 0.0;
    for (std::size_t a = 0; a < p.size(); ++a) {
      z_of[p.id[a]] = p.position[a].z;
      ke += norm_squared(p.velocity[a]);
      sum_z += p.position[a].z;
    }
    double springs = 0.0;
    const double wall = std::max(0.0, kRadius - z_of[0]);
    springs += wall * wall;
    for (int i = 0; i + 1 < n; ++i) {
      const double delta = std::max(0.0, kDiameter - (z_of[i + 1] - z_of[i]));
      springs += delta * delta;
    }
    energy = 0.5 * m * ke + mg * sum_z + 0.5 * k * springs;
    com = sum_z / n;
  };
  double e0 = 0.0, com0 = 0.0;
  measure(e0, com0);
  const double oscillation_energy = e0 - e_eq;  // released uncompressed, it oscillates about equilibrium
  const double offset0 = com0 - com_eq;          // the COM starts above its equilibrium by this
  REQUIRE(oscillation_energy > 0.0);
  // Round-off of the energy sum: recursive summation of N terms errs by at most
  // N epsilon times the sum of their magnitudes, which is E0 here (the m g z terms
  // dominate): N epsilon E0 = 8.5e-20 J, 1e-8 of the oscillation energy.
  const double round_off = n * std::numeric_limits<double>::epsilon() * e0;

  double worst_gain = -INFINITY, com_sum = 0.0, com_time = 0.0, com_final = com0, e_final = e0;
  bool finite = true;
  std::uint64_t steps = 0;
  const std::uint64_t budget = static_cast<std::uint64_t>(3.0 * scene.end_time_s / paper_step());
  for (; steps < budget && sys.time() < scene.end_time_s && finite; ++steps) {
    const double t_before = sys.time();
    integrator->step(sys);
    finite = all_finite(sys);
    measure(e_final, com_final);
    worst_gain = std::max(worst_gain, e_final - e0);
    com_sum += com_final * (sys.time() - t_before);
    com_time += sys.time() - t_before;
  }
  REQUIRE(finite);
  REQUIRE(sys.time() >= scene.end_time_s);
  const double com_mean = com_sum / com_time;
  // The lowest mode of the chain wall-spring-m-spring-...-m (N masses, free top):
  // omega_1 = 2 sqrt(k/m) sin(pi / (2 (2N + 1))) = 2199 /s for N = 1000 (period 2.9e-3 s).
  const double omega_1 = 2.0 * std::sqrt(k / m) * std::sin(kPi / (2.0 * (2.0 * n + 1.0)));
  MESSAGE(std::string(K::name) << ": N = " << n << ", " << com_time << " s, " << steps
                               << " steps; COM offset from equilibrium at start " << offset0 << " m, time-averaged "
                               << com_mean - com_eq << " m (bound " << offset0 / (omega_1 * com_time)
                               << "), at the end " << com_final - com_eq << " m; energy: oscillation "
                               << oscillation_energy << " J, dissipated " << e0 - e_final << " J, largest gain "
                               << worst_gain << " J (round-off bound " << round_off << " J)");
  // No drift. The column oscillates about equilibrium: displacement = sum over modes of
  // c_n cos(omega_n t), the low modes barely damped (the dashpot's modal damping ratio is
  // gamma omega_n / (2k) = 3.7e-5 for the lowest). Under a uniform load every c_n of the
  // COM has the sign of its starting offset Delta and sum c_n = Delta, so
  // |COM(t) - COM_eq| <= |Delta| at all times (1.7e-6 m: the static compression), and the
  // time average over T is within |Delta| / (omega_1 T) of COM_eq (7.6e-8 m for 0.01 s).
  CHECK(offset0 == doctest::Approx(1.66917e-6).epsilon(1e-4));  // (m g/k)((N-1)(2N-1)/6 + N)
  CHECK(std::abs(com_final - com_eq) <= std::abs(offset0));
  CHECK(std::abs(com_mean - com_eq) <= std::abs(offset0) / (omega_1 * com_time));
  // No energy gain: the dashpots dissipate from the first step; the energy read at step
  // ends must never exceed E0 by more than round-off, plus the tag's allowance (a fraction
  // of the oscillation energy) for an integrator whose energy error outgrows that.
  CHECK(worst_gain <= round_off + K::column_energy_gain_tolerance * oscillation_energy);
  CHECK(e_final < e0);
}

// ---------------------------------------------------------------------------------------
// f. An elastic gas (e = 1) between the elastic bottom wall and the reflective top wall.
TEST_CASE_TEMPLATE("hard case f: an elastic gas between the walls conserves energy over 1e5 steps", K,
                   DEM_INTEGRATOR_KINDS) {
  Scene scene = empty_box(1.0);
  scene.x_length_m = 10.0 * kDiameter;
  scene.y_length_m = 10.0 * kDiameter;
  scene.bottom_wall = linear_wall(paper_stiffness());
  scene.top_wall = TopWallSettings{10.0 * kDiameter};
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  // 100 particles (5 x 5 x 4, 2 d apart in x, y and z, jittered by up to 0.2 d) with
  // velocity components uniform in [-1, 1] m/s: a packing fraction of 5%, a mean free
  // path of about 2 d, so each particle collides every 2e-4 s or so.
  for (int kz = 0; kz < 4; ++kz)
    for (int j = 0; j < 5; ++j)
      for (int i = 0; i < 5; ++i) {
        const Vec3 x{(2 * i + 1 + 0.2 * unit(rng)) * kDiameter, (2 * j + 1 + 0.2 * unit(rng)) * kDiameter,
                     (2 * kz + 1.5 + 0.2 * unit(rng)) * kDiameter};
        scene.particles.push_back(particle(x, {unit(rng), unit(rng), unit(rng)}));
      }
  scene = with_integrator<K>(scene);
  System sys(scene);
  const auto integrator = make_integrator(scene, sys);
  const double k = paper_stiffness();
  const double lx = scene.x_length_m, ly = scene.y_length_m;
  // KE plus the springs of all pairs (minimum image in x and y) and of the bottom wall.
  const auto energy = [&] {
    const ParticleArrays& p = sys.particles();
    double e = kinetic_energy(sys);
    for (std::size_t a = 0; a < p.size(); ++a) {
      const double wall = std::max(0.0, p.radius[a] - p.position[a].z);
      e += 0.5 * k * wall * wall;
      for (std::size_t b = a + 1; b < p.size(); ++b) {
        Vec3 d = p.position[a] - p.position[b];
        d.x -= lx * std::round(d.x / lx);
        d.y -= ly * std::round(d.y / ly);
        const double overlap = std::max(0.0, p.radius[a] + p.radius[b] - norm(d));
        e += 0.5 * k * overlap * overlap;
      }
    }
    return e;
  };
  const double e0 = energy();
  double worst = 0.0, worst_gain = -INFINITY;
  std::size_t contacts_seen = 0;
  bool finite = true;
  int steps = 0;
  for (; steps < 100000 && finite; ++steps) {
    integrator->step(sys);
    if (steps % 10 == 9) {
      finite = all_finite(sys);
      const double e = energy();
      worst = std::max(worst, std::abs(e - e0));
      worst_gain = std::max(worst_gain, e - e0);
      for (const auto& term : sys.pair_terms()) contacts_seen += term->count_contacts(sys.particles(), sys.images());
      contacts_seen += sys.bottom_wall()->count_contacts(sys.particles(), sys.time());
    }
  }
  REQUIRE(finite);
  REQUIRE(steps == 100000);
  // Contacts last about 50 steps and are counted every 10 steps: about 5 counts per contact.
  MESSAGE(std::string(K::name) << ": " << sys.time() << " s, about " << contacts_seen / 5
                               << " contacts; largest energy error " << worst / e0 << " of E0, largest gain "
                               << worst_gain / e0);
  CHECK(contacts_seen > 5 * 500);  // the gas did collide, with the wall and itself
  CHECK(worst <= K::gas_energy_tolerance * e0);
}

// ---------------------------------------------------------------------------------------
// g. A requested step above the stability limit is refused before anything runs.
TEST_CASE_TEMPLATE("hard case g: a step above the stability limit is refused naming the limit", K,
                   DEM_INTEGRATOR_KINDS) {
  Scene scene = with_integrator<K>(head_on_pair(empty_box(0.9), 0.1, 0, 1e-3 * kDiameter));
  const double limit = System(scene).stability_limit();
  // 2/omega0 = 2 sqrt(m*/k) of the pair contact: 1.01e-6 s.
  CHECK(limit == doctest::Approx(2.0 * std::sqrt(0.5 * paper_mass() / paper_stiffness())).epsilon(1e-12));
  char limit_text[32];
  std::snprintf(limit_text, sizeof limit_text, "%.4g", limit);
  for (const double factor : {1.0, 1.01, 100.0}) {
    CAPTURE(factor);
    scene.dt_s = factor * limit;
    System sys(scene);
    try {
      (void)make_integrator(scene, sys);
      FAIL("make_integrator accepted dt = " << factor << " x the stability limit");
    } catch (const SceneError& e) {
      CHECK(e.key() == "integrator.dt");
      CHECK_MESSAGE(std::string(e.what()).find(limit_text) != std::string::npos, e.what());
    }
  }
  scene.dt_s = 0.99 * limit;  // just below: accepted
  System sys(scene);
  CHECK_NOTHROW((void)make_integrator(scene, sys));
}
