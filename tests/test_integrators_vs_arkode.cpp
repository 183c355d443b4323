// Every integrator against the ARKODE reference (tools/reference_problems.hpp: ERKStep of
// order 8 at rtol 1e-10, every contact event a root refined to adjacent doubles).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/system.hpp"
#include "reference_problems.hpp"

using namespace dem;
using namespace dem::problems;

namespace {

double rebound(const Outcome& o) { return o.velocity[1].x - o.velocity[0].x; }

const graph::BondEvent* first_event(const Outcome& o, graph::BondEventKind kind) {
  for (const auto& e : o.bond_events)
    if (e.kind == kind) return &e;
  return nullptr;
}

Scene with_integrator(Scene s, IntegratorKind kind, double tolerance = 1e-6) {
  s.integrator = kind;
  if (kind != IntegratorKind::fixed) s.tolerance = tolerance;
  return s;
}

struct HeadOnErrors {
  double worst_rebound = 0.0;    // |v_out - v_ref| / |v_ref| over the separating speeds
  double worst_duration = 0.0;   // |(t_rupture - t_touch) - reference| / reference
  double worst_touch_s = 0.0;    // |t_touch - reference|
  double worst_rupture_s = 0.0;  // |t_rupture - reference|
  int stick_mismatches = 0;
  int separating = 0;
};

HeadOnErrors head_on_errors(IntegratorKind kind, double tolerance) {
  HeadOnErrors err;
  for (const double v : head_on_speeds()) {
    const Scene scene = head_on_jkr(v, JkrDamping::none);
    const Outcome ref = run_reference(scene, scene.end_time_s);
    const Outcome out = run_engine(with_integrator(scene, kind, tolerance), scene.end_time_s);
    const auto* ref_touch = first_event(ref, graph::BondEventKind::formed);
    const auto* touch = first_event(out, graph::BondEventKind::formed);
    REQUIRE(ref_touch != nullptr);
    REQUIRE(touch != nullptr);
    err.worst_touch_s = std::max(err.worst_touch_s, std::abs(touch->time_s - ref_touch->time_s));
    const auto* ref_rupture = first_event(ref, graph::BondEventKind::ruptured);
    const auto* rupture = first_event(out, graph::BondEventKind::ruptured);
    if ((ref_rupture == nullptr) != (rupture == nullptr)) {
      ++err.stick_mismatches;
      continue;
    }
    if (ref_rupture == nullptr) continue;  // both stick
    ++err.separating;
    err.worst_rebound = std::max(err.worst_rebound, std::abs(rebound(out) - rebound(ref)) / std::abs(rebound(ref)));
    const double ref_duration = ref_rupture->time_s - ref_touch->time_s;
    err.worst_duration = std::max(err.worst_duration,
                                  std::abs((rupture->time_s - touch->time_s) - ref_duration) / ref_duration);
    err.worst_rupture_s = std::max(err.worst_rupture_s, std::abs(rupture->time_s - ref_rupture->time_s));
  }
  return err;
}

}  // namespace

TEST_CASE("head-on JKR collisions at 20 speeds from 0.5x to 1000x the sticking velocity") {
  // The reference sticks at the two lowest speeds and separates at the other 18.
  const HeadOnErrors fixed = head_on_errors(IntegratorKind::fixed, 0.0);
  MESSAGE("fixed t_c/50: rebound error " << fixed.worst_rebound << ", contact duration " << fixed.worst_duration
                                         << ", touch " << fixed.worst_touch_s << " s, rupture "
                                         << fixed.worst_rupture_s << " s, stick mismatches " << fixed.stick_mismatches);
  // The fixed step's errors are reported, not bounded by the 1e-3 of the adaptive ones:
  // they are what the multirate scheme exists to remove (9e-2 in the rebound velocity).
  CHECK(fixed.stick_mismatches == 0);
  for (const auto kind : {IntegratorKind::multirate, IntegratorKind::hybrid}) {
    CAPTURE(static_cast<int>(kind));
    const HeadOnErrors e = head_on_errors(kind, 1e-6);  // the default tolerance
    MESSAGE(std::string(kind == IntegratorKind::multirate ? "multirate" : "hybrid")
            << " tol 1e-6: rebound error " << e.worst_rebound << ", contact duration " << e.worst_duration
            << ", touch " << e.worst_touch_s << " s, rupture " << e.worst_rupture_s << " s");
    CHECK(e.stick_mismatches == 0);
    CHECK(e.separating == 18);
    CHECK(e.worst_rebound < 1e-3);   // the bound, at every speed (measured 2.6e-4)
    CHECK(e.worst_duration < 1e-3);  // contact duration to the same relative bound
  }
}

TEST_CASE("event location: touch and rupture times against the ARKODE roots") {
  SUBCASE("touch after free flight and the rupture of the prescribed dimer, default tolerance") {
    // Before the touch the pair is in free flight and the pulled dimer's motion is
    // prescribed: the trajectory is exact, so what is measured is the root finding itself.
    // Bound 1e-15 s (the issue asks for 1e-12 s): a few units of round-off of the 1e-6..1e-2 s
    // event times (measured: below 6e-16 s).
    for (const auto kind : {IntegratorKind::multirate, IntegratorKind::hybrid}) {
      const HeadOnErrors e = head_on_errors(kind, 1e-6);
      CHECK(e.worst_touch_s < 1e-15);
      const Scene dimer = pulled_dimer(1e-3);
      const Outcome ref = run_reference(dimer, dimer.end_time_s);
      const Outcome out = run_engine(with_integrator(dimer, kind), dimer.end_time_s);
      const auto* r_ref = first_event(ref, graph::BondEventKind::ruptured);
      const auto* r = first_event(out, graph::BondEventKind::ruptured);
      REQUIRE(r_ref != nullptr);
      REQUIRE(r != nullptr);
      CHECK(std::abs(r->time_s - r_ref->time_s) < 1e-15);
      // Peak tensile force: the force at the located rupture is -F_c (force-minimum rupture)
      // to 1e-6 (the rupture overlap is hit to ~1e-20 m; the force is flat there).
      const PairModel model = pair_model(dimer, 0, 0);
      const HertzJkr law(*model.jkr);
      CHECK(std::abs(law.elastic_force(r->overlap_m) / law.pull_off_force() + 1.0) < 1e-6);
    }
    // The fixed step detects the rupture only at the step after it: late by up to a step.
    const Scene dimer = pulled_dimer(1e-3);
    const Outcome ref = run_reference(dimer, dimer.end_time_s);
    const Outcome fixed = run_engine(dimer, dimer.end_time_s);
    const double late = first_event(fixed, graph::BondEventKind::ruptured)->time_s -
                        first_event(ref, graph::BondEventKind::ruptured)->time_s;
    const double step = System(dimer).default_time_step();  // JKR-only scene: the JKR time scale / 50
    MESSAGE("fixed (dt = " << step << " s): dimer rupture late by " << late << " s");
    CHECK(late >= 0.0);
    CHECK(late <= step * (1.0 + 1e-9));  // at most one step
  }
  SUBCASE("rupture after a dynamic bonded phase, at tolerance 1e-11") {
    // Here the rupture time also carries the trajectory's integration error over the bonded
    // phase (at the default tolerance 1e-6: up to 5e-10 s at the slowest separating speed).
    // At tolerance 1e-11 every rupture lies within 1e-12 s of the ARKODE root (measured 2.7e-13 s).
    const HeadOnErrors e = head_on_errors(IntegratorKind::multirate, 1e-11);
    MESSAGE("multirate tol 1e-11: rupture " << e.worst_rupture_s << " s, touch " << e.worst_touch_s << " s");
    CHECK(e.separating == 18);
    CHECK(e.worst_rupture_s < 1e-12);
    CHECK(e.worst_touch_s < 1e-15);
  }
}

TEST_CASE("a five-particle JKR chain dropped onto the vibrating wall") {
  const Scene chain = chain_on_wall();
  const Outcome ref = run_reference(chain, kChainEndTime);
  double scale = 0.0;
  for (const Vec3& v : ref.velocity) scale = std::max(scale, norm(v));
  for (const auto kind : {IntegratorKind::fixed, IntegratorKind::multirate, IntegratorKind::hybrid}) {
    CAPTURE(static_cast<int>(kind));
    const Outcome out = run_engine(with_integrator(chain, kind), kChainEndTime);
    double worst = 0.0;
    for (std::size_t i = 0; i < out.velocity.size(); ++i)
      worst = std::max(worst, norm(out.velocity[i] - ref.velocity[i]) / scale);
    // Same bond events as the reference: compared per pair and kind in time order (events at
    // the same instant, such as the formations at t = 0, may come in any order).
    auto sorted = [](std::vector<graph::BondEvent> events) {
      std::sort(events.begin(), events.end(), [](const auto& a, const auto& b) {
        return std::tie(a.i, a.j, a.kind, a.time_s) < std::tie(b.i, b.j, b.kind, b.time_s);
      });
      return events;
    };
    const auto mine = sorted(out.bond_events);
    const auto theirs = sorted(ref.bond_events);
    REQUIRE(mine.size() == theirs.size());
    double worst_time = 0.0;
    for (std::size_t k = 0; k < theirs.size(); ++k) {
      CHECK(mine[k].kind == theirs[k].kind);
      CHECK(mine[k].i == theirs[k].i);
      CHECK(mine[k].j == theirs[k].j);
      worst_time = std::max(worst_time, std::abs(mine[k].time_s - theirs[k].time_s));
    }
    MESSAGE("chain, kind " << static_cast<int>(kind) << ": final velocity error " << worst << " of max |v|, "
                           << ref.bond_events.size() << " bond events, worst event time error " << worst_time << " s");
    // Bounds: the wall contacts are slow forces at the macro step t_c/50 in every integrator
    // (second order, measured 1.3e-4 adaptive and 1.4e-3 fixed), so 5e-3 of max |v| with margin;
    // event times within one macro step.
    CHECK(worst < 5e-3);
    CHECK(worst_time < 3.2e-8);
  }
}
