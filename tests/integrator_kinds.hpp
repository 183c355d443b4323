#pragma once
// One tag type per integrator kind, for tests written once as doctest TEST_CASE_TEMPLATE
// bodies over DEM_INTEGRATOR_KINDS: every integrator runs the same physics checks, built
// through make_integrator from scene.integrator = K::kind.
//
// A check whose bound is the same for every integrator (a bound of the issue, or one that
// follows from the physics) states it in the test. A check whose bound follows from the
// integrator's own discretisation error reads it from the tag: the members below, each with
// the reason for its value. The adaptive integrators start with the fixed step's bounds
// (they step linear contacts with the same macro step dt, and their JKR sub-steps are meant
// to be more accurate, not less); tighten them once measured.
#include <doctest/doctest.h>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/multirate.hpp"
#include "dem/scene/scene.hpp"

namespace dem::test {

struct FixedStep {
  static constexpr IntegratorKind kind = IntegratorKind::fixed;
  static constexpr const char* name = "fixed";

  // Undamped JKR head-on collision: |(1/2) m* (v_in^2 - v_out^2) - W| / W. Touch and
  // rupture fall somewhere inside a step of 3.17e-8 s; the snap-in force jump of
  // (8/9) F_c is then applied for up to one step too long or short, an energy error of up
  // to about F_c v dt = 1.8e-2 W at v_stick. Measured 8.5e-3 W; 2% is the bound.
  static constexpr double jkr_work_tolerance = 0.02;

  // JKR pair released at rest at its rupture overlap, undamped: |E(t) - E(0)| / W over
  // 3e-4 s. Verlet's energy error on a smooth potential stays bounded, of order
  // (omega0 dt)^2 of the oscillation energy: omega0 = sqrt(k/m*) = 2.69e5 /s with the JKR
  // stiffness at zero load k = 28.5 N/m, (omega0 dt)^2 = 7.3e-5 at 3.17e-8 s, and the well
  // is 2.31 W deep: 1.7e-4 W. Measured 3.6e-5 W.
  static constexpr double jkr_oscillation_energy_tolerance = 1.7e-4;
  static double jkr_oscillation_energy_bound(const Integrator&, const HertzJkr&, double work_of_separation) {
    return jkr_oscillation_energy_tolerance * work_of_separation;
  }

  // Elastic gas of 100 particles, 1e5 steps: |E(t) - E(0)| / E(0). Verlet's energy error
  // is bounded inside a contact, and each contact leaves an error of order (omega dt)^2 of
  // its own energy (omega dt = 0.063 for a pair) with a sign set by where in a step it
  // begins and ends: a random walk over the ~900 contacts of the run. At the phase-averaged
  // 2e-4 per contact of test_dynamics (wall bounce at this step), each on about 2/100 of
  // E(0): sqrt(900) x 2e-4 x 0.02 = 1.2e-4. Measured 7.9e-5; bound 1e-3 (8x the estimate).
  static constexpr double gas_energy_tolerance = 1e-3;

  // Column of 1000 particles released on the wall: the largest E(t) - E(0) allowed beyond
  // the round-off of the energy sum, as a fraction of the column's oscillation energy
  // E(0) - E_equilibrium (6.4e-12 J). None for velocity Verlet: the dashpots dissipate from
  // the first step faster than Verlet's bounded energy error grows (measured: the largest
  // E - E(0) is -1.1e-22 J: the energy never rose above its start).
  static constexpr double column_energy_gain_tolerance = 0.0;
};

struct MultirateStep {
  static constexpr IntegratorKind kind = IntegratorKind::multirate;
  static constexpr const char* name = "multirate";
  // Bounds of the fixed step where the check exercises the macro step alone (linear contacts,
  // walls: the same velocity Verlet at the same step; measured to pass), except the JKR
  // oscillation, whose bound follows from the sub-step error control (below).
  static constexpr double jkr_work_tolerance = FixedStep::jkr_work_tolerance;
  static constexpr double jkr_oscillation_energy_tolerance = FixedStep::jkr_oscillation_energy_tolerance;
  // Undamped JKR oscillation: the sub-step is constant along an undamped orbit (chosen from
  // its energy, integrators/dem/integrators/orbit_step_size.hpp) and each macro interval is
  // divided into equal sub-steps, so the sub-stepping is a constant-step velocity Verlet,
  // symplectic: its energy error stays bounded as the fixed step's does, (omega0 h)^2 of the
  // 2.31 W well (FixedStep above), with h the sub-step, the mean over the run (macro step times
  // intervals over sub-steps; the macro step is constant here). Measured at tolerance 1e-6
  // (h = 3.1e-8 s, bound 1.65e-4 W): 3.52e-5 W. The local error controller this replaced
  // accumulated 1.36e-3 W over the 12 oscillations, 8 times this bound.
  static double jkr_oscillation_energy_bound(const Integrator& integrator, const HertzJkr&, double work_of_separation) {
    double substeps = 0.0, intervals = 0.0;
    for (const auto& [name, value] : integrator.report()) {
      if (name == "jkr_substeps") substeps = value;
      if (name == "jkr_intervals") intervals = value;
    }
    if (substeps <= 0.0) return 0.0;
    const double h = integrator.next_step_size() * intervals / substeps;
    constexpr double omega0 = 2.69e5;  // /s, sqrt(k/m*) at zero load (FixedStep above)
    return (omega0 * h) * (omega0 * h) * 2.31 * work_of_separation;
  }
  static constexpr double gas_energy_tolerance = FixedStep::gas_energy_tolerance;
  static constexpr double column_energy_gain_tolerance = FixedStep::column_energy_gain_tolerance;
};

// The hybrid integrator steps its islands with the multirate scheme: the same bounds.
struct HybridStep : MultirateStep {
  static constexpr IntegratorKind kind = IntegratorKind::hybrid;
  static constexpr const char* name = "hybrid";
};

// Every kind make_integrator builds: each TEST_CASE_TEMPLATE over this list runs for all.
#define DEM_INTEGRATOR_KINDS dem::test::FixedStep, dem::test::MultirateStep, dem::test::HybridStep

// The same scene with the tag's integrator.
template <class K>
Scene with_integrator(Scene scene) {
  scene.integrator = K::kind;
  return scene;
}

}  // namespace dem::test

// Test names read "name<fixed>" and so on (doctest -tc="*<fixed>*" selects one kind).
TYPE_TO_STRING_AS("fixed", dem::test::FixedStep);
TYPE_TO_STRING_AS("multirate", dem::test::MultirateStep);
TYPE_TO_STRING_AS("hybrid", dem::test::HybridStep);
