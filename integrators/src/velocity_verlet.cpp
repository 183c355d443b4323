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

// Time is t0 + n h: the start time and the step count (macro_steps) carry it on exactly.
void VelocityVerlet::save_state(StateRecord& r) const {
  Integrator::save_state(r);
  r.set("step", step_s_, "s");
  r.set("start_time", start_time_s_, "s");
}

void VelocityVerlet::load_state(const StateRecord& r) {
  Integrator::load_state(r);
  if (r.real("step") != step_s_) throw std::runtime_error("checkpoint: the time step differs from the scene's");
  start_time_s_ = r.real("start_time");
}

std::uint64_t Integrator::advance_to(System& system, double t_target, std::uint64_t max_steps) {
  std::uint64_t steps = 0;
  while (steps < max_steps && system.time() < t_target - 1e-6 * next_step_size()) {
    step(system);
    ++steps;
  }
  return steps;
}

double VelocityVerlet::step(System& system) { return advance_to(system, INFINITY, 1) ? step_s_ : 0.0; }

std::uint64_t VelocityVerlet::advance_to(System& system, double t_target, std::uint64_t max_steps) {
  const double h = step_s_;
  std::uint64_t steps = 0;
  double opening_kick = 0.5 * h;  // the first step of the block opens with a half kick
  while (steps < max_steps && system.time() < t_target - 1e-6 * h) {
    system.finish_drift(system.kick_drift(opening_kick, h));
    ++stats_.macro_steps;
    system.set_time(start_time_s_ + static_cast<double>(stats_.macro_steps) * h);
    system.compute_forces();
    stats_.particle_steps += system.particles().size();
    ++stats_.force_evaluations;
    ++steps;
    opening_kick = h;  // the next step's half kick merges with this one's closing half kick
  }
  if (steps > 0) system.kick(0.5 * h);  // the block's closing half kick
  return steps;
}

}  // namespace dem
