#pragma once
// The time-integrator interface. Every integrator (fixed velocity Verlet now; adaptive
// multirate and hybrid event-driven later) advances a System by one macro step at a time
// and reports bond events through the System's bond network, so the run driver, the
// observables and the output are the same for all of them. Integrators differ only at
// construction (make_integrator).
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "dem/scene/scene.hpp"
#include "dem/state_record.hpp"
#include "dem/system.hpp"

namespace dem {

// A remainder up to this fraction of the (base) step between a target of advance_to and a
// step's end is absorbed into that step: round-off, not a step worth taking.
inline constexpr double kLandingAbsorption = 1e-6;

struct IntegratorStats {
  std::uint64_t macro_steps = 0;
  std::uint64_t particle_steps = 0;  // particles advanced, summed over steps (the cost unit)
  std::uint64_t force_evaluations = 0;
};

class Integrator {
 public:
  virtual ~Integrator() = default;
  virtual std::string kind() const = 0;
  // Advance the system by one macro step; returns the step taken (s). The system's
  // forces are consistent with its state on entry and on return.
  virtual double step(System& system) = 0;
  // Advance until the system's time is t_target, doing at most max_steps; returns the steps
  // taken (0 when the time is already at or past t_target). The step t_target falls in is
  // cut to end on it, and the system's time is then set to t_target itself (not t + h with
  // its rounding): samples and end times land on their grid bit for bit. The steps keep
  // their own grid: the rest of the cut step is the next call's first step. A remainder
  // of at most kLandingAbsorption (base) step is absorbed into the neighbouring step rather
  // than taken as a step of round-off length. Integrators may do this faster than repeated
  // step() calls (velocity Verlet merges the half kicks of consecutive steps).
  virtual std::uint64_t advance_to(System& system, double t_target, std::uint64_t max_steps) = 0;
  // The step size the integrator steps with now (s): the fixed step, or the macro step
  // chosen from the current state. Not the rest of a step a sample cut short (a one-off
  // that completes the step grid, docs/physics.md), which may come first.
  virtual double next_step_size() const = 0;
  const IntegratorStats& stats() const { return stats_; }
  // Integrator-specific figures for the run's report and the output file, as (name, value);
  // names are attribute names under /integrator_stats (e.g. "substeps").
  virtual std::vector<std::pair<std::string, double>> report() const {
    return {{"macro_steps", static_cast<double>(stats_.macro_steps)},
            {"particle_steps", static_cast<double>(stats_.particle_steps)}};
  }

  // Checkpoints. save_state records what the integrator carries into the future (its kind,
  // counters, carried step sizes and flags); it is called at a block boundary, after
  // advance_to returned, where every integrator has applied its closing half kick.
  // load_state restores it into an integrator that make_integrator built for the same scene
  // (after the System's state was restored); throws std::runtime_error for a record of
  // another kind or step. Every integrator extends both and calls its base class.
  virtual void save_state(StateRecord& record) const;
  virtual void load_state(const StateRecord& record);

 protected:
  IntegratorStats stats_;
};

// The integrator the scene asks for. Throws SceneError (key integrator.dt) when the
// requested step is above the stability limit of the stiffest linear contact.
// The adaptive integrators may recompute the system's forces (they keep only the slow ones).
std::unique_ptr<Integrator> make_integrator(const Scene& scene, System& system);

}  // namespace dem
