#pragma once
// A reference solution for small systems (tests only): the scene's equations of motion
// integrated by SUNDIALS ARKODE (ERKStep, an explicit adaptive Runge-Kutta pair of order 8
// by default, tolerances of ReferenceSettings), with every contact event located as a root.
//
// Model (the engine's, through pair_model() and bottom_wall_law()):
//   dx_i/dt = v_i,   dv_i/dt = F_i / m_i - g e_z   (0 for a prescribed particle),
//   F_i = sum_j F_ij n_ij + F_wall,i e_z, n_ij = (r_i - r_j)/|r_ij| (minimum image in x, y),
// with F_ij from the linear spring-dashpot while the pair is in contact, from
// HertzJkr::bonded_force while the pair is bonded, 0 otherwise; F_wall = k_w (R - (z - z_w(t)))
// while the particle touches the wall.
//
// Between events the discrete state (linear pairs and wall contacts in contact, JKR pairs
// bonded) is frozen, so the right-hand side is smooth and the integrator's error control
// is valid. The events are the roots of
//   linear pair      g = delta                        (both directions: touch, separation)
//   wall contact     g = R - (z - z_w(t))             (both directions)
//   unbonded JKR     g = delta + touch_tolerance      (increasing: a bond forms)
//   bonded JKR       g = delta - rupture_overlap      (decreasing: the bond ruptures)
// At t = 0 every pair and wall contact with g > 0 (g >= 0 for an unbonded JKR pair) starts
// in contact / bonded, with an event at t = 0 (as the engine does).
//
// Event accuracy. ARKODE brackets a root on its dense output (Hermite interpolant of
// degree 5) to 100 u (|t| + |h|) (u = 2.2e-16: 2e-20 s at t = 1e-6 s, but 2.2e-16 s at
// t = 1e-2 s). SUNDIALS 6.4 has no option to tighten that (no ERKStepSetRootTolerance),
// so each root is refined on the same dense output by the Illinois method until its
// bracket is two adjacent doubles. The dense output is read for every event before the
// discrete state changes (the interpolant evaluates the right-hand side inside the step).
// What is left is the error of the trajectory itself; measured at the defaults (tests):
//   touch after free flight, t ~ 1e-6 s           < 5e-19 s  (round-off of the positions)
//   wall touch after a free fall, t = 1e-2 s      3.5e-18 s  (2 ulp of t; ARKODE alone: 1e-16 s)
//   prescribed dimer rupture                      1.6e-18 s
//   separation after a 1.6e-6 s linear contact    4.5e-16 s  (integration error)
//   damped JKR rupture at 0.1 m/s                 2.5e-17 s  (against rtol 1e-13)
// The restart (ERKStepReInit) is at the root bracket's far side, where every root function
// has its new sign, so an event is never found twice at its own restart point; all roots
// ARKODE reports at one return are applied, and a consistency pass at the restart state
// catches any other root function on the wrong side (recorded at the restart time).

#include <cstdint>
#include <memory>
#include <vector>

#include "dem/graph/bond_event.hpp"
#include "dem/scene/scene.hpp"
#include "dem/vec3.hpp"

namespace dem {

struct ReferenceSettings {
  // Runge-Kutta pair: 8 = Fehlberg 13-stage 7(8) (ARKODE_FEHLBERG_13_7_8), 6 = Verner
  // 8-stage 6(5) (ARKODE_VERNER_8_5_6). ARKODE advances the higher order and estimates the
  // error with the lower, so the order-8 pair's actual error is far below the tolerance:
  // at rtol 1e-10 it keeps the JKR energy to 5e-11 over 10 oscillations in 716 steps,
  // where the order-6 pair drifts by 4e-6 in 3647 (measured; see the tests). Fehlberg's
  // estimate misses the error of a purely time-dependent force (the vibrating wall), which
  // is harmless here: the wall moves on 1e-2 s, the contacts on 1e-6 s.
  int order = 8;
  double relative_tolerance = 1e-10;
  // Absolute tolerances. The state holds the displacements from the initial positions, so
  // the relative tolerance applies to the scale of the motion, not to the 1e-3 m coordinates.
  double position_tolerance_m = 1e-20;
  double velocity_tolerance_m_per_s = 1e-16;
  std::uint64_t max_steps = 200'000'000;  // over the reference's whole life
};

enum class ContactEventKind : std::uint8_t {
  touch,            // linear pair: overlap becomes > 0
  separation,       // linear pair: overlap back to 0
  wall_touch,       // particle and bottom wall
  wall_separation,
  bond_formed,      // JKR pair touches (overlap >= -touch_tolerance)
  bond_ruptured,    // JKR pair: overlap below rupture_overlap
};

struct ContactEvent {
  double time_s = 0.0;
  graph::ParticleId i = 0;  // i < j for a pair
  graph::ParticleId j = 0;  // kWall for a wall event
  ContactEventKind kind = ContactEventKind::touch;
  double overlap_m = 0.0;                // delta (pairs) or R - (z - z_w) (wall) at the event
  double normal_velocity_m_per_s = 0.0;  // (v_i - v_j).n_ij, or v_z - dz_w/dt; > 0 separating
};

inline constexpr graph::ParticleId kWall = 0xFFFFFFFFu;  // j of a wall event

class ArkodeReference {
 public:
  static constexpr std::size_t kMaxParticles = 64;

  // Throws std::invalid_argument for a scene it does not support: no particles, more than
  // kMaxParticles, a top wall, or a box shorter than two contact distances (minimum image).
  explicit ArkodeReference(const Scene& scene, ReferenceSettings settings = {});
  ~ArkodeReference();
  ArkodeReference(const ArkodeReference&) = delete;
  ArkodeReference& operator=(const ArkodeReference&) = delete;
  ArkodeReference(ArkodeReference&&) noexcept;
  ArkodeReference& operator=(ArkodeReference&&) noexcept;

  // Integrate exactly to t_s (>= time()), locating and applying every event on the way.
  // Throws std::runtime_error if ARKODE fails or max_steps is exhausted.
  void advance_to(double t_s);

  double time() const;
  // Scene (id) order. Positions are wrapped into the box in x and y as the engine does.
  const std::vector<Vec3>& positions() const;
  const std::vector<Vec3>& velocities() const;
  // As the engine reports them: i < j, overlap and normal velocity at the event.
  const std::vector<graph::BondEvent>& bond_events() const;
  // Every linear contact start and end (pairs and wall) and every JKR touch and rupture,
  // in time order.
  const std::vector<ContactEvent>& contact_events() const;

  bool bonded(graph::ParticleId i, graph::ParticleId j) const;
  // Linear pair currently in contact (false for a JKR pair).
  bool in_contact(graph::ParticleId i, graph::ParticleId j) const;
  // Normal force of the pair at the current state, repulsive > 0 (0 if not interacting).
  double pair_force(graph::ParticleId i, graph::ParticleId j) const;

  // Kinetic + linear springs + wall springs + gravity (m g z) + JKR elastic energy of the
  // bonded pairs, over the free particles (prescribed ones are external drivers). The JKR
  // energy of a bonded pair is measured from the touch state, where the bond forms:
  //   U(delta) = integral_{-touch_tolerance}^{delta} F d(delta') = elastic_work(-touch_tolerance, delta),
  // so E is continuous when a bond forms, and drops by W = U(rupture_overlap) > 0 (the work
  // of separation) when it breaks. (Measured from delta = 0 instead, U would start at
  // (8/9) F_c touch_tolerance = 5e-24 J, 5e-8 of the energy of a collision at v_stick.)
  // Conserved between events when nothing dissipates (no dashpots, undamped JKR, wall at rest).
  double mechanical_energy() const;

  std::uint64_t steps() const;           // ERKStep steps taken, summed over the restarts
  std::uint64_t restarts() const;        // ERKStepReInit calls (one per event time)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dem
