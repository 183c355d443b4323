#pragma once
// The fast part of the multirate scheme: the cohesive (JKR) pairs integrated alone over
// one macro interval [t0, t0 + H], in adaptive velocity-Verlet sub-steps, with touch and
// rupture located as events.
//
// Within a sub-step of length h from (x, v, a) the positions follow the polynomial
// x(s) = x + s v + (s^2/2) a, s in [0, h]: exactly the positions a Verlet step of length s
// reaches. An event (touch: overlap reaches -touch_tolerance; rupture: overlap falls below
// the rupture overlap) is a root of overlap(s) - overlap_event on that polynomial, located
// by bracketed root finding to a bracket of 1e-21 s (a few units of round-off of the
// sub-step) and the sub-step is cut there, since the force jumps at both events.
//
// Sub-step size (time-reversible in the sense of orbit_step_size.hpp): the macro interval, or
// what is left of it after an event, is divided into n EQUAL sub-steps, n = ceil(left / h_plan),
// so that between events the sub-stepping is a constant-step velocity Verlet: symplectic and
// symmetric. The planned sub-step h_plan is not chosen from the phase on the orbit but from
// its energy (orbit_step_size.hpp): the step meeting the tolerance at the orbit's worst point,
// invariant along an undamped orbit, so an undamped bonded pair runs at one constant sub-step
// and its energy error stays bounded (tests/test_reversible_substep.cpp). h_plan is predicted
// at the first interval and lowered at each new bond; it is raised to the prediction only when
// that exceeds it by more than 25% (a dead band, so that the energy's O(h^2) wobble cannot
// flip n) and no trial failed in the last few intervals (a damped orbit's energy falls).
// Each trial sub-step is still judged by the two criteria of the local controller, normalised
// so that <= 1 passes:
//   local error    (h^2/6) |a(t+h) - a(t)| <= tolerance * L   (Verlet's position error h^3 j/6,
//                                                              the jerk j from the two accelerations)
//   resolution     |overlap change| <= L / 4 over the sub-step (no event can hide inside one)
// with L = zero-load overlap - rupture overlap, the JKR range (3.47e-9 m for the paper); a
// failed trial (where the prediction is not a bound: several bonds per particle exchanging
// energy, damping) lowers h_plan by the StepSizeController and re-divides what is left.
#include <cstdint>
#include <utility>
#include <vector>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/integrators/step_size_controller.hpp"
#include "dem/system.hpp"

namespace dem {

struct JkrSubstepperSettings {
  double tolerance = 1e-6;     // local error target, relative to the JKR range
  double min_step_s = 1e-15;   // step floor: a sub-step that would have to be smaller stops the run
  double max_step_s = 1.0;
};

struct JkrSubstepperStats {
  std::uint64_t intervals = 0;           // macro intervals with at least one active JKR pair
  std::uint64_t substeps = 0;            // accepted sub-steps
  std::uint64_t rejected = 0;            // rejected trial sub-steps
  std::uint64_t events = 0;              // located touch and rupture events
  std::uint64_t particle_substeps = 0;   // particles advanced, summed over accepted sub-steps
};

class JkrSubstepper {
 public:
  explicit JkrSubstepper(JkrSubstepperSettings settings);

  // Advances the cohesive particles from their positions at t0 over [t0, t0 + H]: those in
  // an active JKR pair (bonded, or unbonded and able to touch within H) under the JKR forces
  // alone, the others by drifting. Records bond events in the system's bond network and
  // keeps the JKR terms' pair states consistent with it; an event at the interval's end is
  // dated t_end (the macro step's end time as the system will hold it: t0 + H up to rounding).
  void integrate(System& system, double t0_s, double interval_s, double t_end_s);

  const JkrSubstepperStats& stats() const { return stats_; }
  // The slot map keyed by particle index follows a permutation of the particles (its pairs
  // are collected anew at each interval).
  void permute(const ParticleOrder& order);
  // Checkpoints: the planned sub-step, its growth counter and the statistics (entries prefixed "jkr_").
  void save_state(StateRecord& record) const;
  void load_state(const StateRecord& record);
  const JkrSubstepperSettings& settings() const { return settings_; }

 private:
  struct ActivePair {
    std::uint32_t law;         // index of the pair's own normal law in laws_
    std::uint32_t slot_i;      // indices into the slot arrays
    std::uint32_t slot_j;
    HertzJkr::History* state;  // its entry in the term's bond_states() (which do not move within an interval)
    Vec3 image;                // periodic shift of j
  };
  enum class EventKind : unsigned char { none, touch, rupture };

  void collect_active_pairs(System& system, double interval_s);
  const HertzJkr& law(const ActivePair& p) const { return laws_[p.law]; }
  // Each active pair at the positions x: the unit vector j -> i and the overlap.
  void pair_geometry(const std::vector<Vec3>& x, std::vector<Vec3>& unit, std::vector<double>& overlap) const;
  // The JKR accelerations at the positions whose pair_geometry is (unit, overlap), at the
  // velocities v. parts_current: pair_parts_ already holds the law's parts at these positions
  // (the last evaluation was at the same positions, other velocities), so only the damping is new.
  void accelerations(const std::vector<Vec3>& unit, const std::vector<double>& overlap, const std::vector<Vec3>& v,
                     std::vector<Vec3>& a, bool parts_current);
  // This interval's pairs, slots and positions are the last interval's at its end, bit for bit.
  bool same_as_last_interval() const;
  EventKind event_between(const ActivePair& p, double overlap_before, double overlap_after) const;
  double locate_event(const ActivePair& p, EventKind kind, double h) const;

  JkrSubstepperSettings settings_;
  StepSizeController controller_;
  JkrSubstepperStats stats_;
  // At the present positions x_ (whose pair geometry is unit_now_, overlap_now_) and velocities v_.
  double predicted_step();

  double step_s_ = 0.0;  // the planned sub-step h_plan, carried across intervals (0: not yet known)
  std::uint64_t intervals_since_rejection_ = 0;  // h_plan is raised only after a few without a failed trial

  // Working data of one interval, by slot (one slot per moved particle).
  std::vector<std::uint32_t> moved_;        // particle index of each slot
  std::vector<std::int32_t> slot_of_;       // slot of each particle index, or -1
  std::vector<double> inverse_mass_;
  std::vector<Vec3> x_, v_, a_, x_trial_, v_half_, a_trial_;
  std::vector<Vec3> v_end_;  // the velocities predicted at the trial sub-step's end (the JKR dashpot's)
  std::vector<ActivePair> pairs_;
  std::vector<HertzJkr> laws_;  // the active pairs' laws: one per term of uniform sizes, else one per pair
  // By pair: the geometry at the present positions and at the trial sub-step's end.
  std::vector<Vec3> unit_now_, unit_trial_;
  std::vector<double> overlap_now_, overlap_trial_;
  // By pair: the bond's largest overlap grew in this interval, and the bond network is told
  // at the interval's end (nothing reads it within an interval; a rupture discards it).
  std::vector<unsigned char> overlap_grew_;
  std::vector<std::pair<std::size_t, double>> located_;  // (pair, event time in the step)
  std::vector<std::size_t> event_pairs_;
  std::vector<double> jerk_bound_;  // by slot: the orbit bound sum k_max v_max / m_i
  // accelerations()' stages, by pair: normal velocity, the cube root in the contact radius, the
  // law's parts (elastic force, damping coefficient) at the positions last evaluated.
  std::vector<double> pair_rate_, root_;
  std::vector<HertzJkr::BondedForceParts> pair_parts_;
  // The last interval's pairs, slots and final positions. Between intervals the slow kick
  // changes the velocities only, so when the pairs and positions are the same the law's
  // parts at the start are the last interval's final ones (the force and positions exact).
  std::vector<ActivePair> previous_pairs_;
  std::vector<std::uint32_t> previous_moved_;
  std::vector<Vec3> previous_x_;
  double jkr_range_m_ = 0.0;
};

}  // namespace dem
