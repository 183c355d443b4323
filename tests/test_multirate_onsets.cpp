// The multirate scheme's order across the onset of a damped linear contact
// (docs/performance.md, "Multirate: located contact onsets"): a bed particle hits one end of
// a bonded JKR dimer head-on, the linear contact (restitution 0.9, a dashpot that jumps at
// touch and at separation) begins inside a macro step, the dimer's bond ruptures while it is
// pressed. Against the ARKODE reference (tools/reference_problems.hpp: ERKStep of order 8
// at rtol 1e-10, every contact event a located root).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/integrators/multirate.hpp"
#include "reference_problems.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {

constexpr double kImpactSpeed = 0.02;  // m/s: 38 times the dimer's sticking velocity, so the bond ruptures

double contact_time() {
  const double m = paper_mass();
  const double reduced = 0.5 * m;
  const double k = paper_stiffness();
  return linear_contact_time(k, linear_damping_for_restitution(0.9, reduced, k), reduced);
}

// The bed particle (id 0) a gap `gap_m` from the dimer (ids 1 and 2, touching: bonded at
// t = 0), all on the x axis; no gravity, no wall.
Scene impact_on_dimer(double gap_m) {
  Scene s = empty_box(0.9);
  add_cohesion(s, JkrDamping::none);
  const double c = 0.5 * s.x_length_m;
  s.particles = {particle({c - kDiameter - gap_m, c, c}, {kImpactSpeed, 0, 0}, 0), particle({c, c, c}, {}, 1),
                 particle({c + kDiameter, c, c}, {}, 1)};
  return s;
}

// The multirate scheme at macro step h (tolerance 1e-10: the JKR sub-steps far more accurate
// than the macro step), with or without its two corrections, to end_time.
problems::Outcome run_multirate(const Scene& scene, double h, double end_time, bool predict, bool locate) {
  System system(scene);
  MultirateSettings settings;
  settings.base_step_s = h;
  settings.max_step_s = 100.0 * h;  // as make_integrator sets it
  settings.substeps.tolerance = 1e-10;
  settings.substeps.max_step_s = settings.max_step_s;
  settings.predict_dashpot_velocity = predict;
  settings.locate_dashpot_events = locate;
  Multirate integrator(system, settings);
  while (integrator.advance_to(system, end_time, 1'000'000) > 0) {
  }
  problems::Outcome out;
  const ParticleArrays& p = system.particles();
  out.velocity.resize(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) out.velocity[p.id[i]] = p.velocity[i];
  out.bond_events.assign(system.bonds()->events().begin(), system.bonds()->events().end());
  return out;
}

double first_rupture(const problems::Outcome& o) {
  for (const auto& e : o.bond_events)
    if (e.kind == graph::BondEventKind::ruptured) return e.time_s;
  return std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

TEST_CASE("multirate: second order across damped linear-contact onsets next to a JKR pair") {
  const double t_c = contact_time();
  // Onsets at several phases of the macro step: the first-order error of an unlocated onset
  // is (1/2 - theta) h times the dashpot jump, so one phase could hide it; the worst over
  // these shows it (its mean over theta is h/4, its worst h/2).
  const std::vector<double> onset_times = {0.31 * t_c, 0.52 * t_c, 0.77 * t_c, 0.93 * t_c};
  const double end_time = 8.0 * t_c;  // the contact is over (it lasts t_c), the bond broke (at 5.4 ... 6.1 t_c)
  std::vector<problems::Outcome> references;
  for (const double t_touch : onset_times) {
    const Scene scene = impact_on_dimer(kImpactSpeed * t_touch);
    references.push_back(problems::run_reference(scene, end_time));
    REQUIRE(std::isfinite(first_rupture(references.back())));
  }
  // Errors at macro steps t_c/25 ... t_c/200: the worst over the phases of the final velocity
  // error (of the impact speed) and of the rupture time (of t_c).
  struct Errors {
    std::vector<double> velocity, rupture;
  };
  auto errors = [&](bool predict, bool locate) {
    Errors err;
    for (const int divisor : {25, 50, 100, 200}) {
      double worst_v = 0.0, worst_t = 0.0;
      for (std::size_t k = 0; k < onset_times.size(); ++k) {
        const problems::Outcome out =
            run_multirate(impact_on_dimer(kImpactSpeed * onset_times[k]), t_c / divisor, end_time, predict, locate);
        for (std::size_t i = 0; i < out.velocity.size(); ++i)
          worst_v = std::max(worst_v, norm(out.velocity[i] - references[k].velocity[i]) / kImpactSpeed);
        worst_t = std::max(worst_t, std::abs(first_rupture(out) - first_rupture(references[k])) / t_c);
      }
      MESSAGE("predict " << predict << " locate " << locate << ": macro step t_c/" << divisor << ": velocity error "
                         << worst_v << " of v_in, rupture-time error " << worst_t << " of t_c");
      err.velocity.push_back(worst_v);
      err.rupture.push_back(worst_t);
    }
    return err;
  };
  const Errors plain = errors(false, false);
  const Errors predicted = errors(true, false);
  const Errors located = errors(false, true);
  const Errors both = errors(true, true);
  // Second order: each halving of the macro step divides the error by 4 asymptotically. The
  // bound 3 leaves room for the higher-order terms and for the located onsets' O(h^2)
  // residual, whose constant changes with the phase theta from one step size to the next
  // (measured 3.2 and 3.2). A first-order error gives 2 or less: without the two corrections
  // the rupture-time error falls by 2.05, 1.85 and 1.64 (measured), and that is asserted too,
  // so that the test tells the two apart. Asserted on the rupture time (the paper's
  // observable) over t_c/25 -> t_c/50 -> t_c/100; the halving to t_c/200 below (measured
  // 2.9: at 9e-12 s the error is within reach of terms of higher order in the coupling of
  // the sub-steps to the macro step, docs/performance.md). The final velocities are printed.
  for (std::size_t k = 0; k < 2; ++k) {
    CAPTURE(k);
    CHECK(both.rupture[k] / both.rupture[k + 1] >= 3.0);
    CHECK(plain.rupture[k] / plain.rupture[k + 1] < 2.5);
  }
  // The halving to t_c/200 (measured 2.9) is asserted against first order only (bound 2.5,
  // the first-order runs give 2 or less): a predictor that takes the cohesive particles'
  // end-of-step velocity from the opening kick instead of from their sub-steps (their JKR
  // velocity change left out of the dashpot, a lag of one macro step) passes the first two
  // halvings (3.75, 4.27) and fails this one (0.99).
  CHECK(both.rupture[2] / both.rupture[3] >= 2.5);
  MESSAGE("rupture-time error ratios with both corrections: " << both.rupture[0] / both.rupture[1] << ", "
                                                              << both.rupture[1] / both.rupture[2] << ", "
                                                              << both.rupture[2] / both.rupture[3]);
}
