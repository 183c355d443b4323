#pragma once
// The simulated system: particle state plus exactly the force terms the scene asks for.
// Built once from a validated Scene; an effect the scene does not list (cohesion, a wall,
// gravity, snapshots) is not constructed and costs nothing at run time.
//
// Invariant: after construction and after every compute_forces(), `particles().force`
// holds the contact and wall forces at the current positions, velocities and time, and
// bond events up to that time are in the bond network.
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/forces/pair_term.hpp"
#include "dem/forces/walls.hpp"
#include "dem/graph/bond_network.hpp"
#include "dem/neighbor/neighbor_search.hpp"
#include "dem/neighbor/neighbor_update.hpp"
#include "dem/particle_order.hpp"
#include "dem/particles.hpp"
#include "dem/scene/scene.hpp"
#include "dem/state_record.hpp"

namespace dem {

// Where System::kick_drift writes the velocities predicted at the step's end (see there).
struct VelocityPrediction {
  Vec3* velocity = nullptr;  // indexed by particle
  double half_step_s = 0.0;  // h/2 of the step
};

class System {
 public:
  explicit System(const Scene& scene);
  ~System();
  System(const System&) = delete;
  System& operator=(const System&) = delete;

  const Scene& scene() const { return scene_; }
  ParticleArrays& particles() { return particles_; }
  const ParticleArrays& particles() const { return particles_; }

  double time() const { return time_s_; }
  void set_time(double t_s) { time_s_ = t_s; }

  // Gravity along -z, if the scene has it (applied by the integrators in the kick).
  bool has_gravity() const { return gravity_.has_value(); }
  Vec3 gravity() const { return gravity_.value_or(Vec3{}); }

  // Replace positions and velocities (index order of particles()) and the time, then
  // rebuild the neighbour lists and recompute the forces. Bond states are kept as they are.
  void set_particle_state(const std::vector<Vec3>& positions, const std::vector<Vec3>& velocities, double time_s);

  // Recompute forces (and torques) at the current state and time: of all force terms, or of
  // the slow group only (ForceGroup::slow: all but the normal force of the bonding laws, for
  // integrators that sub-step that fast group themselves; docs/architecture.md). With
  // ForceGroup::all the bonding terms detect bond transitions at this time and record them.
  void compute_forces(ForceGroup group = ForceGroup::all);

  // The two halves of a velocity-Verlet step, over all particles:
  //   kick:        v += h (F/m + g)
  //   kick_drift:  v += h_kick (F/m + g); x += h_drift v; returns whether a neighbour
  //                rebuild is due (a displacement beyond skin/2, or a non-finite one).
  // kick_drift fuses the kick, the drift, the rebuild check and the clearing of the forces
  // for the next compute_forces() into one pass over the particles: the step is limited by
  // memory traffic on large beds. Then call finish_drift(), then compute_forces().
  // With `prediction`, kick_drift also writes, per stepped particle, the velocity predicted at
  // the end of the step from the same acceleration a = F/m + g:
  //   prediction->velocity[i] = v(t + h/2) + prediction->half_step_s a
  // (the multirate scheme's dashpot velocities; integrators/src/multirate.cpp).
  void kick(double h_s);
  bool kick_drift(double h_kick_s, double h_drift_s, const VelocityPrediction* prediction = nullptr);
  // After the positions moved: reflective walls, then a neighbour rebuild if `rebuild_due`
  // or if a check of all displacements finds one due (pass false after kick_drift only when
  // kick_drift returned false and nothing else moved the particles; pass true to force the
  // full check). Throws NumericalError on non-finite state.
  void finish_drift(bool rebuild_due);
  // finish_drift with the full displacement check: after positions were moved by other means.
  void after_drift() { finish_drift(neighbors_.needs_rebuild(particles_)); }
  // True if particle i moved beyond skin/2 since the last rebuild.
  bool displaced_beyond_skin(std::size_t i) const {
    return !(norm_squared(particles_.position[i] - neighbors_.reference_positions()[i]) <=
             neighbors_.rebuild_displacement_squared());
  }

  // Event-driven support (hybrid integrator). restrict_to() limits stepping to the listed
  // particles: kick, kick_drift and compute_forces then touch only them and the pairs
  // between two of them; the caller has certified that no other particle meets anything
  // and advances those itself. A neighbour rebuild that falls due meanwhile is deferred
  // (rebuild_pending()). unrestrict() returns to all particles (the caller has brought the
  // others up to date) and does any rebuild that is due. Forces of the other particles are
  // left as they were (zero: a certified particle has no contact).
  void restrict_to(const std::vector<std::uint32_t>& active);
  // From now on a due rebuild re-bins only the particles that moved more than skin/4 since
  // their own last re-binning, and regenerates only their pairs (dem/neighbor/neighbor_update.hpp);
  // the lists are rebuilt at once in that scheme's canonical order. For the hybrid, whose
  // free particles move slowly between the fast ones' rebuilds. Checkpoints restore it.
  void use_incremental_neighbor_updates();
  bool incremental_neighbor_updates() const { return incremental_ != nullptr; }
  // Particles re-binned by the incremental updates so far (0 without them).
  std::uint64_t rebinned_particles() const { return incremental_ ? incremental_->rebinned_particles() : 0; }
  void unrestrict();
  bool restricted() const { return restricted_; }
  bool rebuild_pending() const { return rebuild_pending_; }
  // Particles the next kick or drift advances: all, or the active ones.
  std::size_t stepped_particle_count() const { return restricted_ ? active_.size() : particles_.size(); }
  // Calls body(i) for each of those, in index order (restricted: in the order given to
  // restrict_to). Passes over the particles inside a step go through this, so that a step
  // in restricted mode costs the active particles only.
  template <class Body>
  void for_each_stepped_particle(Body&& body) const {
    if (restricted_) {
      for (const std::uint32_t i : active_) body(static_cast<std::size_t>(i));
    } else {
      for (std::size_t i = 0; i < particles_.size(); ++i) body(i);
    }
  }

  // The fast group: the pair terms whose normal law bonds (JKR), for integrators that
  // sub-step their normal force.
  std::vector<BondingPairTerm*> fast_group() const;
  // Whether the particles rotate (some law has a tangential or rolling part).
  bool rotates() const { return particles_.rotates(); }
  // Whether the last compute_forces() saw any linear contact (pair or wall) with overlap > 0,
  // or a bond whose law has tangential or rolling springs (slow-group springs that limit the
  // macro step as a linear contact does).
  bool linear_contacts_active() const { return linear_contacts_active_; }

  // Bond network of the cohesive particles; nullptr when the scene has no cohesion.
  graph::BondNetwork* bonds() { return bonds_.get(); }
  const graph::BondNetwork* bonds() const { return bonds_.get(); }
  const BottomWall* bottom_wall() const { return bottom_wall_.get(); }
  const TopWall* top_wall() const { return top_wall_ ? &*top_wall_ : nullptr; }

  const std::vector<std::unique_ptr<PairTermBase>>& pair_terms() const { return pair_terms_; }
  const NeighborSearch& neighbor_search() const { return neighbors_; }
  const PeriodicImages& images() const { return neighbors_.images(); }

  // Duration of the shortest linear contact (pairs and wall), and the default step t_c/50.
  double shortest_contact_time() const { return shortest_contact_time_s_; }
  double default_time_step() const { return shortest_contact_time_s_ / 50.0; }
  // The velocity-Verlet stability bound of the stiffest linear contact, 2/omega_0.
  double stability_limit() const { return stability_limit_s_; }

  // Overlap bound: an overlap beyond this fraction of the contact distance stops the run.
  static constexpr double kOverlapLimitFraction = 0.1;
  // Per-particle reference scale for the energy blow-up check (m/s); see check_speeds.
  double speed_limit() const { return speed_limit_m_per_s_; }
  // Throws NumericalError if a velocity is not finite or above speed_limit().
  void check_speeds() const;

  // Indices (into particles()) of the cohesive particles, and the reference diameter d
  // (of the cohesive material, else of the first material).
  const std::vector<std::uint32_t>& cohesive_particles() const { return cohesive_particles_; }
  double reference_diameter() const { return reference_diameter_m_; }

  std::uint64_t force_evaluations() const { return force_evaluations_; }

  // Particle order (neighbor.reorder, dem/particle_order.hpp). With "cells", the neighbour
  // rebuilds number 0, K, 2K, ... (K = neighbor.reorder_every; the number is the build count,
  // which checkpoints keep) first permute the particle arrays into the order of the cells the
  // build bins into, then build the lists in that order. Everything the System keys by index
  // follows (the arrays, the cohesive particles, the wall's histories; the lists, the pair
  // terms' states and the wall candidates are made anew by the build, the histories found by
  // particle id); the listeners are told, so that an integrator's per-particle state follows
  // too, also in the middle of a step. Indices into particles() are valid until the next
  // neighbour rebuild; ids (particles().id) are for ever.
  void add_order_listener(ParticleOrderListener* listener);
  void remove_order_listener(ParticleOrderListener* listener);
  std::uint64_t reorders() const { return reorders_; }  // permutations applied so far, this process

  // Energy bookkeeping. Mechanical energy: kinetic + m g z + elastic energy of the linear
  // contacts, the wall and the bonded JKR pairs (measured from touch). Wall work: the work
  // the moving wall has done on the particles since t = 0, integrated by the trapezoid rule
  // over the force evaluations. Dissipated energy = wall work - (E(t) - E(0)).
  double mechanical_energy() const;
  double wall_work() const { return wall_work_j_; }
  double initial_mechanical_energy() const { return initial_energy_j_; }

  // Checkpoints (docs/output.md, "/checkpoint"). save_state records everything that
  // influences the future: time; positions, velocities and forces; the neighbour search's
  // reference positions (the lists, and so the order of the force sums, are a function of
  // them); the current bonds with their history and the length of the event log; the energy
  // bookkeeping; the last evaluation's linear-contact flag. Throws std::logic_error in
  // restricted mode (a hybrid interval is under way: the state is not synchronised).
  void save_state(StateRecord& record) const;
  // Restores a saved state into a System built from the same scene: rebuilds the bond
  // network by replaying `event_log` (the run's first event_count events, from the file),
  // checks it against the saved bonds and restores their loading history; rebuilds the
  // neighbour lists from the saved reference positions; then sets positions, velocities,
  // forces and the rest. No force evaluation: the state is exactly the saved one. Throws
  // std::runtime_error if the record does not fit this System.
  void load_state(const StateRecord& record, std::span<const graph::BondEvent> event_log);

 private:
  void record_initial_bonds(const Scene& scene);
  void rebuild_neighbors();  // a build (at the start, after positions were set: no displacement check)
  void refresh_neighbors();  // after a drift: a re-centring when it holds, else a build
  void check_displacements() const;  // a non-finite state or a step beyond skin/2: NumericalError
  void check_finite() const;         // a non-finite state: NumericalError
  void build_neighbor_lists();
  // neighbor.reorder = "cells" and the coming build is the K-th since the last reordering.
  bool reorder_due() const;
  // Applies `order` to everything keyed by engine index, then tells the listeners. The caller
  // rebuilds the neighbour lists next (they still hold the old indices).
  void reorder_particles(const ParticleOrder& order);
  [[noreturn]] void report_overlap(std::uint32_t i, std::uint32_t j, double overlap, double contact_distance) const;

  Scene scene_;
  ParticleArrays particles_;
  double time_s_ = 0.0;
  std::optional<Vec3> gravity_;
  std::unique_ptr<graph::BondNetwork> bonds_;
  std::vector<PairList> pair_lists_;  // one per pair class
  std::vector<std::unique_ptr<PairTermBase>> pair_terms_;  // pair_terms_[c] acts on pair_lists_[c]
  std::vector<double> class_contact_distance_m_;  // nominal, per pair class
  std::unique_ptr<BottomWall> bottom_wall_;
  std::optional<TopWall> top_wall_;
  NeighborSearch neighbors_;
  std::unique_ptr<NeighborUpdate> incremental_;  // set: rebuilds are incremental updates
  std::vector<std::uint32_t> cohesive_particles_;
  double reference_diameter_m_ = 0.0;
  double shortest_contact_time_s_ = 0.0;
  double stability_limit_s_ = 0.0;
  double speed_limit_m_per_s_ = 0.0;
  std::uint64_t force_evaluations_ = 0;
  bool forces_cleared_ = false;  // kick_drift zeroed the forces already
  bool linear_contacts_active_ = true;
  double wall_work_j_ = 0.0;
  double wall_power_w_ = 0.0;       // at the last force evaluation
  double wall_power_time_s_ = 0.0;
  double initial_energy_j_ = 0.0;
  bool restricted_ = false;
  bool rebuild_pending_ = false;
  std::vector<std::uint32_t> active_;
  std::vector<PairList> restricted_lists_;  // filtered copies of pair_lists_ while restricted
  std::vector<ParticleOrderListener*> order_listeners_;
  std::uint64_t reorders_ = 0;
};

}  // namespace dem
