// Pure contact-law tests against the analytic reference values of docs/physics.md
// (paper parameters: d = 1e-4 m, E = 1e8 Pa, nu = 0.3, gamma = 0.25e-3 J/m^2, standard
// modulus mixing E* = E / (2 (1 - nu^2))).
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"

namespace {

constexpr double kDiameter = 1e-4;
constexpr double kRadius = 0.5 * kDiameter;
const double kMass = 1500.0 * std::numbers::pi * kDiameter * kDiameter * kDiameter / 6.0;

dem::HertzJkr paper_jkr(dem::JkrRuptureAt rupture, double beta = 0.0) {
  dem::HertzJkrParams p;
  p.effective_modulus_pa = dem::mixed_modulus(1e8, 0.3, 1e8, 0.3);
  p.effective_radius_m = kRadius * kRadius / (2.0 * kRadius);
  p.surface_energy_j_per_m2 = 0.25e-3;
  p.contact_distance_m = 2.0 * kRadius;
  p.reduced_mass_kg = 0.5 * kMass;
  p.rupture = rupture;
  p.damping_beta = beta;
  return dem::HertzJkr(p);
}

void check_close(double computed, double reference, double relative = 1e-5) {
  CHECK(std::abs(computed - reference) <= relative * std::abs(reference));
}

}  // namespace

TEST_CASE("JKR law reproduces the reference table of docs/physics.md") {
  const auto jkr = paper_jkr(dem::JkrRuptureAt::force_minimum);
  CHECK(jkr.params().effective_modulus_pa == doctest::Approx(5.4945e7).epsilon(1e-5));
  // Against the table: its values have 5-6 significant figures, so each is compared to
  // half a unit of its last printed digit.
  check_close(jkr.pull_off_force(), 5.89049e-8, 1e-5);
  check_close(jkr.zero_load_radius(), 4.31613e-7, 1e-5);
  check_close(jkr.zero_load_overlap(), 2.48386e-9, 1e-5);
  check_close(jkr.rupture_overlap(), -9.8572e-10, 1e-5);

  // Against the closed forms, computed here independently of the class, to 1e-6 relative
  // (the law is exact, so the real agreement is round-off, ~1e-15):
  //   F_c = 3 pi gamma R*, a0 = (9 pi gamma R*^2 / E*)^(1/3), delta0 = a0^2 / (3 R*),
  //   force minimum at a^3 = (9/4) pi gamma R*^2 / E*, fixed grip at a^3 = (1/4) pi gamma R*^2 / E*
  //   (d delta / da = 0), i.e. delta_c = -(3/4) (pi^2 w^2 R* / E*^2)^(1/3) with w = 2 gamma.
  const double r_eff = jkr.params().effective_radius_m;
  const double e_star = jkr.params().effective_modulus_pa;
  const double gamma = jkr.params().surface_energy_j_per_m2;
  const double pi = std::numbers::pi;
  const auto overlap_of = [&](double a) { return a * a / r_eff - 2.0 * std::sqrt(pi * gamma * a / e_star); };
  const double a0 = std::cbrt(9.0 * pi * gamma * r_eff * r_eff / e_star);
  check_close(jkr.pull_off_force(), 3.0 * pi * gamma * r_eff, 1e-6);
  check_close(jkr.zero_load_radius(), a0, 1e-6);
  check_close(jkr.zero_load_overlap(), a0 * a0 / (3.0 * r_eff), 1e-6);
  check_close(jkr.rupture_overlap(), overlap_of(std::cbrt(2.25 * pi * gamma * r_eff * r_eff / e_star)), 1e-6);
  const auto fixed_grip = paper_jkr(dem::JkrRuptureAt::fixed_grip);
  const double w = 2.0 * gamma;
  const double delta_c = -0.75 * std::cbrt(pi * pi * w * w * r_eff / (e_star * e_star));
  check_close(fixed_grip.rupture_overlap(), delta_c, 1e-6);
  check_close(fixed_grip.rupture_overlap(), overlap_of(std::cbrt(0.25 * pi * gamma * r_eff * r_eff / e_star)), 1e-6);
  // The table's own coefficient for the force minimum, -1.22772 (R* gamma^2/E*^2)^(1/3), to
  // its 6 figures. Its fixed-grip entry (-2.55410, -2.0507e-9 m) disagrees with the classical
  // closed form above (-2.55377, -2.05039e-9 m) by 1.3e-4; a direct minimisation of
  // delta(a) gives the closed-form value, so the table entry is checked at 2e-4 only
  // (docs/physics.md records the discrepancy).
  const double overlap_unit = std::cbrt(r_eff * gamma * gamma / (e_star * e_star));
  check_close(jkr.rupture_overlap(), -1.22772 * overlap_unit, 5e-6);
  check_close(fixed_grip.rupture_overlap(), -2.55377 * overlap_unit, 5e-6);
  check_close(fixed_grip.rupture_overlap(), -2.0507e-9, 2e-4);

  SUBCASE("force at zero load is zero, at touch -(8/9) F_c, at the force minimum -F_c") {
    CHECK(std::abs(jkr.elastic_force(jkr.zero_load_overlap())) <= 1e-9 * jkr.pull_off_force());
    check_close(jkr.elastic_force(0.0), -(8.0 / 9.0) * jkr.pull_off_force(), 1e-6);
    check_close(jkr.elastic_force(jkr.rupture_overlap()), -jkr.pull_off_force(), 1e-6);
    // The force minimum is a minimum: slightly above and below it the force is larger.
    const double h = 1e-3 * std::abs(jkr.rupture_overlap());
    CHECK(jkr.elastic_force(jkr.rupture_overlap() + h) > -jkr.pull_off_force());
    CHECK(jkr.elastic_force(jkr.rupture_overlap() - h) > -jkr.pull_off_force());
  }

  SUBCASE("undamped work of separation and sticking velocity") {
    // W = -integral from rupture to touch of F d(delta), the energy the tensile branch
    // takes from a pair that separates.
    const double m_star = 0.5 * kMass;
    const double w_fm = -jkr.elastic_work(jkr.rupture_overlap(), 0.0);
    check_close(w_fm, 5.5801e-17, 1e-4);
    check_close(std::sqrt(2.0 * w_fm / m_star), 5.331e-4, 1e-3);  // table gives 4 figures
    const double w_fg = -fixed_grip.elastic_work(fixed_grip.rupture_overlap(), 0.0);
    check_close(w_fg, 1.12988e-16, 1e-5);
    check_close(std::sqrt(2.0 * w_fg / m_star), 7.586e-4, 1e-3);
    // The closed-form work agrees with a quadrature of the force (Simpson, 2000 panels:
    // error ~ h^4, far below 1e-8 relative for this smooth integrand).
    const int n = 2000;
    const double lo = jkr.rupture_overlap();
    const double h = (0.0 - lo) / n;
    double sum = jkr.elastic_force(lo) + jkr.elastic_force(0.0);
    for (int k = 1; k < n; ++k) sum += (k % 2 ? 4.0 : 2.0) * jkr.elastic_force(lo + k * h);
    check_close(-sum * h / 3.0, w_fm, 1e-8);
  }
}

TEST_CASE("JKR contact radius inverse round-trips over the whole bonded range") {
  const auto jkr = paper_jkr(dem::JkrRuptureAt::fixed_grip);
  // From just above the fixed-grip limit to an overlap of 1e-3 d (far beyond the bed's
  // impact overlaps); delta(a(delta)) must return delta to round-off: 1e-12 of the JKR
  // overlap scale (the formula is cancellation-free, so errors stay near 1e-16 relative).
  const double lo = jkr.rupture_overlap() * (1.0 - 1e-9);
  const double hi = 1e-7;
  double worst = 0.0;
  for (int k = 0; k <= 20000; ++k) {
    // denser near the JKR range, geometric above it
    const double t = k / 20000.0;
    const double overlap = t < 0.5 ? lo + (2.0 * t) * (1e-8 - lo) : 1e-8 * std::pow(hi / 1e-8, 2.0 * t - 1.0);
    const double a = jkr.contact_radius(overlap);
    REQUIRE(a > 0.0);
    worst = std::max(worst, std::abs(jkr.overlap_from_radius(a) - overlap) / jkr.overlap_scale() /
                                std::max(1.0, overlap / jkr.overlap_scale()));
  }
  CHECK(worst < 1e-12);
  // And the stable branch: a(delta) increases with delta.
  CHECK(jkr.contact_radius(0.0) > jkr.contact_radius(jkr.rupture_overlap()));
  CHECK(jkr.contact_radius(jkr.zero_load_overlap()) == doctest::Approx(jkr.zero_load_radius()).epsilon(1e-12));
}

TEST_CASE("JKR hysteresis: forms at touch, holds in tension, breaks at the rupture overlap") {
  const auto jkr = paper_jkr(dem::JkrRuptureAt::force_minimum);
  dem::HertzJkr::PairState state;
  const double eps = 1e-3 * std::abs(jkr.rupture_overlap());
  // Approaching from a gap: no force, no bond.
  auto r = jkr.evaluate(state, -eps, -1e-3);
  CHECK(r.normal_force_n == 0.0);
  CHECK(r.transition == dem::BondTransition::none);
  CHECK_FALSE(state.bonded);
  // At touch the bond forms with the snap-in force -(8/9) F_c.
  r = jkr.evaluate(state, 0.0, 0.0);
  CHECK(r.transition == dem::BondTransition::formed);
  CHECK(state.bonded);
  check_close(r.normal_force_n, -(8.0 / 9.0) * jkr.pull_off_force(), 1e-6);
  // In tension (negative overlap above the rupture overlap) the bond holds and attracts.
  r = jkr.evaluate(state, jkr.rupture_overlap() + eps, 0.0);
  CHECK(r.transition == dem::BondTransition::none);
  CHECK(r.normal_force_n < -0.99 * jkr.pull_off_force());
  CHECK(jkr.reach_squared(state) == std::numeric_limits<double>::infinity());
  // Below the rupture overlap it breaks and the force vanishes.
  r = jkr.evaluate(state, jkr.rupture_overlap() - eps, 0.0);
  CHECK(r.transition == dem::BondTransition::ruptured);
  CHECK(r.normal_force_n == 0.0);
  CHECK_FALSE(state.bonded);
}

TEST_CASE("JKR damping opposes the normal velocity and vanishes for beta = 0") {
  const auto damped = paper_jkr(dem::JkrRuptureAt::force_minimum, dem::tsuji_beta_for_restitution(0.9));
  const auto undamped = paper_jkr(dem::JkrRuptureAt::force_minimum);
  dem::HertzJkr::PairState s1{true}, s2{true};
  const double overlap = 3.0 * damped.zero_load_overlap();
  const double elastic = undamped.evaluate(s2, overlap, -1e-2).normal_force_n;
  CHECK(elastic == undamped.elastic_force(overlap));
  const double approaching = damped.evaluate(s1, overlap, -1e-2).normal_force_n;
  const double separating = damped.evaluate(s1, overlap, 1e-2).normal_force_n;
  CHECK(approaching > elastic);
  CHECK(separating < elastic);
  CHECK(approaching - elastic == doctest::Approx(elastic - separating).epsilon(1e-12));
  CHECK(dem::tsuji_beta_for_restitution(1.0) == 0.0);
}

TEST_CASE("linear spring-dashpot: damping for restitution and contact time (docs/physics.md values)") {
  const double k = 2e7 * kMass * 9.81 / kDiameter;
  check_close(k, 1540.95, 1e-5);
  const double m_star = 0.5 * kMass;
  const double gamma_n = dem::linear_damping_for_restitution(0.9, m_star, k);
  check_close(gamma_n, 5.2148e-5, 1e-4);
  check_close(dem::linear_contact_time(k, gamma_n, m_star), 1.5868e-6, 1e-4);
  // Analytic restitution of the damped oscillator: e = exp(-zeta pi / sqrt(1 - zeta^2)).
  const double zeta = gamma_n / (2.0 * std::sqrt(m_star * k));
  check_close(std::exp(-zeta * std::numbers::pi / std::sqrt(1.0 - zeta * zeta)), 0.9, 1e-12);
  CHECK(dem::linear_damping_for_restitution(1.0, m_star, k) == 0.0);
  dem::LinearSpringDashpot law({k, gamma_n, kDiameter});
  CHECK(law.normal_force(1e-8, 0.0) == doctest::Approx(k * 1e-8).epsilon(1e-15));
  CHECK(law.normal_force(1e-8, -0.1) == doctest::Approx(k * 1e-8 + gamma_n * 0.1).epsilon(1e-15));
}
