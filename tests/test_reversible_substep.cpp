// The time-reversible JKR sub-step (issue 11, point 5; integrators/dem/integrators/
// orbit_step_size.hpp, jkr_substepper.hpp; docs/physics.md, "Time stepping").
//
// 1. The orbit bounds the sub-step is chosen from: the largest speed and stiffness on the
//    bonded orbit through a state, against a brute-force scan of the orbit (energy conservation
//    on a fine grid of overlaps).
// 2. The consequence the issue asks for: an undamped bonded JKR pair (no wall, no gravity,
//    no damping) under the multirate scheme at tolerance 1e-6 over 1000 oscillations keeps
//    its energy error bounded: no linear trend (a least-squares line through the error has a
//    slope consistent with zero) and below 1e-3 W (W: the work of separation, 5.58e-17 J).
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <vector>

#include "dem/analysis/breakage_rate.hpp"
#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/orbit_step_size.hpp"
#include "dem/system.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

TEST_CASE("orbit bound: the speed and stiffness bounds hold along the whole bonded orbit, and are attained") {
  Scene scene = empty_box();
  add_cohesion(scene, JkrDamping::none);
  const HertzJkr law(*pair_model(scene, 1, 1).jkr);
  const double m_star = pair_model(scene, 1, 1).reduced_mass_kg;
  const double delta_0 = law.zero_load_overlap(), delta_r = law.rupture_overlap();
  const double range = delta_0 - delta_r;
  // Orbits through several states: at rest near the rupture overlap, at zero load moving, compressed.
  struct Start {
    double overlap, rate;
  };
  const double v_scale = std::sqrt(2.0 * -law.elastic_work(delta_r, delta_0) / m_star);  // speed at the well's bottom
  for (const Start s : {Start{delta_r + 0.01 * range, 0.0}, Start{delta_0, 0.3 * v_scale}, Start{delta_0, -0.8 * v_scale},
                        Start{delta_0 + 0.5 * range, 0.1 * v_scale}}) {
    CAPTURE(s.overlap);
    CAPTURE(s.rate);
    const BondedOrbitBound bound = bonded_orbit_bound(law, s.overlap, s.rate, m_star);
    const double energy = 0.5 * m_star * s.rate * s.rate + law.elastic_work(delta_0, s.overlap);
    // Brute force: scan the overlap on a fine grid over the orbit's compressive side; the
    // speed from energy conservation, the stiffness by a central difference of the force.
    double v_max = 0.0, k_max = 0.0, delta_max = delta_0;
    for (int k = 0; k <= 200000; ++k) {
      const double delta = delta_r + (5.0 * range) * k / 200000.0;
      const double kinetic = energy - law.elastic_work(delta_0, delta);
      if (kinetic < 0.0) continue;
      delta_max = std::max(delta_max, delta);
      v_max = std::max(v_max, std::sqrt(2.0 * kinetic / m_star));
      const double dd = 1e-6 * range;
      k_max = std::max(k_max, (law.elastic_force(delta + dd) - law.elastic_force(delta - dd)) / (2.0 * dd));
    }
    // Attained: the speed at the well's bottom exactly (to round-off, 1e-12), the stiffness at the
    // far turning point to the grid (a spacing of 2.5e-5 range in overlap: 1e-4 relative in F').
    CHECK(bound.max_speed_m_per_s == doctest::Approx(v_max).epsilon(1e-12));
    CHECK(bound.max_stiffness_n_per_m == doctest::Approx(k_max).epsilon(1e-4));
    CHECK(bound.max_stiffness_n_per_m >= k_max * (1.0 - 1e-9));  // a bound, not only an estimate
    CHECK(delta_max <= 5.0 * range);  // the scan covered the orbit
  }
}

// ---------------------------------------------------------------------------------------
// 2. The undamped bonded pair over 1000 oscillations.
namespace {

double pair_overlap(const System& sys) {
  const Vec3 d = sys.particles().position[0] - sys.particles().position[1];
  return kDiameter - std::sqrt(norm_squared(d));
}
double closing_speed(const System& sys) { return sys.particles().velocity[0].x - sys.particles().velocity[1].x; }

double report_value(const Integrator& integrator, const char* name) {
  for (const auto& [key, value] : integrator.report())
    if (key == name) return value;
  return -1.0;
}


// The pair, released at rest 0.01 L inside its rupture overlap (L: the JKR range): it swings
// over almost the whole bonded branch, between there and the far turning point (period
// 2.5e-5 s). Released exactly at the rupture overlap, as in tests/test_hard_cases.cpp case c,
// any energy gain at all would break the bond at the first return; 0.01 L leaves F_c 0.01 L
// = 0.037 W. Runs `oscillations` oscillations (counted as reversals of the closing speed at
// macro-step ends) with the macro step at most max_dt; the error E(t) - E(0), in units of W,
// at every macro-step end.
struct OscillationRun {
  double t_end = 0.0, worst = 0.0, wall_s = 0.0;
  std::size_t macro_steps = 0;
  double substeps = 0.0, trials = 0.0, rejected = 0.0;
  double roundoff_w = 0.0;  // the trend's resolution over the run (below)
  analysis::LineFit fit;  // of the block means (below)
};

// With `landing_seed`, the run advances to random sample times instead of by whole macro
// steps: every sample cuts a macro step short (the rest is taken next, Multirate::note_landing),
// so the intervals, and the equal sub-steps they are divided into, vary in length.
OscillationRun undamped_pair(int oscillations, std::optional<double> max_dt,
                             std::optional<std::uint64_t> landing_seed = std::nullopt) {
  Scene scene = empty_box();
  add_cohesion(scene, JkrDamping::none);
  const HertzJkr law(*pair_model(scene, 1, 1).jkr);
  const double m_star = pair_model(scene, 1, 1).reduced_mass_kg;
  const double delta_r = law.rupture_overlap();
  const double release = delta_r + 0.01 * (law.zero_load_overlap() - delta_r);
  scene = head_on_pair(scene, 0.0, 1, -release);
  scene.dt_s = paper_step();
  scene.integrator = IntegratorKind::multirate;
  scene.tolerance = 1e-6;
  scene.max_dt_s = max_dt;
  System sys(scene);
  REQUIRE(!sys.has_gravity());
  REQUIRE(sys.bottom_wall() == nullptr);
  // Inside the bonded range at t = 0: the engine bonds the pair at construction
  // (System::record_initial_bonds).
  REQUIRE(sys.bonds()->bond_count() == 1);
  const auto integrator = make_integrator(sys.scene(), sys);

  const double w = -law.elastic_work(delta_r, 0.0);  // work of separation, 5.58e-17 J
  const auto energy = [&] {
    const double v = closing_speed(sys);
    return 0.5 * m_star * v * v + law.elastic_work(delta_r, pair_overlap(sys));
  };
  const double e0 = energy();
  std::vector<double> time, error;
  int reversals = 0;
  double previous_speed = closing_speed(sys);
  bool bonded = true;
  const auto started = std::chrono::steady_clock::now();
  std::mt19937_64 landing(landing_seed.value_or(0));
  for (std::uint64_t steps = 0; steps < 10'000'000 && reversals < 2 * oscillations && bonded; ++steps) {
    if (landing_seed) {
      // Samples 0.1 to 2.1 default macro steps apart (100 dt), at no multiple of anything.
      const double gap = (0.1 + 2.0 * static_cast<double>(landing() >> 11) * 0x1.0p-53) * 100.0 * paper_step();
      integrator->advance_to(sys, sys.time() + gap, 1000);
    } else {
      integrator->step(sys);
    }
    const double speed = closing_speed(sys);
    if ((speed > 0.0) != (previous_speed > 0.0) && previous_speed != 0.0) ++reversals;
    previous_speed = speed;
    time.push_back(sys.time());
    error.push_back((energy() - e0) / w);
    bonded = sys.bonds()->bond_count() == 1;
  }
  OscillationRun run;
  run.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  REQUIRE(bonded);
  REQUIRE(reversals == 2 * oscillations);
  run.t_end = time.back();
  run.macro_steps = time.size();
  for (const double e : error) run.worst = std::max(run.worst, std::abs(e));
  // The trend: the error oscillates with the orbit's phase, so successive samples are not
  // independent. Averaged over blocks of 10 oscillations, the oscillation averages out and
  // the block means are near independent: the slope's standard error from their residuals is
  // honest.
  const int blocks = oscillations / 10;
  std::vector<double> block_time(blocks, 0.0), block_error(blocks, 0.0), block_count(blocks, 0.0);
  for (std::size_t k = 0; k < time.size(); ++k) {
    const int b = std::min(blocks - 1, static_cast<int>(time[k] / run.t_end * blocks));
    block_time[b] += time[k];
    block_error[b] += error[k];
    block_count[b] += 1.0;
  }
  std::vector<double> bt, be;
  for (int b = 0; b < blocks; ++b)
    if (block_count[b] > 0.0) {
      bt.push_back(block_time[b] / block_count[b]);
      be.push_back(block_error[b] / block_count[b]);
    }
  run.fit = analysis::fit_line(bt, be);
  run.substeps = report_value(*integrator, "jkr_substeps");
  run.rejected = report_value(*integrator, "jkr_substeps_rejected");
  // Round-off: each sub-step rounds the positions to an ulp of |x| (5e-4 m: 1.1e-19 m), an
  // energy change of up to F ulp with |F| <= 2 F_c on the orbit; with random signs these walk
  // to sqrt(N) 2 F_c ulp over N sub-steps. The trend's resolution is 3 times that (1.2e-6 W at
  // 785 sub-steps an oscillation): a drift below it cannot be told from round-off.
  const double x_scale = std::max(norm(sys.particles().position[0]), norm(sys.particles().position[1]));
  const double ulp = std::nextafter(x_scale, 1.0) - x_scale;
  run.roundoff_w = 3.0 * std::sqrt(run.substeps) * 2.0 * law.pull_off_force() * ulp / w;
  run.trials = run.substeps + run.rejected;
  const double drift = run.fit.slope * run.t_end;
  MESSAGE("undamped bonded JKR pair, tolerance 1e-6, max_dt " << (max_dt ? *max_dt : 100.0 * paper_step()) << " s, "
          << oscillations << " oscillations in " << run.t_end << " s (" << run.macro_steps
          << " macro steps): max |E - E0| = " << run.worst << " W; slope " << run.fit.slope << " +- "
          << run.fit.slope_stderr << " W/s (standard error, " << bt.size() << " block means), would-be drift over the run "
          << drift << " +- " << 1.98 * run.fit.slope_stderr * run.t_end << " W (95%); " << run.substeps / oscillations
          << " sub-steps (round-off resolution of the drift " << run.roundoff_w << " W) and " << run.trials / oscillations << " force evaluations per oscillation; "
          << 1e6 * run.wall_s / oscillations << " us wall time per oscillation");
  return run;
}

constexpr int kOscillations = 1000;  // 0.5 s in Release

}  // namespace

TEST_CASE("reversible JKR sub-step: an undamped bonded pair over 1000 oscillations at the default macro step") {
  // The default macro step of a scene without linear contacts: 100 dt = 3.17e-6 s, 8 a period.
  const OscillationRun run = undamped_pair(kOscillations, std::nullopt);
  // The bound on the error (measured 3.5e-5 W: Verlet's bounded O(h^2) oscillation of
  // the energy at the sub-step h = 3.2e-8 s, (omega0 h)^2 2.31 W = 1.7e-4 W as in
  // tests/integrator_kinds.hpp; the local controller this replaced: 7.9e-2 W).
  CHECK(run.worst < 1e-3);
  // No trend: the drift the fitted slope makes over the run is within 2 standard errors (a 95%
  // test) plus the round-off resolution (above). Measured 1.0e-7 +- 0.6e-7 W against a
  // resolution of 1.2e-6 W + 2 sigma; the local controller this replaced drifts by -7.9e-2 W
  // (slope -3.17 +- 0.002 W/s), the earlier symmetric-root attempt by 4.5e-5 W.
  const double drift = std::abs(run.fit.slope) * run.t_end;
  CHECK(drift < 2.0 * run.fit.slope_stderr * run.t_end + run.roundoff_w);
  // One constant sub-step: an undamped orbit's energy is invariant, so the plan never changes
  // and nothing is rejected (a rejection would be a change of the step in mid-orbit).
  CHECK(run.rejected == 0.0);
}

TEST_CASE("reversible JKR sub-step: the same pair at a macro step of 1e-6 s") {
  // The earlier symmetric-root attempt left a drift that depended on where the macro-step
  // ends fell in the orbit (docs/performance.md); here 1e-6 s, 25 a period, not commensurate
  // with the sub-step: each interval holds 32 equal sub-steps of 3.1e-8 s.
  const OscillationRun run = undamped_pair(kOscillations, 1e-6);
  CHECK(run.worst < 1e-3);  // the bound
  CHECK(std::abs(run.fit.slope) * run.t_end < 2.0 * run.fit.slope_stderr * run.t_end + run.roundoff_w);  // as above
  CHECK(run.rejected == 0.0);
}

TEST_CASE("reversible JKR sub-step: the same pair advanced to random sample times (macro steps cut short)") {
  // Each interval's sub-steps are equal, but the intervals differ (a sample cuts one short,
  // the rest is taken next), so the sub-step changes between intervals: the step sequence is
  // no longer symmetric, and the energy does trend. Measured: a drift of 1.9e-5 +- 0.3e-5 W
  // over the run (12 standard errors; 190 times the fixed-grid case's), the error's maximum
  // 4.5e-5 W. What holds here is the bound, on the error and on the drift alike; the
  // local controller this replaced drifted by -7.9e-2 W over the same 1000 oscillations, so
  // the drift bound is a real test (docs/performance.md, "Reversible JKR sub-step").
  const OscillationRun run = undamped_pair(kOscillations, std::nullopt, 20261215u);
  CHECK(run.worst < 1e-3);
  CHECK(std::abs(run.fit.slope) * run.t_end < 1e-3);
}
