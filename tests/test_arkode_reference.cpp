// The ARKODE reference integrator against analytic two-body results. These figures are
// what the engine's adaptive integrators are later compared with, so the tolerances here
// are far below theirs (touch and rupture within 1e-12 s).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/integrators/arkode_reference.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {

// Two equal particles on the x axis approaching head-on with relative speed v_rel, their
// surfaces gap_m apart; centred at x_centre (they may straddle the periodic boundary).
Scene head_on_pair(Scene s, double v_rel, std::uint32_t material, double gap_m, double x_centre) {
  const double c = 0.5 * s.y_length_m;
  const double half = 0.5 * (kDiameter + gap_m);
  auto wrap = [&](double x) { return x < 0.0 ? x + s.x_length_m : x >= s.x_length_m ? x - s.x_length_m : x; };
  s.particles = {particle({wrap(x_centre - half), c, c}, {0.5 * v_rel, 0, 0}, material),
                 particle({wrap(x_centre + half), c, c}, {-0.5 * v_rel, 0, 0}, material)};
  return s;
}

// Minimum-image centre distance of the scene's first two particles along x.
double initial_distance(const Scene& s) {
  double d = s.particles[1].position_m.x - s.particles[0].position_m.x;
  return std::abs(d - s.x_length_m * std::round(d / s.x_length_m));
}

std::vector<ContactEvent> events_of_kind(const ArkodeReference& ref, ContactEventKind kind) {
  std::vector<ContactEvent> out;
  for (const ContactEvent& e : ref.contact_events())
    if (e.kind == kind) out.push_back(e);
  return out;
}

double relative_velocity_x(const ArkodeReference& ref) { return ref.velocities()[1].x - ref.velocities()[0].x; }

HertzJkr jkr_law(const Scene& s) { return HertzJkr(*pair_model(s, 1, 1).jkr); }

}  // namespace

TEST_CASE("ARKODE reference: binary linear collision gives e and t_c of the closed form") {
  const double v_rel = 0.1;  // m/s
  const double gap = 1e-3 * kDiameter;
  const double m_star = 0.5 * paper_mass();
  const double k = paper_stiffness();
  CHECK(k == doctest::Approx(1540.9512).epsilon(1e-7));
  const double gamma_n = linear_damping_for_restitution(0.9, m_star, k);
  const double t_c = linear_contact_time(k, gamma_n, m_star);  // pi / sqrt(k/m* - (gamma_n/2m*)^2)
  CHECK(t_c == doctest::Approx(1.5868e-6).epsilon(1e-4));
  // In the box interior, and straddling the periodic boundary at x = 0 (minimum image).
  for (const double centre : {10.0 * kDiameter, 0.0}) {
    CAPTURE(centre);
    const Scene scene = head_on_pair(empty_box(0.9), v_rel, 0, gap, centre);
    ArkodeReference ref(scene);
    ref.advance_to(4e-6);
    const auto touch = events_of_kind(ref, ContactEventKind::touch);
    const auto separation = events_of_kind(ref, ContactEventKind::separation);
    REQUIRE(touch.size() == 1);
    REQUIRE(separation.size() == 1);
    CHECK(ref.contact_events().size() == 2);  // neither event found twice at its restart point
    CHECK(!ref.in_contact(0, 1));
    // Free flight to the touch: the dense output is exact for straight lines, so the touch
    // time is the analytic one up to the round-off of |r_ij| (1e-20 m at 1e-4 m, i.e.
    // 1e-19 s at 0.1 m/s).
    const double t_touch = (initial_distance(scene) - kDiameter) / v_rel;
    CHECK(std::abs(touch[0].time_s - t_touch) < 1e-18);
    CHECK(std::abs(touch[0].overlap_m) < 1e-19);
    // Restitution from the event velocities (the unclipped dashpot gives exactly e between
    // the two delta = 0 crossings), and from the free flight after separation. 1e-8 relative:
    // the integration error (rtol 1e-10 over ~100 steps) is orders below it.
    const double e_events = -separation[0].normal_velocity_m_per_s / touch[0].normal_velocity_m_per_s;
    const double e_after = relative_velocity_x(ref) / v_rel;
    CHECK(std::abs(e_events - 0.9) < 0.9e-8);
    CHECK(std::abs(e_after - 0.9) < 0.9e-8);
    // Contact duration against t_c to 1e-9 relative (1.6e-15 s); this measures the root
    // location during contact, which the engine will be held to 1e-12 s against.
    const double duration = separation[0].time_s - touch[0].time_s;
    CHECK(std::abs(duration - t_c) < 1e-9 * t_c);
    MESSAGE("linear collision: e - 0.9 = " << e_events - 0.9 << " (events), " << e_after - 0.9
                                           << " (after); t_c error " << duration - t_c << " s (relative "
                                           << (duration - t_c) / t_c << "); touch time error "
                                           << touch[0].time_s - t_touch << " s; " << ref.steps() << " steps");
  }
}

TEST_CASE("ARKODE reference: elastic bounce on the wall at rest, with gravity") {
  const double g = 9.81, m = paper_mass(), k = paper_stiffness();
  const double v0 = 0.1, drop = 1e-7;  // downward speed (m/s) at a surface height of 0.1 um
  Scene scene = empty_box();
  scene.gravity_m_per_s2 = g;
  scene.bottom_wall = linear_wall(k);
  scene.particles = {particle({1e-3, 1e-3, kRadius + drop}, {0.0, 0.0, -v0})};
  ArkodeReference ref(scene);
  const double e0 = ref.mechanical_energy();
  ref.advance_to(6e-6);
  const auto touch = events_of_kind(ref, ContactEventKind::wall_touch);
  const auto separation = events_of_kind(ref, ContactEventKind::wall_separation);
  REQUIRE(touch.size() == 1);
  REQUIRE(separation.size() == 1);
  CHECK(touch[0].i == 0);
  CHECK(touch[0].j == kWall);
  // Free fall: v_imp = sqrt(v0^2 + 2 g h) at t = (v_imp - v0)/g (the interpolant is exact
  // for a parabola).
  const double v_imp = std::sqrt(v0 * v0 + 2.0 * g * drop);
  CHECK(std::abs(touch[0].time_s - (v_imp - v0) / g) < 1e-18);
  CHECK(-touch[0].normal_velocity_m_per_s == doctest::Approx(v_imp).epsilon(1e-12));
  // Elastic spring, no dashpot: the rebound speed equals the impact speed (1e-8 relative).
  CHECK(std::abs(separation[0].normal_velocity_m_per_s - v_imp) < 1e-8 * v_imp);
  // In contact, delta = R - z obeys delta'' = -(k/m) delta + g: an oscillation about
  // delta_e = m g / k of amplitude A = sqrt(delta_e^2 + (v_imp/omega)^2), so the contact lasts
  // (pi + 2 asin(delta_e/A)) / omega. Gravity lengthens pi sqrt(m/k) by 2 asin(delta_e/A)/pi
  // = 4.5e-5 here, far above 1e-8: the test uses the exact form.
  const double omega = std::sqrt(k / m);
  const double delta_e = m * g / k;
  const double amplitude = std::hypot(delta_e, v_imp / omega);
  const double t_contact = (std::numbers::pi + 2.0 * std::asin(delta_e / amplitude)) / omega;
  const double duration = separation[0].time_s - touch[0].time_s;
  CHECK(std::abs(duration - t_contact) < 1e-8 * t_contact);
  CHECK(std::abs(ref.mechanical_energy() - e0) < 1e-9 * e0);  // nothing dissipates
  MESSAGE("wall bounce: rebound/impact - 1 = " << separation[0].normal_velocity_m_per_s / v_imp - 1.0
                                               << "; duration error " << duration - t_contact << " s (relative "
                                               << (duration - t_contact) / t_contact << "); pi sqrt(m/k) is "
                                               << (std::numbers::pi / omega - t_contact) / t_contact
                                               << " relative off the gravity-corrected duration");
}

TEST_CASE("ARKODE reference: undamped JKR sticks below and separates above v_stick, with the energy balance") {
  Scene base = empty_box();
  add_cohesion(base, JkrDamping::none);
  const HertzJkr law = jkr_law(base);
  const double m_star = pair_model(base, 1, 1).reduced_mass_kg;
  // Work of separation W = U(rupture), U(delta) = integral of F from the touch overlap
  // -touch_tolerance (zero at touch; the bond forms there). It differs from the integral
  // from delta = 0 by (8/9) F_c touch_tolerance = 5e-24 J (1e-7 of W), which the v_out
  // check below would see (amplified 50x).
  const double w = law.elastic_work(-law.touch_tolerance(), law.rupture_overlap());
  CHECK(w == doctest::Approx(5.5801e-17).epsilon(1e-4));
  CHECK(std::abs(w - law.elastic_work(0.0, law.rupture_overlap())) < 1e-23);
  const double v_stick = std::sqrt(2.0 * w / m_star);
  CHECK(v_stick == doctest::Approx(5.331e-4).epsilon(1e-3));
  const double gap = 1e-9;

  SUBCASE("0.99 v_stick sticks; the energy is conserved over the bonded oscillations") {
    const Scene scene = head_on_pair(base, 0.99 * v_stick, 1, gap, 10.0 * kDiameter);
    ArkodeReference ref(scene);
    const double e0 = ref.mechanical_energy();
    double worst = 0.0;
    // About 10 oscillation periods (~2e-5 s each), sampled 400 times.
    for (int s = 1; s <= 400; ++s) {
      ref.advance_to(s * 5e-7);
      worst = std::max(worst, std::abs(ref.mechanical_energy() - e0) / e0);
    }
    CHECK(ref.bonded(0, 1));
    REQUIRE(ref.bond_events().size() == 1);
    CHECK(ref.bond_events()[0].kind == graph::BondEventKind::formed);
    // The energy is continuous at touch (U(0) = 0) and conserved between events; 1e-9
    // relative leaves room for the accumulated integration error at rtol 1e-10.
    CHECK(worst < 1e-9);
    MESSAGE("JKR 0.99 v_stick: worst relative energy error over 2e-4 s: " << worst << "; " << ref.steps()
                                                                          << " steps");
  }

  SUBCASE("1.01 v_stick separates with v_out^2 = v_in^2 - 2W/m*") {
    const double v_in = 1.01 * v_stick;
    const Scene scene = head_on_pair(base, v_in, 1, gap, 10.0 * kDiameter);
    ArkodeReference ref(scene);
    const double e0 = ref.mechanical_energy();
    ref.advance_to(2e-4);
    const auto formed = events_of_kind(ref, ContactEventKind::bond_formed);
    const auto ruptured = events_of_kind(ref, ContactEventKind::bond_ruptured);
    REQUIRE(formed.size() == 1);
    REQUIRE(ruptured.size() == 1);
    REQUIRE(ref.bond_events().size() == 2);
    CHECK(!ref.bonded(0, 1));
    const double v_out = relative_velocity_x(ref);
    const double expected = std::sqrt(v_in * v_in - 2.0 * w / m_star);
    // 1e-6 relative: v_out^2 is 2% of v_in^2 here, so errors in the energy are amplified 50x
    // in v_out^2; still far below the bound at rtol 1e-10.
    CHECK(std::abs(v_out - expected) < 1e-6 * expected);
    CHECK(std::abs(ref.mechanical_energy() - (e0 - w)) < 1e-6 * w);  // E drops by W at rupture
    // Events at their thresholds: a few ulps of |r_ij| (1.4e-20 m) plus the bracket
    // (~1e-22 s times the speed).
    CHECK(std::abs(formed[0].overlap_m + law.touch_tolerance()) < 1e-18);
    CHECK(std::abs(ruptured[0].overlap_m - law.rupture_overlap()) < 1e-18);
    // The bond events carry the same figures, i < j.
    CHECK(ref.bond_events()[1].i == 0);
    CHECK(ref.bond_events()[1].j == 1);
    CHECK(ref.bond_events()[1].time_s == ruptured[0].time_s);
    CHECK(ref.bond_events()[1].normal_velocity_m_per_s == doctest::Approx(v_out).epsilon(1e-6));
    MESSAGE("JKR 1.01 v_stick: v_out " << v_out << " m/s, relative error " << (v_out - expected) / expected
                                       << "; touch overlap + tol = " << formed[0].overlap_m + law.touch_tolerance()
                                       << " m, rupture overlap error " << ruptured[0].overlap_m - law.rupture_overlap()
                                       << " m; bonded for " << ruptured[0].time_s - formed[0].time_s << " s");
  }
}

TEST_CASE("ARKODE reference: a prescribed dimer pulled apart ruptures at the analytic time") {
  Scene scene = empty_box();
  add_cohesion(scene, JkrDamping::none);
  const double v = 1e-3;  // relative speed (m/s), apart
  const double c = 10.0 * kDiameter;
  scene.particles = {particle({c - kRadius, c, c}, {-0.5 * v, 0, 0}, 1),
                     particle({c + kRadius, c, c}, {0.5 * v, 0, 0}, 1)};
  for (ParticleSpec& p : scene.particles) p.prescribed = true;
  const HertzJkr law = jkr_law(scene);
  ArkodeReference ref(scene);
  REQUIRE(ref.bonded(0, 1));  // touching at t = 0: bonded, with a formation event at t = 0
  REQUIRE(ref.bond_events().size() == 1);
  CHECK(ref.bond_events()[0].time_s == 0.0);
  // delta(t) = delta(0) - v t, so the bond breaks at t_r = (delta(0) - delta_r) / v.
  const double delta0 = kDiameter - initial_distance(scene);
  const double t_rupture = (delta0 - law.rupture_overlap()) / v;
  // Just before rupture the force is at its minimum -F_c (the force-minimum criterion);
  // 1e-10 s before, delta - delta_r = 1e-13 m and F + F_c ~ F''(delta_r) (1e-13 m)^2 / 2
  // ~ 1e-9 F_c.
  ref.advance_to(t_rupture - 1e-10);
  const double force_before = ref.pair_force(0, 1);
  CHECK(force_before == doctest::Approx(-law.pull_off_force()).epsilon(1e-6));
  ref.advance_to(2.0 * t_rupture);
  REQUIRE(ref.bond_events().size() == 2);
  const graph::BondEvent& rupture = ref.bond_events()[1];
  CHECK(rupture.kind == graph::BondEventKind::ruptured);
  // The brief asks for 1e-13 s; the motion is exact (no acceleration) and so is the dense
  // output, leaving the round-off of delta = D - |r_ij| (~1.4e-20 m at 1e-4 m) over v:
  // 1.4e-17 s. Bound: 1e-16 s.
  CHECK(std::abs(rupture.time_s - t_rupture) < 1e-16);
  CHECK(rupture.normal_velocity_m_per_s == doctest::Approx(v).epsilon(1e-14));
  CHECK(ref.pair_force(0, 1) == 0.0);
  CHECK(!ref.bonded(0, 1));
  CHECK(ref.velocities()[0].x == -0.5 * v);  // prescribed: the velocity never changes
  CHECK(ref.velocities()[1].x == 0.5 * v);
  MESSAGE("prescribed dimer: rupture at " << rupture.time_s << " s, error " << rupture.time_s - t_rupture
                                          << " s; F/F_c + 1 at 1e-10 s before: "
                                          << force_before / law.pull_off_force() + 1.0);
}

TEST_CASE("ARKODE reference: damped JKR head-on at 0.1 m/s (cross-check of docs/physics.md)") {
  Scene scene = empty_box();
  add_cohesion(scene, JkrDamping::tsuji);  // restitution 0.9
  const double v_in = 0.1;
  scene = head_on_pair(scene, v_in, 1, 1e-9, 10.0 * kDiameter);
  ArkodeReference ref(scene);
  ref.advance_to(4e-5);
  REQUIRE(ref.bond_events().size() == 2);
  CHECK(!ref.bonded(0, 1));
  const double ratio = relative_velocity_x(ref) / v_in;
  // Not an analytic value: docs/physics.md measured 0.8955 with the engine's fixed step and
  // 0.8956 at dt/20. An engine-independent cross-check of that figure, to 0.5%.
  CHECK(ratio == doctest::Approx(0.8955).epsilon(5e-3));
  MESSAGE("damped JKR at 0.1 m/s: rebound ratio " << ratio << "; " << ref.steps() << " steps");
}

TEST_CASE("ARKODE reference: simultaneous contacts are all applied") {
  // A particle at rest between two that approach it symmetrically: both contacts start at
  // the same instant (to round-off) and must both be seen, each exactly once.
  const double v = 0.1, gap = 1e-7;
  Scene scene = empty_box(0.9);
  const double c = 10.0 * kDiameter, step = kDiameter + gap;
  scene.particles = {particle({c - step, c, c}, {v, 0, 0}), particle({c, c, c}),
                     particle({c + step, c, c}, {-v, 0, 0})};
  ArkodeReference ref(scene);
  ref.advance_to(1e-5);
  const auto touch = events_of_kind(ref, ContactEventKind::touch);
  const auto separation = events_of_kind(ref, ContactEventKind::separation);
  REQUIRE(touch.size() == 2);
  REQUIRE(separation.size() == 2);
  CHECK(ref.contact_events().size() == 4);
  // The two gaps differ by the round-off of the positions (ulp(1e-3 m) = 2.2e-19 m, i.e.
  // 2e-18 s at 0.1 m/s): simultaneous to 1e-17 s.
  CHECK(std::abs(touch[0].time_s - touch[1].time_s) < 1e-17);
  CHECK(std::abs(touch[0].time_s - gap / v) < 1e-17);
  CHECK(std::abs(separation[0].time_s - separation[1].time_s) < 1e-16);
  // Momentum (zero) and the mirror symmetry survive.
  const auto& u = ref.velocities();
  CHECK(std::abs(u[0].x + u[1].x + u[2].x) < 1e-12 * v);
  CHECK(std::abs(u[0].x + u[2].x) < 1e-12 * v);
  CHECK(std::abs(u[1].x) < 1e-12 * v);
}

TEST_CASE("ARKODE reference: exactly simultaneous wall contacts are applied together") {
  // Three identical particles side by side (not touching) falling onto the wall: their wall
  // root functions are equal bit for bit, so ARKODE reports the three roots at one time.
  Scene scene = empty_box();
  scene.gravity_m_per_s2 = 9.81;
  scene.bottom_wall = linear_wall(paper_stiffness());
  for (int i = 0; i < 3; ++i)
    scene.particles.push_back(particle({(2.0 + 3.0 * i) * kDiameter, 1e-3, kRadius + 1e-7}, {0.0, 0.0, -0.1}));
  ArkodeReference ref(scene);
  ref.advance_to(6e-6);
  const auto touch = events_of_kind(ref, ContactEventKind::wall_touch);
  const auto separation = events_of_kind(ref, ContactEventKind::wall_separation);
  REQUIRE(touch.size() == 3);
  REQUIRE(separation.size() == 3);
  for (int i = 1; i < 3; ++i) {
    CHECK(touch[i].time_s == touch[0].time_s);
    CHECK(separation[i].time_s == separation[0].time_s);
  }
  CHECK(ref.restarts() == 2);  // one restart per event time, not per event
  for (const Vec3& v : ref.velocities()) CHECK(v.z == ref.velocities()[0].z);
}

TEST_CASE("ARKODE reference: default settings against tight tolerances and the order-6 pair") {
  // Damped JKR at 0.1 m/s has no closed form. Convergence instead: the default (order 8,
  // rtol 1e-10) against order 8 at rtol 1e-13 with absolute tolerances 1e4 times tighter,
  // and an independent pair (Verner 6(5), same tight tolerances), which converges more
  // slowly (its rupture time is 6e-16 s off at rtol 1e-13, 1e-16 s at 1e-14; measured).
  Scene scene = empty_box();
  add_cohesion(scene, JkrDamping::tsuji);
  scene = head_on_pair(scene, 0.1, 1, 1e-9, 10.0 * kDiameter);
  ReferenceSettings tight;
  tight.relative_tolerance = 1e-13;
  tight.position_tolerance_m = 1e-24;
  tight.velocity_tolerance_m_per_s = 1e-20;
  ReferenceSettings tight_order_6 = tight;
  tight_order_6.order = 6;
  ArkodeReference by_default(scene), converged(scene, tight), order_6(scene, tight_order_6);
  for (ArkodeReference* r : {&by_default, &converged, &order_6}) {
    r->advance_to(4e-5);
    REQUIRE(r->bond_events().size() == 2);
  }
  auto rupture_time = [](const ArkodeReference& r) { return r.bond_events()[1].time_s; };
  const double error_default = rupture_time(by_default) - rupture_time(converged);
  const double error_order_6 = rupture_time(order_6) - rupture_time(converged);
  const double rebound_default = relative_velocity_x(by_default) / relative_velocity_x(converged) - 1.0;
  // The bond forms in free flight: the same instant to round-off in all three.
  CHECK(std::abs(by_default.bond_events()[0].time_s - converged.bond_events()[0].time_s) < 1e-19);
  // The default places the rupture within 1e-16 s of the converged one (the engine will be
  // held to 1e-12 s against it; measured 2.5e-17 s) and the rebound within 1e-8 (measured
  // 2e-9: the default absolute velocity tolerance, 1e-16 m/s, is what limits it; 1e-20 m/s
  // would give 4e-12 here but fails on a particle resting on the wall, whose force
  // round-off alone is larger).
  CHECK(std::abs(error_default) < 1e-16);
  CHECK(std::abs(rebound_default) < 1e-8);
  CHECK(std::abs(error_order_6) < 1e-15);
  MESSAGE("damped JKR at 0.1 m/s: rupture time of the default " << error_default << " s and of order 6 at rtol 1e-13 "
          << error_order_6 << " s off the converged one; default rebound " << rebound_default << " relative off; "
          << by_default.steps() << " / " << converged.steps() << " / " << order_6.steps() << " steps");
}

TEST_CASE("ARKODE reference: a late event is located far below ARKODE's own root tolerance") {
  // A particle released at rest falls onto the wall at t = sqrt(2h/g) = 1e-2 s (one
  // vibration period). ARKODE alone brackets roots to 100 u (|t| + |h|) >= 2.2e-16 s there;
  // the refinement on the dense output (exact for the parabola) must do far better. Bound
  // 1e-17 s: the round-off of the height (ulp(5e-4 m) = 1e-19 m) over the impact speed
  // 0.098 m/s, with a margin of 10.
  const double g = 9.81, t_fall = 1e-2;
  const double drop = 0.5 * g * t_fall * t_fall;
  Scene scene = empty_box();
  scene.gravity_m_per_s2 = g;
  scene.bottom_wall = linear_wall(paper_stiffness());
  scene.particles = {particle({1e-3, 1e-3, kRadius + drop})};
  ArkodeReference ref(scene);
  ref.advance_to(1.001e-2);
  const auto touch = events_of_kind(ref, ContactEventKind::wall_touch);
  REQUIRE(touch.size() == 1);
  const double expected = std::sqrt(2.0 * (scene.particles[0].position_m.z - kRadius) / g);
  CHECK(std::abs(touch[0].time_s - expected) < 1e-17);
  MESSAGE("late wall touch at t = " << touch[0].time_s << " s, error " << touch[0].time_s - expected
                                    << " s (ARKODE's own root tolerance there: >= " << 100.0 * 2.220446e-16 * expected
                                    << " s); " << ref.steps() << " steps");
}

TEST_CASE("ARKODE reference: unsupported scenes are refused") {
  Scene many = empty_box();
  for (int i = 0; i < 65; ++i)  // 2 d apart on an 8 x 9 grid: no contacts
    many.particles.push_back(particle({(i % 8 + 0.5) * 2 * kDiameter, (i / 8 + 0.5) * 2 * kDiameter, kDiameter}));
  CHECK_THROWS_AS(ArkodeReference{many}, std::invalid_argument);
  many.particles.resize(64);
  CHECK_NOTHROW(ArkodeReference{many});
  Scene top = head_on_pair(empty_box(), 0.1, 0, 1e-7, 10.0 * kDiameter);
  top.top_wall = TopWallSettings{0.2};
  CHECK_THROWS_AS(ArkodeReference{top}, std::invalid_argument);
  CHECK_THROWS_AS(ArkodeReference{empty_box()}, std::invalid_argument);  // no particles
  ArkodeReference ref(head_on_pair(empty_box(), 0.1, 0, 1e-7, 10.0 * kDiameter));
  ref.advance_to(1e-6);
  CHECK_THROWS_AS(ref.advance_to(0.5e-6), std::invalid_argument);  // no going back
  CHECK_THROWS_AS(ref.pair_force(0, 0), std::out_of_range);
}
