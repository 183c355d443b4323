#pragma once
// The persistent JKR bond network of the agglomerate, a Boost.Graph undirected graph whose
// vertices are the cohesive particles and whose edges are the bonds that exist now.
// Bond state (formation time, JKR history) lives on the edges. Every formation and
// rupture is recorded as a BondEvent. Cluster sizes (connected components by bonds) are
// maintained incrementally: a union on formation; on rupture, a search of the affected
// component only.
#include <cstddef>
#include <memory>
#include <span>
#include <vector>

#include "dem/graph/bond_event.hpp"

namespace dem::graph {

// State carried by one bond (one edge).
struct Bond {
  double formed_at_s = 0.0;
  double max_overlap_m = 0.0;  // largest overlap reached while bonded (JKR loading history)
};

class BondNetwork {
 public:
  // `members`: the particle ids of the cohesive particles, one vertex each. Ids need not be
  // contiguous; `id_limit` is one more than the largest particle id of the whole system, so
  // that membership is an O(1) lookup. Throws std::invalid_argument for a repeated id or an
  // id >= id_limit.
  BondNetwork(std::vector<ParticleId> members, std::size_t id_limit);
  ~BondNetwork();
  BondNetwork(BondNetwork&&) noexcept;
  BondNetwork& operator=(BondNetwork&&) noexcept;

  std::size_t member_count() const;               // N0
  bool is_member(ParticleId id) const;
  std::span<const ParticleId> members() const;

  // Either order of i, j. A non-member or i == j is simply "not bonded". The Bond address
  // stays valid until that bond ruptures (other formations and ruptures do not move it).
  bool bonded(ParticleId i, ParticleId j) const;
  const Bond* bond(ParticleId i, ParticleId j) const;   // nullptr when not bonded

  // Record an event and update the graph and the clusters. Preconditions (checked, throw
  // std::logic_error): both are members; `formed` only for an unbonded pair, `ruptured`
  // only for a bonded one; i != j. The event is stored with i < j (swapped if needed). A new
  // bond starts with max_overlap_m = max(0, overlap_m). If a precondition fails nothing changes.
  void record(const BondEvent& event);
  // The one place a bond transition found by a law or an integrator becomes an event.
  void record_transition(double time_s, ParticleId i, ParticleId j, BondEventKind kind, double overlap_m,
                         double normal_velocity_m_per_s) {
    BondEvent e;
    e.time_s = time_s;
    e.i = i;
    e.j = j;
    e.kind = kind;
    e.overlap_m = overlap_m;
    e.normal_velocity_m_per_s = normal_velocity_m_per_s;
    record(e);
  }
  // max_overlap_m = max(max_overlap_m, overlap_m); throws std::logic_error if not bonded.
  void note_overlap(ParticleId i, ParticleId j, double overlap_m);

  std::size_t bond_count() const;
  // Every current bond, sorted by (i, j) with i < j (for checkpoints).
  struct BondEntry {
    ParticleId i = 0;
    ParticleId j = 0;
    Bond bond;
  };
  std::vector<BondEntry> current_bonds() const;
  std::size_t cluster_count() const;              // connected components (singletons count)
  std::size_t largest_cluster_size() const;
  std::size_t cluster_size_of(ParticleId id) const;  // throws std::logic_error for a non-member
  // Cluster-size histogram: element s is the number of clusters of exactly s particles,
  // for s = 0 .. member_count() (element 0 is always 0). The span stays valid for the life
  // of the network; its contents follow every record().
  std::span<const std::size_t> cluster_size_histogram() const;

  // The full event log in the order recorded (the span is invalidated by record()), and a
  // cursor for incremental writers.
  std::span<const BondEvent> events() const;
  std::size_t event_count() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dem::graph
