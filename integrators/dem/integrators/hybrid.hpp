#pragma once
// The hybrid event-driven / time-driven integrator (integrator.kind = "hybrid"): the
// multirate scheme plus an event-driven path for particles in free flight.
//
// Time advances in intervals of up to `max_interval_steps` base steps; the interval that
// reaches the target of advance_to (a sample time, the end) is cut to end on it exactly (its
// last macro step cut short, the rest of it the next interval's first step, so that the
// steps keep their grid; the ballistic flights as long as the interval). At the start of an
// interval of length D every particle that provably meets nothing before t + D is
// certified free:
//   - no contact now; for a neighbour-list pair of two free particles the gap exceeds
//     |v_i - v_j| D (their relative motion is exactly linear: gravity cancels); for a pair with
//     an active partner j it exceeds (s_i + S_j) D, where s_i = |v_i| + g D bounds i's own
//     speed and S_j bounds the speed j can reach within D (below). Found by repeating the
//     pass over the pairs until no certificate changes;
//   - its surface stays above the wall's highest position within [t, t + D] and below the
//     top wall: gap > s_i D;
//   - its displacement since its reference position (its last re-binning) stays below
//     skin/2 (so no pair outside the list can reach contact).
// The neighbour lists are updated incrementally (System::use_incremental_neighbor_updates,
// dem/neighbor/neighbor_update.hpp): each particle has its own reference position, a due
// rebuild re-bins only the particles that would reach skin/2 before the next one, and the
// lists hold exactly the pairs within range + skin of the reference positions, in an order
// that is a function of those alone. Every argument below that speaks of "the last build"
// holds with each particle's own reference position: a pair outside the lists is more than
// the skin apart at the reference positions and each of the two is within skin/2 of its own.
// The local speed bound S_j (docs/physics.md, "hybrid"; docs/performance.md, "Hybrid: local
// certificates"; found on demand, for the active partners of free candidates only). Within
// an interval a particle's speed changes only (a) by gravity, at most g D; (b) in contacts
// with the particles it can reach, which are its list partners: any other particle was more
// than the skin away at the reference positions, and both stay within skin/2 of their
// reference positions over the interval (the certificate requires it of a free particle,
// and a rebuild falling due ends the interval for an active one); (c) at the bottom wall,
// which it can reach only if its surface is within the skin of the wall's highest position
// over the interval (it moves less than the skin within it, for the same reason). For the
// contacts the premise of the earlier global bound is kept: an equal-mass collision raises a
// speed to at most sqrt(|v1|^2 + |v2|^2) <= sqrt(2) max(|v1|, |v2|) (restitution <= 1), a
// bounce on a wall of top speed U0 adds at most 2 U0, and an interval of at most 64 base
// steps (1.28 t_c) is shorter than two contact durations, so a particle takes part in at
// most two such events in sequence. Two events in sequence reach j only from particles at
// most two list hops away. Hence
//     S_j = 2 (m_j + 2 U0 w_j) + g D,
// m_j the largest speed now among j and the particles within two list hops of it, w_j = 1 if
// any of them is within the skin of the wall (else 0). The global bound of before,
// 2 (max_k |v_k| + 2 U0) + g D, is S_j with the maximum over all particles and the wall
// always counted: S_j never exceeds it. The same argument holds in any inertial frame (the
// collision rules are Galilean invariant; gravity is the same in every such frame; the wall
// then moves at up to U0 + |u|): in the frame moving with the free particle's own velocity
// v_i, i moves at most g D, and the pair closes at most at
//     2 g D + 2 (|c_j - v_i| + rho_j) + 4 (U0 + |v_i|) w_j,
// c_j and rho_j the centre and half-diagonal of the box of the velocities within two hops of
// j. The certificate takes the smaller of the two bounds: a bed that flies as a whole (all
// at about the same velocity) is judged by its relative speeds. With either, a particle far
// from any fast one (more than two list hops) and from the wall keeps its certificate. The
// premise is the one thing not
// proven here (a force chain through a dense packing could carry more than two events in
// sequence): tests/test_hybrid_certificates.cpp checks every certificate against a
// brute-force contact search at every macro step.
//
// Cohesive particles are never certified (the agglomerate is small and sub-stepped). The
// other particles ("islands" with active or imminent contacts) take multirate macro steps
// over the interval, restricted to themselves and the pairs between them; the free ones
// then advance by the exact ballistic solution x += v T + g T^2/2, v += g T. An interval
// ends early when a neighbour rebuild falls due. When too few particles are free the
// interval is an ordinary multirate step, and so are the next 1, 3, 7, 15 intervals after
// 1, 2, 3, 4 or more such failures in a row (no classification: a bed where nothing flies
// pays almost nothing for the certificates; the steps are those of a failed classification). The share of particle-steps saved is reported,
// and so is every pair (or wall contact) found at the next interval with a particle that
// was certified free (a certification failure; the tests require none).
#include <functional>
#include <vector>

#include "dem/integrators/multirate.hpp"

namespace dem {

struct HybridSettings {
  int max_interval_steps = 64;     // longest interval, in base steps
  double min_free_fraction = 0.1;  // below this share of free particles, step everything
  // Factor on every closing speed and travel of the certificates: 1 is the bound argued
  // above; tests set it below 1 to show that a too-loose bound is caught
  // (tests/test_hybrid_certificates.cpp).
  double certificate_margin = 1.0;
  // Incremental neighbour updates (System::use_incremental_neighbor_updates): a due rebuild
  // re-bins only the particles that moved more than skin/4 since their own last re-binning.
  // false: full rebuilds, as the other integrators do (tests compare the two).
  bool incremental_neighbors = true;
  // Called, when set, at the start of every event-driven interval (after the certificates)
  // and after each of its macro steps, with the certificates and the interval's start time:
  // the particles certified free are still at their start state then (they fly at the
  // interval's end), so an observer can put them on their ballistic paths at
  // system.time() and check them against everything (tests/test_hybrid_certificates.cpp).
  std::function<void(const System& system, const std::vector<std::uint8_t>& free, double t_start)> observer;
};

struct HybridStats {
  std::uint64_t intervals = 0;        // event-driven intervals
  std::uint64_t free_particle_steps = 0;  // particle-steps taken ballistically instead of stepped
  std::uint64_t certification_failures = 0;  // pairs or wall contacts found with a particle certified free (must stay 0)
};

class Hybrid final : public Multirate {
 public:
  Hybrid(System& system, MultirateSettings settings, HybridSettings hybrid = {});
  std::string kind() const override { return "hybrid"; }
  std::uint64_t advance_to(System& system, double t_target, std::uint64_t max_steps) override;
  std::vector<std::pair<std::string, double>> report() const override;
  void save_state(StateRecord& record) const override;
  void load_state(const StateRecord& record) override;

  const HybridStats& hybrid_stats() const { return hybrid_stats_; }
  // The certificates (free_, was_free_) and the particle lists follow a reordering rebuild
  // (one falls in unrestrict(), between an interval and the next classification).
  void particles_reordered(const ParticleOrder& order) override;
  // Share of all particle-steps (stepped + ballistic) that the event-driven path took.
  double saved_fraction() const;

 private:
  // Certifies free particles for an interval of length d; fills active_ with the others.
  void classify(const System& system, double d);

  static constexpr std::uint64_t kMaxSkippedIntervals = 15;

  HybridSettings hybrid_;
  HybridStats hybrid_stats_;
  std::uint64_t skipped_intervals_left_ = 0;  // ordinary multirate intervals before the next classification
  std::uint64_t skip_after_failure_ = 0;      // how many the next failed classification skips
  std::vector<std::uint8_t> free_, was_free_;
  std::vector<std::uint32_t> active_, free_list_;
  // classify()'s work arrays (kept to avoid reallocating every interval): the listed pairs
  // (particles, gap), their adjacency (both directions, compressed rows) and the local speed
  // bounds, found on demand.
  struct TwoHopBound {
    double speed = 0.0;  // largest speed within two hops
    bool wall = false;   // some particle within two hops is within the skin of the wall
    Vec3 low, high;      // the box of the velocities within two hops
    double reach = 0.0;  // S_j
  };
  std::vector<std::uint32_t> pair_i_, pair_j_;
  std::vector<double> pair_gap_, own_speed_;
  std::vector<std::uint32_t> adjacency_begin_, adjacency_fill_, adjacency_;
  std::vector<TwoHopBound> two_hop_;
  std::vector<std::uint8_t> two_hop_known_;
};

}  // namespace dem
