#pragma once
// Fixed-step velocity Verlet (kick-drift-kick), second order and symplectic for
// position-only forces:
//   v(t+h/2) = v(t) + (h/2) a(t);  x(t+h) = x(t) + h v(t+h/2);  a(t+h) = F(x(t+h), v(t+h/2)) / m;
//   v(t+h)   = v(t+h/2) + (h/2) a(t+h).
// Velocity-dependent forces (dashpots) see the half-step velocity, as in LAMMPS.
// Steps run on the grid t0 + n h (counted in whole steps, so that time does not drift).
// A target of advance_to (a sample time, the end) inside a grid step splits that step in
// two: one step to the target, which ends the call with the time set to the target itself,
// and the rest of it, from the target to the grid point, at the start of the next call. A
// step of another length is the same scheme with that length; keeping the grid (rather
// than restarting whole steps from the target) matters for contacts: the force jumps where
// a contact starts and ends, the fixed step's error there depends at first order on where
// the step grid falls, and the two ends' errors largely cancel only when one grid runs
// through the contact (docs/physics.md, "Sample times and the end"). Over several steps
// the closing half kick of one step and the opening half kick of the next are applied as
// one kick of (h_1 + h_2)/2: the same trajectory (up to round-off) with one pass less over
// the particles.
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
  double start_time_s_;                   // t0
  std::uint64_t steps_since_start_ = 0;   // n: the last grid point reached is t0 + n h
};

}  // namespace dem
