#include "dem/integrators/velocity_verlet.hpp"

#include <cmath>

namespace dem {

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
