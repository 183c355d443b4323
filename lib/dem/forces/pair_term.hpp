#pragma once
// Pair forces of one pair class (one pair of materials, one contact law). The pair loop is
// written once, here, and compiled for each law: the law supplies the reach test, the
// per-pair state it keeps (none for the linear law) and the normal force. Cohesive laws
// also report bond transitions, which go to the bond network as events.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "dem/contact/pair_state.hpp"
#include "dem/graph/bond_network.hpp"
#include "dem/neighbor/pair_list.hpp"
#include "dem/particles.hpp"

namespace dem {

// The worst pair seen by a force evaluation, for the numerical-trouble check.
struct OverlapWatch {
  double limit_m = 0.0;          // an overlap above this stops the run
  double worst_overlap_m = 0.0;  // largest overlap seen
  std::uint32_t i = 0, j = 0;
};

class PairTermBase {
 public:
  virtual ~PairTermBase() = default;
  virtual const std::string& name() const = 0;
  virtual bool cohesive() const = 0;
  // After a neighbour rebuild: re-attach per-pair state to the new list.
  virtual void attach(const PairList& list, const ParticleArrays& particles) = 0;
  virtual void accumulate(ParticleArrays& particles, const PeriodicImages& images, double time_s,
                          OverlapWatch& watch) = 0;
  virtual const PairList* pair_list() const = 0;
  virtual double contact_distance() const = 0;
  // Pairs in contact now (overlap > 0, or bonded).
  virtual std::size_t count_contacts(const ParticleArrays& particles, const PeriodicImages& images) const = 0;
  // Elastic energy stored in the pairs now (J); the law's potential_energy(overlap, state).
  virtual double potential_energy(const ParticleArrays& particles, const PeriodicImages& images) const = 0;
};

// Visits every pair of `list` within the law's reach: body(k, i, j, pair vector d, r^2).
// One traversal for forces and for observables.
template <class Law, class States, class Body>
inline void for_each_pair_in_reach(const Law& law, const PairList& list, States& states,
                                   const ParticleArrays& particles, const PeriodicImages& images, Body&& body) {
  for_each_listed_pair(list, particles.position.data(), images, [&](const ListedPair& p) {
    const double r2 = norm_squared(p.d);
    if (r2 < law.reach_squared(states(p.k))) body(p.k, p.i, p.j, p.d, r2);
  });
}

template <class Law>
class PairTerm final : public PairTermBase {
 public:
  using State = typename Law::PairState;
  static constexpr bool kHasState = !std::is_empty_v<State>;

  // `bonds` is required for a law that emits bond events, and ignored otherwise.
  PairTerm(std::string name, Law law, graph::BondNetwork* bonds = nullptr)
      : name_(std::move(name)), law_(std::move(law)), bonds_(bonds) {}

  const std::string& name() const override { return name_; }
  bool cohesive() const override { return Law::emits_bond_events; }
  const Law& law() const { return law_; }
  const PairList* list() const { return list_; }
  const PairList* pair_list() const override { return list_; }
  double contact_distance() const override { return law_.contact_distance(); }
  // Per-pair state, parallel to list()->neighbor: for integrators that evaluate this law
  // themselves (they must keep it consistent with the bond network).
  std::vector<State>& pair_states() { return states_; }
  graph::BondNetwork* bonds() const { return bonds_; }

  void attach(const PairList& list, const ParticleArrays& particles) override {
    list_ = &list;
    if constexpr (kHasState) {
      states_.assign(list.pair_count(), State{});
      if constexpr (Law::emits_bond_events) {
        for (std::size_t r = 0; r < list.row_count(); ++r) {
          const ParticleId id_i = particles.id[list.row_particle[r]];
          for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k) {
            const graph::Bond* bond = bonds_->bond(id_i, particles.id[list.neighbor[k] & kNeighborIndexMask]);
            states_[k].bonded = bond != nullptr;
            states_[k].max_overlap_m = bond ? bond->max_overlap_m : 0.0;
          }
        }
      }
    }
  }

  void accumulate(ParticleArrays& particles, const PeriodicImages& images, double time_s,
                  OverlapWatch& watch) override {
    Vec3* v = particles.velocity.data();
    Vec3* f = particles.force.data();
    const double contact_distance = law_.contact_distance();
    State no_state{};
    auto state_of = [&](std::uint32_t k) -> State& {
      if constexpr (kHasState) return states_[k]; else { (void)k; return no_state; }
    };
    for_each_pair_in_reach(law_, *list_, state_of, particles, images,
                           [&](std::uint32_t k, std::uint32_t i, std::uint32_t j, const Vec3& d, double r2) {
      const double r = std::sqrt(r2);
      const Vec3 n = d * (1.0 / r);
      const double overlap = contact_distance - r;
      const double normal_velocity = dot(v[i] - v[j], n);
      const PairForce pf = law_.evaluate(state_of(k), overlap, normal_velocity);
      if constexpr (Law::emits_bond_events) {
        State& state = states_[k];
        if (pf.transition != BondTransition::none) {
          record(particles, time_s, i, j, overlap, normal_velocity, pf.transition);
          state.max_overlap_m = std::max(0.0, overlap);
        } else if (state.bonded && overlap > state.max_overlap_m) {
          // The bond's loading history lives on its graph edge; the edge is touched only
          // when a new maximum is reached.
          state.max_overlap_m = overlap;
          bonds_->note_overlap(particles.id[i], particles.id[j], overlap);
        }
      }
      if (overlap > watch.worst_overlap_m) {
        watch.worst_overlap_m = overlap;
        watch.i = i;
        watch.j = j;
      }
      const Vec3 fij = n * pf.normal_force_n;
      f[i] += fij;
      f[j] -= fij;
    });
  }

  double potential_energy(const ParticleArrays& particles, const PeriodicImages& images) const override {
    double energy = 0.0;
    auto state_of = [&](std::uint32_t k) -> const State& {
      if constexpr (kHasState) return states_[k]; else { (void)k; return no_state_; }
    };
    const double cd = law_.contact_distance();
    for_each_pair_in_reach(law_, *list_, state_of, particles, images,
                           [&](std::uint32_t k, std::uint32_t, std::uint32_t, const Vec3&, double r2) {
      energy += law_.potential_energy(cd - std::sqrt(r2), state_of(k));
    });
    return energy;
  }

  std::size_t count_contacts(const ParticleArrays& particles, const PeriodicImages& images) const override {
    std::size_t contacts = 0;
    auto state_of = [&](std::uint32_t k) -> const State& {
      if constexpr (kHasState) return states_[k]; else { (void)k; return no_state_; }
    };
    const double cd2 = law_.contact_distance() * law_.contact_distance();
    for_each_pair_in_reach(law_, *list_, state_of, particles, images,
                           [&](std::uint32_t k, std::uint32_t, std::uint32_t, const Vec3&, double r2) {
      bool bonded = false;
      if constexpr (Law::emits_bond_events) bonded = states_[k].bonded;
      if (r2 < cd2 || bonded) ++contacts;
    });
    return contacts;
  }

 private:
  void record(const ParticleArrays& particles, double time_s, std::uint32_t i, std::uint32_t j, double overlap,
              double normal_velocity, BondTransition transition) {
    graph::BondEvent e;
    e.time_s = time_s;
    e.i = particles.id[i];
    e.j = particles.id[j];
    e.kind = transition == BondTransition::formed ? graph::BondEventKind::formed : graph::BondEventKind::ruptured;
    e.overlap_m = overlap;
    e.normal_velocity_m_per_s = normal_velocity;
    bonds_->record(e);
  }

  std::string name_;
  Law law_;
  graph::BondNetwork* bonds_;
  const PairList* list_ = nullptr;
  std::vector<State> states_;
  State no_state_{};
};

}  // namespace dem
