#include "dem/integrators/velocity_verlet.hpp"

#include <cmath>
#include <stdexcept>

namespace dem {

void Integrator::save_state(StateRecord& r) const {
  r.set("kind", kind());
  r.set("macro_steps", stats_.macro_steps);
  r.set("particle_steps", stats_.particle_steps);
  r.set("force_evaluations", stats_.force_evaluations);
}

void Integrator::load_state(const StateRecord& r) {
  const std::string& saved = r.get<std::string>("kind");
  if (saved != kind())
    throw std::runtime_error("checkpoint: integrator kind '" + saved + "', the scene's is '" + kind() + "'");
  stats_.macro_steps = r.count("macro_steps");
  stats_.particle_steps = r.count("particle_steps");
  stats_.force_evaluations = r.count("force_evaluations");
}

// The grid t0 + n h: the start time and the grid steps taken carry it on exactly (a run
// resumed at a sample off the grid finds its way back by comparing its time with it).
void VelocityVerlet::save_state(StateRecord& r) const {
  Integrator::save_state(r);
  r.set("step", step_s_, "s");
  r.set("start_time", start_time_s_, "s");
  r.set("steps_since_start", steps_since_start_);
}

void VelocityVerlet::load_state(const StateRecord& r) {
  Integrator::load_state(r);
  if (r.real("step") != step_s_) throw std::runtime_error("checkpoint: the time step differs from the scene's");
  start_time_s_ = r.real("start_time");
  // A checkpoint of a dem that did not land on targets: every step was a grid step.
  steps_since_start_ = r.has("steps_since_start") ? r.count("steps_since_start") : stats_.macro_steps;
}

double VelocityVerlet::step(System& system) { return advance_to(system, INFINITY, 1) ? step_s_ : 0.0; }

std::uint64_t VelocityVerlet::advance_to(System& system, double t_target, std::uint64_t max_steps) {
  const double h = step_s_;
  const double absorption = kLandingAbsorption * h;
  const double landing_from = t_target - absorption;  // a step whose grid end reaches this lands
  std::uint64_t steps = 0;
  double closing_kick = 0.0;  // the previous step's closing half kick, merged into the next opening one
  // Only the first step of a call can start off the grid: a landing ends the call.
  bool on_grid = system.time() == start_time_s_ + static_cast<double>(steps_since_start_) * h;
  while (steps < max_steps && system.time() < t_target) {
    const double grid_next = start_time_s_ + static_cast<double>(steps_since_start_ + 1) * h;
    const bool lands = grid_next >= landing_from;  // the one test per step for the target
    const double t_end = lands ? t_target : grid_next;
    const double step = lands || !on_grid ? t_end - system.time() : h;
    system.finish_drift(system.kick_drift(closing_kick + 0.5 * step, step));
    ++stats_.macro_steps;
    // A grid point reached, or passed within the absorption by a landing: the next step
    // goes to the following one (no step of round-off length).
    if (!lands || grid_next < t_target + absorption) ++steps_since_start_;
    system.set_time(t_end);
    system.compute_forces();
    stats_.particle_steps += system.particles().size();
    ++stats_.force_evaluations;
    ++steps;
    closing_kick = 0.5 * step;
    on_grid = true;  // after a step to a grid point (a landing ends the loop)
  }
  if (steps > 0) system.kick(closing_kick);  // the block's closing half kick
  return steps;
}

}  // namespace dem
