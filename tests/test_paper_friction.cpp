// The paper's scene with friction and rolling resistance (issue 10, point 6): phi = 17,
// Coulomb friction mu = 0.3 and rolling friction mu_r = 0.01 on every contact (bed, agglomerate
// and wall), run with the three integrators, and the breakage analysis on the runs (no claim
// about the numbers). Until the scene file has keys for the tangential and rolling laws, the
// laws are set in code on the loaded data/scenes/paper.toml.
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <span>
#include <string>
#include <vector>

#include "dem/analysis/breakage_rate.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/run_loop.hpp"
#include "dem/numerical_error.hpp"
#include "dem/observables.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"

using namespace dem;

namespace {

#ifdef DEM_TEST_SHORT
constexpr double kPeriods = 0.003;  // under the sanitizers: the first shock's ruptures (from 9e-6 s; 1.9e-5 s with friction)
#else
constexpr double kPeriods = 0.01;
#endif
constexpr double kSampleInterval_s = 1e-5;  // 0.001 periods: 11 samples over 0.01 periods

Scene paper_scene() {
  return load_scene_file(std::string(DEM_SOURCE_DIR) + "/data/scenes/paper.toml",
                         {"run.periods=" + std::to_string(kPeriods)});
}

// Friction as LAMMPS users set it for pair granular with a linear (Hooke) normal law:
// tangential k_t = 2/7 k_n, the ratio at which the tangential oscillation of a sphere contact
// (effective mass 2/7 m* with rotation) has the normal one's period, so the step t_c/50 stays
// as accurate for it; rolling k_r = k_n: the rolling spring's torque R*^2 k_r on the relative
// rotation acts on an inertia of order (2/5) m R^2, a frequency of the order of the normal
// one's (so it does not limit the step), and the slider limit mu_r F_n R* is reached after a
// rolling displacement of mu_r F_n / k_r = 1e-2 of the normal overlap: the resisting torque is
// almost at once the constant-torque model the rolling coefficient stands for.
// No dashpots on either (damping 0): the normal law's restitution alone dissipates.
void add_friction(Scene& scene) {
  const double k_n = scene.linear.stiffness_n_per_m;
  scene.tangential = {"linear_coulomb", {{"friction", 0.3}, {"stiffness", 2.0 / 7.0 * k_n}, {"damping", 0.0}}};
  scene.rolling = {"sds", {{"stiffness", k_n}, {"damping", 0.0}, {"friction", 0.01}}};
}

// What the breakage study keeps of a run: every sample and the event log.
class Recorder final : public RunObserver {
 public:
  void on_sample(const System& system, std::span<const graph::BondEvent> new_events) override {
    samples.push_back(measure(system));
    events.insert(events.end(), new_events.begin(), new_events.end());
  }
  std::vector<Sample> samples;
  std::vector<graph::BondEvent> events;
};

struct RunResult {
  std::string integrator;
  std::vector<Sample> samples;
  std::size_t formed_at_start = 0, formed = 0, ruptured = 0;
  double first_rupture_s = INFINITY;
  double bonds_at_end = 0.0;
  double wall_s = 0.0;
  double cpu_s = 0.0;  // processor time of this (single-threaded) process: less disturbed by other load
  std::uint64_t steps = 0;
  double seconds_per_step() const { return cpu_s / static_cast<double>(steps); }
};

RunResult run(Scene scene, IntegratorKind kind) {
  scene.integrator = kind;
  System system(scene);
  const auto integrator = make_integrator(scene, system);
  Recorder recorder;
  RunLoop loop(system, *integrator, kSampleInterval_s, scene.end_time_s);
  loop.add_observer(recorder);
  const auto start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  loop.run_to_end();
  RunResult r;
  r.cpu_s = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.integrator = integrator->kind();
  r.steps = integrator->stats().macro_steps;
  r.samples = recorder.samples;
  for (const graph::BondEvent& e : recorder.events) {
    if (e.kind == graph::BondEventKind::formed) {
      ++r.formed;
      r.formed_at_start += e.time_s == 0.0;
    } else {
      ++r.ruptured;
      r.first_rupture_s = std::min(r.first_rupture_s, e.time_s);
    }
  }
  r.bonds_at_end = recorder.samples.back().bond_count;
  return r;
}

// The breakage analysis of `dem study breakage` on one run: ln(N/N0) of the largest bonded
// cluster against t* (dem/analysis/breakage_rate.hpp), fitted from t* = 0 (the study fits
// from 0.02, beyond these short runs).
analysis::BreakageFit breakage_fit(const RunResult& r) {
  std::vector<double> t_star, fraction;
  for (const Sample& s : r.samples) {
    t_star.push_back(s.t_star);
    fraction.push_back(s.cluster_fraction_bonds);
  }
  analysis::BreakageFitOptions options;
  options.fit_from_t_star = 0.0;
  return analysis::fit_breakage_rate(t_star, fraction, options);
}

}  // namespace

TEST_CASE("the frictionless paper scene allocates no rotation arrays") {
  const Scene scene = paper_scene();
  REQUIRE(scene.tangential.is_none());
  REQUIRE(scene.rolling.is_none());
  System system(scene);
  CHECK_FALSE(system.rotates());
  CHECK(system.particles().angular_velocity.empty());
  CHECK(system.particles().torque.empty());
  CHECK(system.particles().inverse_moment_of_inertia.empty());
  for (const auto& term : system.pair_terms()) CHECK_FALSE(term->needs_rotation());
  REQUIRE(system.bottom_wall() != nullptr);
  CHECK_FALSE(system.bottom_wall()->needs_rotation());

  Scene with_friction = scene;
  add_friction(with_friction);
  System rotating(with_friction);
  CHECK(rotating.rotates());
  CHECK(rotating.particles().angular_velocity.size() == rotating.particles().size());
  for (const auto& term : rotating.pair_terms()) CHECK(term->needs_rotation());
  CHECK(rotating.bottom_wall()->needs_rotation());
}

TEST_CASE("the paper's scene with friction 0.3 and rolling friction 0.01 runs with all three integrators") {
  const Scene frictionless = paper_scene();
  Scene friction = frictionless;
  add_friction(friction);

  std::vector<RunResult> runs, reference;
  for (const IntegratorKind kind : {IntegratorKind::fixed, IntegratorKind::multirate, IntegratorKind::hybrid}) {
    for (const bool with_friction : {true, false}) {
      RunResult r;
      try {
        r = run(with_friction ? friction : frictionless, kind);
      } catch (const NumericalError& e) {
        FAIL_CHECK("integrator " << static_cast<int>(kind) << (with_friction ? " with" : " without")
                                 << " friction: NumericalError: " << e.what());
        continue;
      }
      const analysis::BreakageFit fit = breakage_fit(r);
      MESSAGE(r.integrator << (with_friction ? ", friction:     " : ", frictionless: ") << r.steps << " steps, "
                           << r.formed << " formations (" << r.formed_at_start << " at t = 0), " << r.ruptured
                           << " ruptures (first at " << r.first_rupture_s << " s), " << r.bonds_at_end
                           << " bonds at t* = " << kPeriods << ", largest cluster " << r.samples.back().cluster_fraction_bonds
                           << " N0, dissipated " << r.samples.back().dissipated_energy_j << " J, "
                           << r.seconds_per_step() * 1e3 << " ms CPU per step (" << r.wall_s << " s wall); breakage fit: "
                           << (fit.valid ? "k_d = " + std::to_string(fit.k_d) : "none (" + fit.reason + ")"));
      (with_friction ? runs : reference).push_back(r);
    }
  }
  REQUIRE(runs.size() == 3);
  REQUIRE(reference.size() == 3);
  for (const RunResult& r : runs) {
    CAPTURE(r.integrator);
    // The bonds of the lattice's agglomerate are formed at t = 0, and the first shock breaks some.
    CHECK(r.formed_at_start > 0);
    CHECK(r.ruptured > 0);
    // Energy bookkeeping: what the wall put in minus what the particles hold (kinetic,
    // rotational, gravitational, normal springs) is what the dashpots, the JKR damping and
    // hysteresis and the friction sliders took, plus what the tangential and rolling springs
    // hold (not in System::mechanical_energy): never negative. At t = 0 it is 0 exactly; the
    // round-off of the energy sums (4096 terms of up to 1e-10 J) is below 1e-20 J.
    for (const Sample& s : r.samples) {
      CAPTURE(s.t_s);
      CHECK(s.dissipated_energy_j >= -1e-20);
    }
  }
  // The three integrators step differently (multirate sub-steps the JKR pairs, hybrid
  // advances free particles by events): the runs are not bit-identical, and a bond near its
  // rupture point goes either way. What they must agree on is the count: within 10% of the
  // bonds at t = 0 (6 of the lattice agglomerate's 60), the spread that a bond decided by a
  // difference of one step's truncation error in the shock allows. The frictionless runs are
  // printed beside them for comparison.
  const double tolerance = 0.1 * static_cast<double>(runs[0].formed_at_start);
  for (const RunResult& r : runs) {
    CAPTURE(r.integrator);
    CHECK(std::abs(r.bonds_at_end - runs[0].bonds_at_end) <= tolerance);
  }
  // Cost: friction and rolling resistance against the frictionless scene, CPU time per step.
  for (std::size_t k = 0; k < runs.size(); ++k)
    MESSAGE(runs[k].integrator << ": the friction run takes " << runs[k].seconds_per_step() / reference[k].seconds_per_step()
                               << " times the frictionless run's CPU time per step (" << runs[k].seconds_per_step() * 1e3
                               << " ms against " << reference[k].seconds_per_step() * 1e3 << " ms)");
}
