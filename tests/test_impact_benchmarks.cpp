// The particle-impact benchmarks of Chung & Ooi (2011, Granular Matter 13:643-656), which
// Kratos DEM, YADE, LIGGGHTS and others run as their verification suite, against analytic
// solutions: for the linear and the Hertz normal law, with each tangential law.
//
// Material data: Chung & Ooi's tables as the YADE benchmark scripts give them (Angelidakis,
// Chareyre & Caulk 2023, "Benchmarks from Chung and Ooi (2011)", Test1.py-Test4.py: glass and
// limestone for test 1; aluminium and magnesium alloy for test 2; aluminium oxide and cast
// iron for tests 3 and 4, with mu = 0.092 and V = 3.9 m/s) and PySPH's DEM examples of tests
// 6 and 7 (R = 0.1 m, v_n = 0.2 m/s, e = 0.5, mu = 0.4; aluminium alloy and copper). YADE
// makes the plane 1000 times stiffer than the sphere; here it is rigid (E = infinity), as
// Chung & Ooi define it. The benchmarks are Hertzian; the linear law gets k_n = the Hertz
// secant stiffness at the benchmark's peak overlap (the same peak force and overlap).
//
// What is exact and what is not (every tolerance below says which):
// - normal impact: Hertz theory (undamped) and the linear oscillator's closed form are exact;
//   the measured values differ from them by the step's discretisation error only.
// - sliding at the limit (the tangential force is mu |F_n| at every step, one way): then
//   v_t' - v_t = -mu J / m and R w' = (5/2) mu J / m on a wall, with J the integral of |F_n| dt
//   the steps applied (impact_runs.hpp): an identity of the discrete steps, exact to
//   round-off for any normal law and step (between two spheres the spins are exact; the
//   velocities feel the normal's turn during the contact, bounded in test 7). J itself is
//   m* (1 + e) v_n when F_n >= 0 throughout (elastic contacts); a dashpot pulls at the end of
//   a damped contact, and then J = m* (v + 2 u_peak - e v) (u_peak: the largest separating
//   speed), which has a closed form for the linear law (linear_absolute_impulse below).
// - the rigid-body (impulse) theory's transition is where the slip would stop just at
//   separation: on a wall tan(theta) = (7/2) mu J / (m v_n) (= 7 mu elastic), the transition
//   of Chung & Ooi's figures; for two equal spheres 2 w R = 7 mu J / m. With a tangential
//   spring, the spring must also stay at its limit: after the slip stops, the spring's
//   stored displacement keeps the force at mu |F_n| while |F_n| falls, so the impulse
//   solution can hold further (the contact point then rebounds backwards), and a dashpot's
//   jump of F_n at touch (e < 1) lets the spring load below its limit first.
// - linear normal, e = 1, linear_coulomb with k_t = (2/7) k_n (LAMMPS' default ratio), no
//   tangential dashpot, on a wall: the contact point's tangential motion is an oscillator of
//   mass 2m/7 (dv_c/dt = F_t (1/m + R^2/I) = 7 F_t / (2m) for a solid sphere) and stiffness
//   k_t, so of the normal frequency. Sticking: k_t xi / (mu F_n) = (2/7) tan(theta) / mu is
//   constant in time, so it sticks throughout iff tan(theta) <= (7/2) mu, and the slip
//   reverses exactly at separation: v_t' = (3/7) v_t, R w' = (10/7) v_t, the contact point
//   rebounds at -theta. Sliding: the spring stays at its limit iff v_c(t) >= d(mu F_n/k_t)/dt,
//   i.e. v_t - (7/2) mu (v_n - u) >= (7/2) mu u (u the approach speed), i.e. iff
//   tan(theta) >= (7/2) mu, the same angle: then e_t = 1 - 2 mu / tan(theta) and the contact
//   point rebounds at atan(tan(theta) - 7 mu). The model has no partial-slip range: its
//   whole curve is closed-form. For two equal spheres (tangential mass m/7, normal m/2: again
//   the same frequency) the same holds with the slip 2 w R against (7/2) mu v_rel.
// - for any law: I w_y + m R v_x is conserved on a wall (the normal force passes through the
//   centre, the tangential one acts at the lever R), and |v_c' - v_c| <= (7/2) mu J / m.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/scene/scene_loader.hpp"
#include "impact_runs.hpp"

using namespace dem;
using namespace dem::test;

namespace {

// Chung & Ooi's materials (radius, density, E, nu).
const ImpactMaterial kGlass{"glass", 0.010, 2800.0, 4.8e10, 0.20};
const ImpactMaterial kLimestone{"limestone", 0.010, 2500.0, 2.0e10, 0.25};
const ImpactMaterial kAluminiumAlloy{"aluminium_alloy", 0.10, 2699.0, 7.0e10, 0.30};
const ImpactMaterial kMagnesiumAlloy{"magnesium_alloy", 0.10, 1800.0, 4.0e10, 0.35};
const ImpactMaterial kAluminiumOxide{"aluminium_oxide", 0.0025, 4000.0, 3.8e11, 0.23};
const ImpactMaterial kCastIron{"cast_iron", 0.0025, 7000.0, 1.0e11, 0.25};
const ImpactMaterial kAluminiumAlloyTest6{"aluminium_alloy", 0.10, 2700.0, 7.0e10, 0.33};
const ImpactMaterial kCopper{"copper", 0.10, 8900.0, 1.2e11, 0.35};

double relative_error(double measured, double exact) { return std::abs(measured / exact - 1.0); }

// Mindlin's no-slip spring, k_t = 8 G* a (dem/contact/mindlin_no_slip.hpp); e_t: its dashpot.
ContactModelChoice mindlin(double friction, double restitution = 1.0) {
  return {"mindlin", {{"friction", friction}, {"restitution", restitution}}};
}

// A tangential law of the benchmarks by name, at friction mu, for a normal stiffness scale
// k_n (linear_coulomb: k_t = (2/7) k_n, the LAMMPS default ratio; see the sticking solution).
struct TangentialCase {
  const char* name;
  ContactModelChoice (*make)(double friction, double normal_stiffness);
};
// Whether the tangential spring outruns the friction limit at touch, so that a contact beyond
// the transition slides at the limit from its first step: linear_coulomb's k_t v_c t against
// a normal force growing like t (linear, tan(theta) > 3.5 mu) or t^(3/2) (Hertz); mindlin's
// 8 G* a v_c t grows like t^(3/2), as fast as Hertz's force (ratio 6 G* tan(theta) / (mu E*),
// above 1 beyond the transition) but slower than the linear law's, so linear + mindlin sticks
// at first and its friction impulse falls short of mu J (measured: by 1e-6 to 8e-6).
bool slides_from_touch(NormalLawKind normal, const TangentialCase& t) {
  return !(normal == NormalLawKind::linear_spring_dashpot && std::string(t.name) == "mindlin");
}
const std::vector<TangentialCase> kTangentialLaws{
    {"none", [](double, double) { return no_tangential(); }},
    {"linear_coulomb", [](double mu, double k_n) { return linear_coulomb(mu, 2.0 / 7.0 * k_n); }},
    {"mindlin", [](double mu, double) { return mindlin(mu); }},
};

std::string law_name(NormalLawKind k) { return k == NormalLawKind::hertz ? "hertz" : "linear"; }

// The linear law's integral of |F_n| dt over a contact of approach speed v (reduced mass m*,
// stiffness k, dashpot gamma; the dashpot unclipped, so the force pulls after
// F = k delta + gamma delta' = 0): delta = (v/w_d) exp(-a t) sin(w_d t), a = gamma/(2 m*);
// the separating speed peaks where delta'' = 0, w_d t* = pi - atan(2 a w_d / (w_d^2 - a^2));
// J = m* (v + 2 u_peak - e v).
double linear_absolute_impulse(double k, double gamma, double m_star, double v) {
  const double a = gamma / (2.0 * m_star);
  const double wd = std::sqrt(k / m_star - a * a);
  const double t_peak = (std::numbers::pi - std::atan2(2.0 * a * wd, wd * wd - a * a)) / wd;
  const double u_peak = -v * std::exp(-a * t_peak) * (std::cos(wd * t_peak) - a / wd * std::sin(wd * t_peak));
  const double e = std::exp(-a * std::numbers::pi / wd);
  return m_star * (v + 2.0 * u_peak - e * v);
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Tests 1 and 2: elastic normal impact. Tolerance: 1e-4 relative at 1000 steps per contact.
// Velocity Verlet is second order: the error of a smooth contact is of order (pi / N)^2 ~ 1e-5
// at N = 1000 steps, and the touch and separation crossings (interpolated linearly in the
// step) are second order too. The error at half the step is checked to be at most half.
// The "2.87" of the usual t_c formula is 2.868 rounded: the formula is checked to 1e-3.
// ---------------------------------------------------------------------------------------

namespace {

struct NormalImpactFigures {
  double contact_time, peak_overlap, peak_force;
};

NormalImpactFigures errors(const ImpactOutcome& o, double t_c, double delta, double force) {
  return {relative_error(o.contact_time_s, t_c), relative_error(o.peak_overlap_m, delta),
          relative_error(o.peak_force_n, force)};
}

void check_normal_impact(const char* what, const NormalImpactFigures& coarse, const NormalImpactFigures& fine) {
  CAPTURE(what);
  for (auto [c, f] : {std::pair{coarse.contact_time, fine.contact_time}, std::pair{coarse.peak_overlap, fine.peak_overlap},
                      std::pair{coarse.peak_force, fine.peak_force}}) {
    CHECK(c < 1e-4);
    CHECK((f <= 0.5 * c || f < 1e-9));
  }
}

// One benchmark of normal impact: two spheres (pair = true) or a sphere on the wall.
void normal_impact_benchmark(const ImpactMaterial& mat, bool pair, double speed_each) {
  const double relative_speed = pair ? 2.0 * speed_each : speed_each;
  const double m_star = pair ? 0.5 * mat.mass_kg() : mat.mass_kg();
  const double r_star = pair ? 0.5 * mat.radius_m : mat.radius_m;
  const HertzImpact h = hertz_impact(pair ? pair_modulus(mat) : wall_modulus(mat), r_star, m_star, relative_speed);
  const double k = secant_stiffness(h);
  for (NormalLawKind normal : {NormalLawKind::hertz, NormalLawKind::linear_spring_dashpot}) {
    // Linear closed form: t_c = pi sqrt(m*/k), delta_max = v sqrt(m*/k), F_max = k delta_max.
    const double t_c = normal == NormalLawKind::hertz ? h.contact_time_s : std::numbers::pi * std::sqrt(m_star / k);
    const double delta = normal == NormalLawKind::hertz ? h.peak_overlap_m : relative_speed * std::sqrt(m_star / k);
    const double force = normal == NormalLawKind::hertz ? h.peak_force_n : k * delta;
    for (const TangentialCase& t : kTangentialLaws) {
      ImpactSetup s{mat, normal, k, 1.0, t.make(0.35, k), {}, {}};
      auto run = [&](int steps) {
        const double dt = t_c / steps;
        return pair ? pair_impact(s, relative_speed, {}, {}, dt) : wall_impact(s, relative_speed, 0.0, {}, dt);
      };
      const ImpactOutcome coarse = run(1000), fine = run(2000);
      const NormalImpactFigures ec = errors(coarse, t_c, delta, force), ef = errors(fine, t_c, delta, force);
      MESSAGE(std::string(mat.name) << std::string(pair ? " pair" : " on wall") << ", " << law_name(normal) << " + " << std::string(t.name)
                       << ": t_c " << coarse.contact_time_s << " s (analytic " << t_c << ", rel. err " << ec.contact_time
                       << ", at dt/2 " << ef.contact_time << "); delta_max " << coarse.peak_overlap_m << " m (" << delta
                       << ", " << ec.peak_overlap << ", " << ef.peak_overlap << "); F_max " << coarse.peak_force_n
                       << " N (" << force << ", " << ec.peak_force << ", " << ef.peak_force << ")");
      check_normal_impact(mat.name, ec, ef);
      if (normal == NormalLawKind::hertz) {
        const double e_star = pair ? pair_modulus(mat) : wall_modulus(mat);
        const double formula = 2.87 * std::pow(m_star * m_star / (r_star * e_star * e_star * relative_speed), 0.2);
        MESSAGE("  2.87 (m*^2/(R* E*^2 v))^(1/5) = " << formula << " s, rel. to measured "
                                                       << relative_error(coarse.contact_time_s, formula));
        CHECK(relative_error(coarse.contact_time_s, formula) < 1e-3);
      }
      // Elastic: the rebound speed is the approach speed (the energy error of the step).
      const double rebound = pair ? coarse.velocity[1].x - coarse.velocity[0].x : coarse.velocity[0].z;
      CHECK(relative_error(rebound, relative_speed) < 1e-4);
    }
  }
}

}  // namespace

TEST_CASE("Chung & Ooi test 1: elastic normal impact of two equal spheres (glass, limestone; 10 m/s each)") {
  normal_impact_benchmark(kGlass, true, 10.0);
  normal_impact_benchmark(kLimestone, true, 10.0);
}

TEST_CASE("Chung & Ooi test 2: elastic normal impact of a sphere on a rigid plane (Al and Mg alloy; 0.2 m/s)") {
  normal_impact_benchmark(kAluminiumAlloy, false, 0.2);
  normal_impact_benchmark(kMagnesiumAlloy, false, 0.2);
}

// ---------------------------------------------------------------------------------------
// Test 3: restitution sweep, sphere on the wall at 3.9 m/s.
// ---------------------------------------------------------------------------------------

namespace {

// The restitution of x'' = -x^(3/2) - sqrt(5) beta(e) x^(1/4) x', x(0) = 0, x'(0) = 1 (test 3,
// (a)), damping scaled by `factor`: classical RK4 at `steps` steps over 5 time units (the
// contacts here last 3.2 to 4.4), the crossing of x = 0 taken at the step's end.
double tsuji_restitution_rk4(double e, double factor, int steps) {
  const double c = std::sqrt(5.0) * tsuji_beta_for_restitution(e) * factor;
  auto accel = [c](double x, double v) {
    const double p = std::max(x, 0.0);
    return -p * std::sqrt(p) - c * std::sqrt(std::sqrt(p)) * v;
  };
  const double h = 5.0 / steps;
  double x = 0.0, v = 1.0;
  for (int k = 0; k < steps; ++k) {
    const double k1x = v, k1v = accel(x, v);
    const double k2x = v + 0.5 * h * k1v, k2v = accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
    const double k3x = v + 0.5 * h * k2v, k3v = accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
    const double k4x = v + h * k3v, k4v = accel(x + h * k3x, v + h * k3v);
    x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    if (x < 0.0 && k > 10) return -v;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

double measured_restitution(const ImpactSetup& s, double speed, int steps_per_contact, double t_c) {
  const ImpactOutcome o = wall_impact(s, speed, 0.0, {}, t_c / steps_per_contact);
  return o.velocity[0].z / speed;
}

}  // namespace

TEST_CASE("Chung & Ooi test 3, linear law: the restitution and the duration are the closed form's") {
  // gamma_n from e (Schwager & Poeschel 2007) is exact for the unclipped linear dashpot:
  // e = exp(-a pi / w_d). Velocity Verlet evaluates the dashpot at the half-step velocity,
  // which makes a damped contact first order in the step (measured: halving the step halves
  // the error, 6e-4 at 1000 steps per contact for e = 0.4). Tolerance 1e-4 at 10000 steps
  // per contact (first order: about 6e-5), and the error at half the step at most 0.6 of it
  // (first order: 0.5).
  for (const ImpactMaterial& mat : {kAluminiumOxide, kCastIron}) {
    const double m = mat.mass_kg();
    const double k = secant_stiffness(hertz_impact(wall_modulus(mat), mat.radius_m, m, 3.9));
    for (double e : {0.2, 0.4, 0.6, 0.8, 1.0}) {
      const ImpactSetup s{mat, NormalLawKind::linear_spring_dashpot, k, e, {}, {}, {}};
      const double gamma = e == 1.0 ? 0.0 : linear_damping_for_restitution(e, m, k);
      const double t_c = linear_contact_time(k, gamma, m);
      const ImpactOutcome coarse = wall_impact(s, 3.9, 0.0, {}, t_c / 10000);
      const ImpactOutcome fine = wall_impact(s, 3.9, 0.0, {}, t_c / 20000);
      const double err = relative_error(coarse.velocity[0].z / 3.9, e);
      const double err_fine = relative_error(fine.velocity[0].z / 3.9, e);
      const double err_t = relative_error(coarse.contact_time_s, t_c);
      MESSAGE(std::string(mat.name) << " linear, e = " << e << ": measured " << coarse.velocity[0].z / 3.9
                                    << " (rel. err " << err << ", at dt/2 " << err_fine << "), t_c "
                                    << coarse.contact_time_s << " s vs " << t_c << " (rel. err " << err_t << ")");
      CHECK(err < 1e-4);
      CHECK((err_fine <= 0.6 * err || err_fine < 1e-9));
      CHECK(err_t < 1e-4);
    }
  }
}

TEST_CASE("Chung & Ooi test 3, Hertz with Tsuji damping: what the mapping e -> beta promises") {
  // F = k delta^(3/2) - c delta^(1/4) v_n, c = 2 sqrt(5/6) beta sqrt(2 E* sqrt(R*) m*) and
  // beta(e) = -ln e / sqrt(ln^2 e + pi^2), the linear oscillator's mapping (hertz.hpp). What
  // it promises, and what is tested:
  // (a) the restitution does not depend on the impact speed, the size or the material: with
  //     delta = A x, t = T tau, A^(5/2) = m v^2 / k, T = A / v the equation becomes
  //     x'' = -x^(3/2) - (c / sqrt(k m)) x^(1/4) x', with x'(0) = 1, and c / sqrt(k m) =
  //     beta sqrt(5) depends on e only. A step of the same fraction of t_c gives the same
  //     discrete map, so e agrees to round-off (1e-9 relative) across speeds and materials.
  // (b) e is the target to first order in the damping: the energy lost along the undamped
  //     path is c int delta^(1/4) delta'^2 dt = 2 c v delta_max^(5/4) int_0^1 x^(1/4)
  //     sqrt(1 - x^(5/2)) dx = 2 c v delta_max^(5/4) pi/5 = pi beta m v^2, so 1 - e = pi beta
  //     + O(beta^2), the linear mapping's small-damping limit.
  // (c) Measured, not derived here: the mapping is exact at every e, to the resolution of
  //     the test. In the engine: the step's error is first order (the dashpot at the
  //     half-step velocity; measured at most 1e-4 at 2000 steps per contact, e = 0.2 to 0.9),
  //     so at 20000 steps it is at most 1e-5: tolerance 2e-5. Independently of the engine:
  //     classical RK4 on the dimensionless equation of (a) (tsuji_restitution_rk4), whose
  //     error is set by the x^(1/4) at touch and the crossing's step, not by the order
  //     (measured at 4e5 steps: 3e-8 at e = 0.2, 7e-9 at 0.5, 9e-10 at 0.9): tolerance 1e-7.
  //     The same integration with 10 % more damping gives e = 0.162, 0.465, 0.891, so the
  //     check resolves the mapping.
  const double v = 3.9;
  auto setup = [](const ImpactMaterial& mat, double e) {
    return ImpactSetup{mat, NormalLawKind::hertz, 0.0, e, {}, {}, {}};
  };
  auto t_c = [](const ImpactMaterial& mat, double speed) {
    return hertz_impact(wall_modulus(mat), mat.radius_m, mat.mass_kg(), speed).contact_time_s;
  };
  // (a)
  for (double e : {0.2, 0.5, 0.8}) {
    const double reference = measured_restitution(setup(kAluminiumOxide, e), v, 1000, t_c(kAluminiumOxide, v));
    for (const ImpactMaterial& mat : {kAluminiumOxide, kCastIron}) {
      for (double speed : {0.39, 3.9, 39.0}) {
        const double measured = measured_restitution(setup(mat, e), speed, 1000, t_c(mat, speed));
        MESSAGE("Hertz-Tsuji e_target " << e << ", " << std::string(mat.name) << " at " << speed << " m/s: e = " << measured
                                        << " (rel. to alumina at 3.9 m/s: " << relative_error(measured, reference) << ")");
        CHECK(relative_error(measured, reference) < 1e-9);
      }
    }
  }
  // (c)
  for (double e : {0.2, 0.4, 0.6, 0.8, 0.9, 0.99, 1.0}) {
    const double coarse = measured_restitution(setup(kAluminiumOxide, e), v, 2000, t_c(kAluminiumOxide, v));
    const double fine = measured_restitution(setup(kAluminiumOxide, e), v, 20000, t_c(kAluminiumOxide, v));
    MESSAGE("Hertz-Tsuji e_target " << e << ": e = " << coarse << " at 2000 steps per contact (e - e_target "
                                    << coarse - e << "), " << fine << " at 20000 (" << fine - e << ")");
    CHECK(std::abs(coarse - e) < 1e-4);
    CHECK(std::abs(fine - e) < 2e-5);
  }
  for (double e : {0.2, 0.5, 0.9}) {
    const double rk4 = tsuji_restitution_rk4(e, 1.0, 400000);
    const double more_damping = tsuji_restitution_rk4(e, 1.1, 400000);
    MESSAGE("Tsuji equation by RK4: e_target " << e << " -> e = " << rk4 << " (e - e_target " << rk4 - e
                                               << "); with 10 % more damping e = " << more_damping);
    CHECK(std::abs(rk4 - e) < 1e-7);
  }
}

// ---------------------------------------------------------------------------------------
// Test 4: oblique impact on the wall at a constant speed of 3.9 m/s, incident angles 0-80
// degrees (aluminium oxide, mu = 0.092). Elastic (e = 1), as Maw, Barber & Fawcett's theory is
// (YADE uses e = 0.98; with e < 1 the dashpot's pull at the end of the contact makes J differ
// from (1 + e) m v_n, see the header).
// ---------------------------------------------------------------------------------------

namespace {

struct ObliqueOutcome {
  double angle_deg;
  double tangential_restitution;  // v_t' / v_t (centre)
  double spin;                    // w_y' (rad/s)
  double rebound_angle_deg;       // of the contact point: atan(v_c' / v_n')
  double slip_change;             // v_c' - v_c (contact point)
  double absolute_impulse;        // J
};

ObliqueOutcome oblique_impact(const ImpactSetup& s, double speed, double angle_deg, int steps_per_contact, double t_c) {
  const double theta = angle_deg * std::numbers::pi / 180.0;
  const double vn = speed * std::cos(theta), vt = speed * std::sin(theta);
  const ImpactOutcome o = wall_impact(s, vn, vt, {}, t_c / steps_per_contact);
  const double r = s.material.radius_m;
  const Vec3 v = o.velocity[0], w = o.angular_velocity[0];
  // Contact point (at -R e_z from the centre): v_c = v_x - R w_y.
  const double vc = v.x - r * w.y;
  return {angle_deg, vt != 0.0 ? v.x / vt : 1.0, w.y, std::atan2(vc, v.z) * 180.0 / std::numbers::pi, vc - vt,
          o.absolute_normal_impulse_n_s};
}

}  // namespace

TEST_CASE("Chung & Ooi test 4: oblique impact on a wall, 0-80 degrees: sliding, sticking, the transition") {
  const ImpactMaterial mat = kAluminiumOxide;
  const double mu = 0.092, speed = 3.9, m = mat.mass_kg(), r = mat.radius_m;
  const HertzImpact h = hertz_impact(wall_modulus(mat), r, m, speed);
  const double k = secant_stiffness(h);
  const double sticking_limit = std::atan(3.5 * mu) * 180.0 / std::numbers::pi;   // 17.8 degrees
  const double sliding_limit = std::atan(7.0 * mu) * 180.0 / std::numbers::pi;    // 32.8 degrees
  MESSAGE("transition angles: sticking up to " << sticking_limit << " deg (linear + linear_coulomb), gross sliding from "
                                               << sliding_limit << " deg");
  for (NormalLawKind normal : {NormalLawKind::hertz, NormalLawKind::linear_spring_dashpot}) {
    // The contact time at the normal speed of each angle.
    auto t_c = [&](double vn) {
      return normal == NormalLawKind::hertz ? hertz_impact(wall_modulus(mat), r, m, vn).contact_time_s
                                            : std::numbers::pi * std::sqrt(m / k);
    };
    for (const TangentialCase& t : kTangentialLaws) {
      const ImpactSetup s{mat, normal, k, 1.0, t.make(mu, k), {}, {}};
      const bool frictionless = std::string(t.name) == "none";
      const bool exact_sticking = normal == NormalLawKind::linear_spring_dashpot && std::string(t.name) == "linear_coulomb";
      for (int angle = 0; angle <= 80; angle += 5) {
        CAPTURE(angle);
        const double theta = angle * std::numbers::pi / 180.0;
        const double vn = speed * std::cos(theta), vt = speed * std::sin(theta);
        const ObliqueOutcome o = oblique_impact(s, speed, angle, 2000, t_c(vn));
        std::printf("test 4 %s + %s: theta %2d deg: e_t %.6f, w' %9.3f rad/s, rebound angle %8.3f deg, J/(2 m v_n) %.7f\n",
                    law_name(normal).c_str(), t.name, angle, o.tangential_restitution, o.spin, o.rebound_angle_deg,
                    o.absolute_impulse / (2.0 * m * vn));
        // J = 2 m v_n (elastic; the step's energy error, 1e-4 as for test 2).
        CHECK(relative_error(o.absolute_impulse, 2.0 * m * vn) < 1e-4);
        // Conservation of I w_y + m R v_x (round-off: 1e-12 of m R V).
        const double moment = 0.4 * m * r * r * o.spin + m * r * o.tangential_restitution * vt;
        CHECK(std::abs(moment - m * r * vt) < 1e-12 * m * r * speed);
        if (frictionless) {
          CHECK(o.tangential_restitution == 1.0);
          CHECK(o.spin == 0.0);
          continue;
        }
        // The friction impulse never exceeds mu J (round-off 1e-12).
        CHECK(std::abs(o.slip_change) <= 3.5 * mu * o.absolute_impulse / m * (1.0 + 1e-12));
        // The impulse solution: gross sliding for any law beyond the rigid-body transition,
        // and for linear + linear_coulomb beyond the sticking limit (header).
        if ((angle > sliding_limit && slides_from_touch(normal, t)) || (exact_sticking && angle > sticking_limit)) {
          // The identities of the steps, to round-off (1e-10 relative).
          CHECK(relative_error((1.0 - o.tangential_restitution) * vt, mu * o.absolute_impulse / m) < 1e-10);
          CHECK(relative_error(r * o.spin, 2.5 * mu * o.absolute_impulse / m) < 1e-10);
          // And against J = 2 m v_n (the elastic tolerance 1e-4).
          CHECK(relative_error(o.tangential_restitution, 1.0 - 2.0 * mu / std::tan(theta)) < 1e-4);
          const double rebound = std::atan(std::tan(theta) - 7.0 * mu) * 180.0 / std::numbers::pi;
          CHECK(std::abs(o.rebound_angle_deg - rebound) < 1e-4 * 180.0 / std::numbers::pi);  // 1e-4 rad: the elastic tolerance
        }
        if (exact_sticking && angle > 0 && angle < sticking_limit) {
          // Sticking throughout: e_t = 3/7, R w' = (10/7) v_t, rebound at -theta. Tolerance
          // 1e-4: the oscillator's discretisation error at 2000 steps per contact (measured
          // 4e-11; halved-step check in the next test case).
          CHECK(std::abs(o.tangential_restitution - 3.0 / 7.0) < 1e-4);
          CHECK(relative_error(r * o.spin, 10.0 / 7.0 * vt) < 1e-4);
          CHECK(std::abs(o.rebound_angle_deg + angle) < 1e-4 * angle);
        }
      }
    }
  }
}

TEST_CASE("Oblique impact, linear + linear_coulomb: sticking and sliding meet at tan(theta) = 3.5 mu") {
  // On either side of tan(theta) = 3.5 mu (header): sticking, e_t = 3/7, and sliding at the
  // limit, e_t = 1 - 2 mu / tan(theta), which is 3/7 there: the curve is continuous. Around
  // the rigid-body transition tan(theta) = 7 mu the impulse solution holds on both sides and
  // only the contact point's rebound angle changes sign. The sticking closed form's
  // discretisation error is measured by halving the step (second order for the undamped
  // oscillator: at most half at dt/2, or at round-off).
  const ImpactMaterial mat = kAluminiumOxide;
  const double mu = 0.092, m = mat.mass_kg(), r = mat.radius_m;
  const double k = secant_stiffness(hertz_impact(wall_modulus(mat), r, m, 3.9));
  const ImpactSetup s{mat, NormalLawKind::linear_spring_dashpot, k, 1.0, linear_coulomb(mu, 2.0 / 7.0 * k), {}, {}};
  const double t_c = std::numbers::pi * std::sqrt(m / k);
  auto at_tangent = [&](double tan_theta, int steps) {
    return oblique_impact(s, 3.9, std::atan(tan_theta) * 180.0 / std::numbers::pi, steps, t_c);
  };
  for (double factor : {0.98, 1.02}) {
    const ObliqueOutcome o = at_tangent(factor * 3.5 * mu, 2000), fine = at_tangent(factor * 3.5 * mu, 4000);
    const double expected = factor < 1.0 ? 3.0 / 7.0 : 1.0 - 2.0 / (3.5 * factor);
    const double err = std::abs(o.tangential_restitution - expected);
    const double err_fine = std::abs(fine.tangential_restitution - expected);
    MESSAGE("tan(theta) = " << factor << " * 3.5 mu: e_t " << o.tangential_restitution << " (closed form " << expected
                            << ", err " << err << ", at dt/2 " << err_fine << ")");
    CHECK(err < 1e-4);
    CHECK((err_fine <= 0.5 * err || err_fine < 1e-9));
  }
  for (double factor : {0.95, 1.02}) {
    const double tan_theta = factor * 7.0 * mu;
    const ObliqueOutcome o = at_tangent(tan_theta, 2000);
    const double vt = 3.9 * std::sin(std::atan(tan_theta));
    const double ratio = (1.0 - o.tangential_restitution) * vt / (mu * o.absolute_impulse / m);
    MESSAGE("tan(theta) = " << factor << " * 7 mu: friction impulse / (mu J) = " << ratio << ", contact-point rebound "
                            << o.rebound_angle_deg << " deg (impulse solution "
                            << std::atan(tan_theta - 7.0 * mu) * 180.0 / std::numbers::pi << ")");
    CHECK(relative_error(ratio, 1.0) < 1e-10);
    CHECK((factor < 1.0 ? o.rebound_angle_deg < 0.0 : o.rebound_angle_deg > 0.0));
  }
}

// ---------------------------------------------------------------------------------------
// Test 6: a spinning sphere dropped on the wall (v_n = 0.2 m/s, v_t = 0, w0 = 0.175-21 rad/s;
// aluminium alloy R = 0.1 m, mu = 0.4), at Chung & Ooi's e = 0.5 and elastic (e = 1).
// e = 1: the closed forms of the header (the slip is R w0 against 3.5 mu v_n for linear +
// linear_coulomb; beyond the rigid-body transition R w0 = 7 mu v_n for Hertz). e = 0.5: the
// dashpot's jump at touch makes the spring load below its limit first, so the friction
// impulse falls short of mu J by a deficit that shrinks as the slip grows (no closed form;
// checked: the deficit is positive and falls with w0 beyond the transition), and the bound
// |friction impulse| <= mu J holds (exact).
// ---------------------------------------------------------------------------------------

TEST_CASE("Chung & Ooi test 6: impact with initial spin on a wall") {
  const ImpactMaterial mat = kAluminiumAlloyTest6;
  const double mu = 0.4, vn = 0.2, m = mat.mass_kg(), r = mat.radius_m;
  const HertzImpact h = hertz_impact(wall_modulus(mat), r, m, vn);
  const double k = secant_stiffness(h);
  for (double e : {0.5, 1.0}) {
    for (NormalLawKind normal : {NormalLawKind::hertz, NormalLawKind::linear_spring_dashpot}) {
      const double gamma = e == 1.0 ? 0.0 : linear_damping_for_restitution(e, m, k);
      const double t_c = normal == NormalLawKind::hertz ? h.contact_time_s : linear_contact_time(k, gamma, m);
      for (const TangentialCase& t : kTangentialLaws) {
        if (std::string(t.name) == "none") continue;
        const bool closed_form = normal == NormalLawKind::linear_spring_dashpot && std::string(t.name) == "linear_coulomb";
        const ImpactSetup s{mat, normal, k, e, t.make(mu, k), {}, {}};
        double previous_deficit = 1.0;
        for (double w0 : {0.175, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 9.0, 12.0, 16.0, 21.0}) {
          CAPTURE(w0);
          CAPTURE(e);
          // Spin about y: the contact point moves at v_c = -R w0 along x.
          const ImpactOutcome o = wall_impact(s, vn, 0.0, {0.0, w0, 0.0}, t_c / 2000);
          const Vec3 v = o.velocity[0], w = o.angular_velocity[0];
          const double j = o.absolute_normal_impulse_n_s;
          const bool beyond_transition = r * w0 > 3.5 * mu * j / m;
          const double deficit = 1.0 - v.x / (mu * j / m);
          std::printf("test 6 e=%.1f %s + %s: w0 %6.3f rad/s: v_x' %9.6f m/s, w' %9.5f rad/s, v_c' %9.6f m/s, e %.5f, "
                      "J/(m v_n) %.6f, 1 - v_x' m/(mu J) %.3e%s\n",
                      e, law_name(normal).c_str(), t.name, w0, v.x, w.y, v.x - r * w.y, v.z / vn, j / (m * vn), deficit,
                      beyond_transition ? " (beyond the rigid-body transition)" : "");
          // I w + m R v_x conserved (round-off).
          CHECK(std::abs(0.4 * m * r * r * (w.y - w0) + m * r * v.x) < 1e-12 * m * r * r * w0);
          CHECK(std::abs(v.x) <= mu * j / m * (1.0 + 1e-12));
          if (normal == NormalLawKind::linear_spring_dashpot) {
            // J in closed form (1e-4: the first-order dashpot error at 2000 steps, test 3).
            CHECK(relative_error(j, linear_absolute_impulse(k, gamma, m, vn)) < 1e-4);
          }
          if (e == 1.0 && ((beyond_transition && slides_from_touch(normal, t)) || (closed_form && r * w0 > 3.5 * mu * vn))) {
            // Sliding at the limit throughout: v_x' = mu J / m, w' = w0 - (5/2) mu J / (m R), to round-off.
            CHECK(relative_error(v.x, mu * j / m) < 1e-10);
            CHECK(relative_error(w0 - w.y, 2.5 * mu * j / (m * r)) < 1e-10);
          } else if (e == 1.0 && closed_form) {
            // Sticking throughout: the slip reverses, v_c' = +R w0; v_x' = (2/7) (2 R w0),
            // R w' = R w0 - (5/7) (2 R w0). 1e-4: the oscillator's discretisation (test 4).
            CHECK(relative_error(v.x, 4.0 / 7.0 * r * w0) < 1e-4);
            CHECK(relative_error(w.y, -3.0 / 7.0 * w0) < 1e-4);
          } else if (e < 1.0 && beyond_transition) {
            CHECK(deficit > 0.0);
            CHECK(deficit < previous_deficit);
            previous_deficit = deficit;
          }
        }
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// Test 7: two equal spheres, head-on at 0.2 m/s each, both spinning w0 about z in the same
// sense, so that their contact points slip at 2 w0 R (with opposite spins the contact points
// move together and nothing happens). Aluminium alloy and copper, R = 0.1 m, mu = 0.4, at
// Chung & Ooi's e = 0.5 and elastic. As test 6: closed forms at e = 1, the bound and a deficit
// falling with w0 at e = 0.5.
// ---------------------------------------------------------------------------------------

TEST_CASE("Chung & Ooi test 7: oblique impact of two spinning spheres") {
  const double mu = 0.4, v_each = 0.2, v_rel = 2.0 * v_each;
  for (const ImpactMaterial& mat : {kAluminiumAlloyTest6, kCopper}) {
    const double m = mat.mass_kg(), r = mat.radius_m;
    const HertzImpact h = hertz_impact(pair_modulus(mat), 0.5 * r, 0.5 * m, v_rel);
    const double k = secant_stiffness(h);
    for (double e : {0.5, 1.0}) {
      for (NormalLawKind normal : {NormalLawKind::hertz, NormalLawKind::linear_spring_dashpot}) {
        const double gamma = e == 1.0 ? 0.0 : linear_damping_for_restitution(e, 0.5 * m, k);
        const double t_c = normal == NormalLawKind::hertz ? h.contact_time_s : linear_contact_time(k, gamma, 0.5 * m);
        for (const TangentialCase& t : kTangentialLaws) {
          if (std::string(t.name) == "none") continue;
          const bool closed_form =
              normal == NormalLawKind::linear_spring_dashpot && std::string(t.name) == "linear_coulomb";
          const ImpactSetup s{mat, normal, k, e, t.make(mu, k), {}, {}};
          double previous_deficit = 1.0;
          for (double w0 : {0.5, 1.0, 2.0, 4.0, 6.0, 9.0, 15.0, 22.0}) {
            CAPTURE(w0);
            CAPTURE(e);
            const ImpactOutcome o = pair_impact(s, v_rel, {0.0, 0.0, w0}, {0.0, 0.0, w0}, t_c / 2000);
            const double j = o.absolute_normal_impulse_n_s;
            const bool beyond_transition = 2.0 * w0 * r > 7.0 * mu * j / m;
            const double deficit = 1.0 - (w0 - o.angular_velocity[0].z) / (2.5 * mu * j / (m * r));
            std::printf("test 7 e=%.1f %s %s + %s: w0 %5.2f rad/s: v_y' %9.6f %9.6f m/s, w' %9.5f %9.5f rad/s, "
                        "e %.5f, 1 - dw/(2.5 mu J/(m R)) %.3e (delta_max/2R %.3e)%s\n",
                        e, mat.name, law_name(normal).c_str(), t.name, w0, o.velocity[0].y, o.velocity[1].y,
                        o.angular_velocity[0].z, o.angular_velocity[1].z,
                        (o.velocity[1].x - o.velocity[0].x) / v_rel, deficit, o.peak_overlap_m / (2.0 * r),
                        beyond_transition ? " (beyond the rigid-body transition)" : "");
            // Symmetry (the two spheres are images of each other under a half turn about z):
            // to round-off.
            CHECK(std::abs(o.velocity[0].y + o.velocity[1].y) < 1e-12 * v_each);
            CHECK(std::abs(o.angular_velocity[0].z - o.angular_velocity[1].z) < 1e-12 * w0);
            // The spin change is R |F_t| / I about z however the normal turns: bounded by mu J.
            CHECK(w0 - o.angular_velocity[0].z <= 2.5 * mu * j / (m * r) * (1.0 + 1e-12));
            if (e == 1.0 && ((beyond_transition && slides_from_touch(normal, t)) ||
                             (closed_form && 2.0 * w0 * r > 3.5 * mu * v_rel))) {
              // Sliding at the limit throughout. The spins: the torque arm is a = R - delta/2
              // (the contact point in the middle of the overlap, which conserves the pair's
              // angular momentum), so the spin change is (5/2) mu J <a> / (m R^2) with the
              // impulse-weighted arm <a> between R - delta_max/2 and R: the deficit lies in
              // [0, delta_max / (2R)], up to round-off.
              const double arm_deficit = o.peak_overlap_m / (2.0 * r);
              CHECK(deficit >= -1e-10);
              CHECK(deficit <= arm_deficit + 1e-10);
              // The tangential velocities: the normal turns by an angle phi (the centres'
              // relative sideways travel over 2R) during the contact, which tilts the normal
              // force by up to phi: |v_y' - mu J / m| <= phi J / m.
              const double phi = std::abs(o.velocity[1].y - o.velocity[0].y) * o.contact_time_s / (2.0 * r);
              CHECK(std::abs(std::abs(o.velocity[0].y) - mu * j / m) <= phi * j / m + 1e-12 * v_each);
            } else if (e == 1.0 && closed_form) {
              // Sticking throughout: the slip 2 w0 R reverses; tangential mass m/7, so each
              // sphere's v_y changes by (4/7) w0 R and w' = -(3/7) w0. Tolerance 1e-4 (as test 4)
              // plus delta_max / R: the arm a = R - delta/2 enters the tangential effective mass
              // as a^2 / R^2 = 1 - delta/R + O(delta^2).
              // v_y: the normal's turn phi tilts the normal force, as above.
              const double phi = std::abs(o.velocity[1].y - o.velocity[0].y) * o.contact_time_s / (2.0 * r);
              CHECK(std::abs(std::abs(o.velocity[0].y) - 4.0 / 7.0 * w0 * r) <= phi * j / m + 1e-4 * w0 * r);
              CHECK(relative_error(o.angular_velocity[0].z, -3.0 / 7.0 * w0) < 1e-4 + o.peak_overlap_m / r);
            } else if (e < 1.0 && beyond_transition) {
              CHECK(deficit > 0.0);
              CHECK(deficit < previous_deficit);
              previous_deficit = deficit;
            }
          }
        }
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// Hertz + mindlin against Maw, Barber & Fawcett (1976), in their normalised variables
// (Chung & Ooi 2011; Di Renzo & Di Maio 2004; Thornton et al. 2013):
//   Psi_1 = 2 (1 - nu) / (mu (2 - nu)) tan(theta)           (incident, v_t / v_n)
//   Psi_2 = 2 (1 - nu) / (mu (2 - nu)) v_c' / v_n            (rebound, the contact point)
//   chi   = (1 - nu) / (2 - nu) (1 + 1/K^2),  K^2 = 2/5 (solid sphere): chi = 3.5 (1 - nu)/(2 - nu)
// What is exact:
// - gross sliding, Psi_1 >= 4 chi (tan(theta) >= 7 mu): Psi_2 = Psi_1 - 4 chi (the impulse
//   solution of the header in these variables);
// - for all Psi_1: Psi_1 - 4 chi <= Psi_2 (the friction impulse is at most mu J);
// - the normalisation itself: Psi_2 is a function of Psi_1 and nu only. Proof: with delta =
//   A x, t = T tau as in test 3 and xi = mu A z, the tangential equation (2m/7) xi'' = -8 G* a xi
//   becomes z'' = -21 G*/E* sqrt(x) z, the limit |8 G* a xi| <= mu F_n becomes |z| <= E*/(6 G*) x,
//   z'(0) = v_t / (mu v_n), and G*/E* = (1 - nu) / (2 (2 - nu)) on a rigid plane: mu, V, R, E
//   and rho drop out. A step of the same fraction of t_c gives the same discrete map, so two
//   impacts at the same Psi_1 and nu agree to round-off (1e-9).
// - the small-angle limit: as Psi_1 -> 0 the spring sticks (but for a slip at separation
//   that vanishes with Psi_1), so Psi_2 / Psi_1 -> z'(end) of the no-slip equations above, a
//   number of nu alone; computed here by an independent integration of those two equations
//   (mbf_no_slip_ratio: 1.0135 at nu = 0.23: the contact point leaves at almost its incident
//   tangential velocity, the spring having run through about one period).
// What is not: MBF's curve between the limits comes from their numerical solution (with
// micro-slip, which the no-slip spring does not model); it has no closed form. Checked of it
// only its qualitative shape, as in MBF's, Kharaz et al.'s (2001) and Chung & Ooi's figures:
// Psi_2 > 0 at small Psi_1 (the rebound angle keeps the incident sign), Psi_2 < 0 from
// Psi_1 = 2 up to the sliding branch (the contact point reverses).
// ---------------------------------------------------------------------------------------

namespace {

struct Normalised {
  double psi1, psi2;
};

// Psi_2 / Psi_1 of the no-slip equations x'' = -x^(3/2), z'' = -21 (G*/E*) sqrt(x) z,
// x(0) = z(0) = 0, x'(0) = z'(0) = 1, until x returns to 0: velocity Verlet at 1e-5 of the
// normal time scale (an independent code path; second order, error below 1e-8).
double mbf_no_slip_ratio(double nu) {
  const double c = 21.0 * (1.0 - nu) / (2.0 * (2.0 - nu));
  const double h = 1e-5;
  double x = 0.0, v = 1.0, z = 0.0, w = 1.0;
  auto ax = [](double q) { return -std::pow(std::max(q, 0.0), 1.5); };
  auto az = [c](double q, double y) { return -c * std::sqrt(std::max(q, 0.0)) * y; };
  double a = ax(x), b = az(x, z);
  for (long k = 0;; ++k) {
    v += 0.5 * h * a, w += 0.5 * h * b;
    x += h * v, z += h * w;
    a = ax(x), b = az(x, z);
    v += 0.5 * h * a, w += 0.5 * h * b;
    if (x < 0.0 && k > 10) return w;
  }
}

Normalised mbf_impact(const ImpactMaterial& mat, double mu, double speed, double psi1, int steps, double e_t = 1.0) {
  const double nu = mat.poisson_ratio, scale = 2.0 * (1.0 - nu) / (mu * (2.0 - nu));
  const double theta = std::atan(psi1 / scale);
  const double vn = speed * std::cos(theta);
  const ImpactSetup s{mat, NormalLawKind::hertz, 0.0, 1.0, mindlin(mu, e_t), {}, {}};
  const double t_c = hertz_impact(wall_modulus(mat), mat.radius_m, mat.mass_kg(), vn).contact_time_s;
  const ObliqueOutcome o = oblique_impact(s, speed, theta * 180.0 / std::numbers::pi, steps, t_c);
  return {psi1, scale * (o.slip_change + speed * std::sin(theta)) / vn};
}

}  // namespace

TEST_CASE("Hertz + mindlin against Maw, Barber & Fawcett: the sliding branch, the bound, the normalisation") {
  const ImpactMaterial mat = kAluminiumOxide;
  const double mu = 0.092, nu = mat.poisson_ratio;
  const double chi = 3.5 * (1.0 - nu) / (2.0 - nu);
  // A second impact with the same nu and everything else different: E, rho, R, mu and V.
  const ImpactMaterial other{"other", 0.01, 1500.0, 2.0e9, nu};
  MESSAGE("nu = " << nu << ", 4 chi = " << 4.0 * chi);
  for (double psi1 : {0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 14.0, 20.0}) {
    CAPTURE(psi1);
    const Normalised a = mbf_impact(mat, mu, 3.9, psi1, 2000);
    const Normalised b = mbf_impact(other, 0.3, 1.0, psi1, 2000);
    std::printf("MBF Hertz + mindlin: Psi_1 %6.3f: Psi_2 %9.5f (other material, mu, V: %9.5f); sliding line Psi_1 - 4 chi "
                "%9.5f\n",
                psi1, a.psi2, b.psi2, psi1 - 4.0 * chi);
    CHECK(std::abs(a.psi2 - b.psi2) < 1e-9 * std::max(1.0, std::abs(a.psi2)));
    // The bound, to round-off.
    CHECK(a.psi2 >= psi1 - 4.0 * chi - 1e-9 * psi1);
    // The sliding branch (the elastic tolerance 1e-4 of J, times 4 chi).
    if (psi1 >= 4.0 * chi) CHECK(std::abs(a.psi2 - (psi1 - 4.0 * chi)) < 1e-4 * 4.0 * chi);
    // The shape (qualitative).
    if (psi1 <= 1.0) CHECK(a.psi2 > 0.0);
    if (psi1 >= 2.0 && psi1 < 4.0 * chi) CHECK(a.psi2 < 0.0);
  }
  // The small-angle limit. Tolerance 1e-3 at 2000 steps per contact: the step's error, which
  // is first order here (measured 3.5e-4 at 2000 steps, 9e-5 at 8000; checked: at 4 times
  // the steps at most half the error); the slip at separation is below that at these Psi_1
  // (the ratio is the same at 0.01 and 0.1).
  const double ratio = mbf_no_slip_ratio(nu);
  for (double psi1 : {0.01, 0.1}) {
    const Normalised a = mbf_impact(mat, mu, 3.9, psi1, 2000);
    const Normalised fine = mbf_impact(mat, mu, 3.9, psi1, 8000);
    MESSAGE("Psi_1 " << psi1 << ": Psi_2 / Psi_1 = " << a.psi2 / psi1 << " (8000 steps: " << fine.psi2 / psi1
                     << "), no-slip limit " << ratio);
    CHECK(std::abs(a.psi2 / psi1 - ratio) < 1e-3);
    CHECK(std::abs(fine.psi2 / psi1 - ratio) <= 0.5 * std::abs(a.psi2 / psi1 - ratio));
  }
}

TEST_CASE("mindlin: the dashpot damps the tangential rebound; a body without elastic constants is refused") {
  // At a small angle (sticking, reversal) the restitution parameter's dashpot takes energy
  // out of the tangential oscillation: |Psi_2| is smaller with e_t = 0.5 than without.
  const Normalised undamped = mbf_impact(kAluminiumOxide, 0.092, 3.9, 0.5, 2000);
  const Normalised damped = mbf_impact(kAluminiumOxide, 0.092, 3.9, 0.5, 2000, 0.5);
  MESSAGE("Psi_1 0.5: Psi_2 " << undamped.psi2 << " undamped, " << damped.psi2 << " with e_t = 0.5");
  CHECK(std::abs(damped.psi2) < std::abs(undamped.psi2));

  // G* needs E and nu of both bodies: a wall without youngs_modulus is refused, naming the bodies.
  ImpactSetup s{kAluminiumOxide, NormalLawKind::linear_spring_dashpot, 1e6, 1.0, mindlin(0.3), {}, {}};
  Scene scene = impact_scene(s);
  BottomWallSettings wall;
  wall.stiffness_n_per_m = 1e6;
  scene.bottom_wall = wall;
  scene.particles = {ParticleSpec{{0.05, 0.05, 0.01}, {}, 0, false}};
  CHECK_THROWS_WITH_AS(System{scene}, doctest::Contains("material aluminium_oxide and the bottom wall"), SceneError);
}
