#pragma once
// The located onsets (and ends) of damped linear contacts inside a macro step, for the
// multirate scheme (docs/performance.md, "Multirate: located contact onsets").
//
// The linear spring-dashpot force k delta - gamma v_n (linear_spring_dashpot.hpp) jumps by
// gamma v_n where a contact begins (delta = 0 with a closing speed) and where it ends (the
// dashpot is not clipped). Velocity Verlet integrates the force over a step by the
// trapezoid rule, (h/2)(F(t) + F(t + h)): across a jump at t + theta h it is off by
// (1/2 - theta) h times the jump, a velocity error of first order in h at every touch and
// every separation, which makes the whole scheme first order (the spring part is
// continuous there: its trapezoid error is O(h^2) per event, second order overall).
//
// Cutting the macro step at every onset would multiply the force evaluations by the onsets
// per step of a dense bed (24 per step on the paper's bed at t_c/50); the jump is the only
// non-smooth part, and its exact integral over the part of the step where the pair is in
// contact is known once the onset is located. So each pair with a cohesive particle (the
// interaction of the slow group with the fast one) whose gap changed sign over the step
// gets the missing impulse
//   touch at theta:       (1/2 - theta) h F_d,     separation at theta:  (theta - 1/2) h F_d
// with F_d = -gamma v_n n the dashpot force at the step's end (on i; the opposite on j), theta
// the root of the gap interpolated linearly between the step's ends. Errors: theta is off by
// O(h) of its own size (the gap is quadratic in time), F_d by O(h) (the velocity at the end,
// not at the event): both O(h^2) in the impulse, once per event, so second order overall.
// The same for the bottom wall when its linear law is damped (the paper's wall is not).
// Only the pairs with a cohesive particle: a pass over every linear pair costs more than the
// force evaluation itself (the pair loop without the force), and on the paper's bed the jumps
// of all pairs together move the first rupture by 2e-12 s at t_c/50, under 1% of the
// macro step's error there (docs/performance.md, "Multirate: located contact onsets");
// the bed-bed jumps stay first order with that small constant.
#include <cstdint>
#include <vector>

#include "dem/system.hpp"

namespace dem {

class DashpotOnsets {
 public:
  // Reads the linear laws (stiffness, restitution) of every material pair and of the wall.
  explicit DashpotOnsets(const System& system);

  // Whether any linear law of the scene is damped (else there is nothing to correct).
  bool any_damped() const { return any_damped_; }

  // Call at the start of a step (before the drift): records the start positions the step's
  // events are located from, those of the cohesive particles and of the particles in the
  // pairs it locates (all positions if the wall is damped).
  void begin_step(const System& system);
  // Call after the step (positions at its end, velocities the best estimate of those at its
  // end): adds the located impulses of the pairs and wall contacts that began or ended
  // inside the step to `velocity` (the system's velocities at the step's end, before its
  // closing kick, those the bed particles drifted with). `t0` is the step's start time.
  // Returns the number of events located.
  std::uint64_t correct(const System& system, double t0, double h, const std::vector<Vec3>& end_velocity,
                        std::vector<Vec3>& velocity);
  // The working data keyed by particle index follows a permutation of the particles (a
  // reordering rebuild inside the step, between begin_step and correct).
  void permute(const ParticleOrder& order);

 private:
  // The pairs with a cohesive particle, picked again when the lists changed.
  void refresh_pick(const System& system);
  struct LinearLaw {
    double stiffness = 0.0;    // N/m (0: not a linear law)
    double restitution = 1.0;  // gamma from it and the pair's reduced mass
  };
  std::size_t materials_ = 0;
  std::vector<LinearLaw> pair_law_;  // materials_ x materials_
  std::vector<LinearLaw> wall_law_;  // per material
  bool any_damped_ = false;
  bool any_damped_wall_ = false;
  std::vector<std::uint8_t> cohesive_;  // working data: 1 for a cohesive particle
  std::vector<std::uint32_t> flagged_;  // the particles cohesive_ flags
  struct PickedPair {
    std::uint32_t i, j;
    unsigned image;
  };
  std::vector<PickedPair> picked_;  // the linear pairs with a cohesive particle, from the lists
  std::uint64_t picked_at_build_ = ~std::uint64_t{0};  // the neighbour build they were picked at
  std::size_t picked_from_listed_ = 0;  // and the lists' total length then
  // The step's start positions, by particle index, of the particles has_start_ flags (those
  // it lists): a rebuild inside the step may pick a pair whose bed particle has none; it
  // drifted, x(t0) = x(t0 + h) - h v (up to round-off).
  std::vector<Vec3> start_position_;
  std::vector<std::uint8_t> has_start_;
  std::vector<std::uint32_t> started_;
};

}  // namespace dem
