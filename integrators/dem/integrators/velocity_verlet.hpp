#pragma once
// Fixed-step velocity Verlet (kick-drift-kick), second order and symplectic for
// position-only forces:
//   v(t+h/2) = v(t) + (h/2) a(t);  x(t+h) = x(t) + h v(t+h/2);  a(t+h) = F(x(t+h), v(t+h/2)) / m;
//   v(t+h)   = v(t+h/2) + (h/2) a(t+h).
// Velocity-dependent forces (dashpots) see the half-step velocity, as in LAMMPS.
// A step of another length h' is the same scheme with h' (the merged kicks below take the
// mean of the two steps they join): advance_to shortens the step that reaches its target
// (a sample time, the end) to end exactly there. Time is t_a + n h, counted in whole steps
// from the last time landed on (t_a: the start, or the last target reached), so that it
// does not drift. Over several steps (advance_to) the closing half kick of one step and the
// opening half kick of the next are applied as one kick of (h_1 + h_2)/2: the same
// trajectory (up to round-off) with one pass less over the particles.
#include "dem/integrators/integrator.hpp"

namespace dem {

class VelocityVerlet final : public Integrator {
 public:
  explicit VelocityVerlet(double step_s, double start_time_s = 0.0) : step_s_(step_s), start_time_s_(start_time_s) {}
  std::string kind() const override { return "fixed"; }
  double step(System& system) override;
  std::uint64_t advance_to(System& system, double t_target, std::uint64_t max_steps) override;
  double next_step_size() const override { return step_s_; }
  void save_state(StateRecord& record) const override;
  void load_state(const StateRecord& record) override;

 private:
  double step_s_;
  double start_time_s_;                   // t_a: the last time landed on (or the start)
  std::uint64_t steps_since_start_ = 0;   // n: whole steps since t_a
};

}  // namespace dem
