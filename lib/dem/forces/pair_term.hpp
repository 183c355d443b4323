#pragma once
// Pair forces of one pair class (one pair of materials, one composed contact law). The pair
// loop is written once, here, and compiled for each law (dem/contact/contact_law.hpp): the
// law supplies the reach test, the per-pair history it keeps and the force; the loop builds
// the contact geometry and adds the force and torques. Bonding laws also report bond
// transitions, which go to the bond network as events.
//
// Force groups (docs/architecture.md): the normal force of a bonding law (Hertz-JKR) is the
// fast group, which the multirate integrator sub-steps itself; everything else is the slow
// group. A law without tangential or rolling part has nothing in the slow group.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <type_traits>
#include <unordered_map>
#include <vector>

#include "dem/contact/contact_force.hpp"
#include "dem/contact/contact_geometry.hpp"
#include "dem/contact/hertz_jkr.hpp"
#include "dem/graph/bond_network.hpp"
#include "dem/neighbor/pair_list.hpp"
#include "dem/particles.hpp"
#include "dem/state_record.hpp"

namespace dem {

// The worst pair seen by a force evaluation, for the numerical-trouble check: the largest
// overlap as a fraction of the pair's contact distance.
struct OverlapWatch {
  double worst_fraction = 0.0;   // largest overlap / contact distance seen
  double worst_overlap_m = 0.0;  // that overlap
  double contact_distance_m = 0.0;
  std::uint32_t i = 0, j = 0;
  void see(double overlap_m, double contact_distance_m_, std::uint32_t a, std::uint32_t b) {
    const double fraction = overlap_m / contact_distance_m_;
    if (fraction > worst_fraction) {
      worst_fraction = fraction;
      worst_overlap_m = overlap_m;
      contact_distance_m = contact_distance_m_;
      i = a;
      j = b;
    }
  }
};

enum class ForceGroup { all, slow };

class PairTermBase {
 public:
  virtual ~PairTermBase() = default;
  virtual const std::string& name() const = 0;
  // The normal law bonds (Hertz-JKR): its normal force is the fast group.
  virtual bool bonding() const = 0;
  // The law has a tangential or rolling part (needs angular velocities and torques).
  virtual bool needs_rotation() const = 0;
  // Something of the law is in the slow group (all of a non-bonding law; the slip parts of a
  // bonding one).
  bool has_slow_part() const { return !bonding() || needs_rotation(); }
  // Before the list changes (a rebuild, restricted mode): keep the contacts' histories by
  // particle ids, so that attach() finds them again.
  virtual void stash_history(const ParticleArrays& particles) = 0;
  // After a neighbour rebuild: re-attach per-pair state to the new list.
  virtual void attach(const PairList& list, const ParticleArrays& particles) = 0;
  virtual void accumulate(ParticleArrays& particles, const PeriodicImages& images, double time_s,
                          OverlapWatch& watch, ForceGroup group) = 0;
  virtual const PairList* pair_list() const = 0;
  // The contact distance of the class's nominal sizes (the materials' diameters).
  virtual double contact_distance() const = 0;
  // Pairs in contact now (overlap > 0, or bonded).
  virtual std::size_t count_contacts(const ParticleArrays& particles, const PeriodicImages& images) const = 0;
  // Elastic energy stored in the pairs' normal springs now (J); the law's potential_energy.
  virtual double potential_energy(const ParticleArrays& particles, const PeriodicImages& images) const = 0;
  // Checkpoints: the tangential and rolling histories of the contacts (entries `prefix`_*).
  virtual void save_history(StateRecord& record, const std::string& prefix, const ParticleArrays& particles) const = 0;
  virtual void load_history(const StateRecord& record, const std::string& prefix) = 0;
};

// A pair term whose normal law bonds: what the JKR sub-stepper of the multirate scheme needs.
class BondingPairTerm : public PairTermBase {
 public:
  bool bonding() const override { return true; }
  virtual const PairList* list() const = 0;
  // Bond state per pair, parallel to list()->neighbor; integrators that evaluate the normal
  // law themselves must keep it consistent with the bond network.
  virtual std::vector<HertzJkr::History>& bond_states() = 0;
  // The pair's own normal law (the class's, rescaled to the two radii and masses when the
  // class is polydisperse).
  virtual HertzJkr normal_law_of(std::uint32_t i, std::uint32_t j, const ParticleArrays& particles) const = 0;
  virtual graph::BondNetwork* bonds() const = 0;
};

// Visits every pair of `list` within the law's reach: body(k, i, j, pair vector d, r^2).
template <class Normal, class States, class Body>
inline void for_each_pair_in_reach(const Normal& law, const PairList& list, States& states,
                                   const ParticleArrays& particles, const PeriodicImages& images, Body&& body) {
  for_each_listed_pair(list, particles.position.data(), images, [&](const ListedPair& p) {
    const double r2 = norm_squared(p.d);
    if (r2 < law.reach_squared(states(p.k))) body(p.k, p.i, p.j, p.d, r2);
  });
}

// The bonding interface, implemented for a PairTerm whose law bonds: a base of that term
// only, so that the other terms declare none of it.
template <class Term>
class BondingPairTermOf : public BondingPairTerm {
 public:
  const PairList* list() const final { return term().pair_list(); }
  std::vector<HertzJkr::History>& bond_states() final { return term().normal_histories(); }
  HertzJkr normal_law_of(std::uint32_t i, std::uint32_t j, const ParticleArrays& particles) const final {
    return term().pair_normal_law(i, j, particles);
  }
  graph::BondNetwork* bonds() const final { return term().bond_network(); }

 private:
  Term& term() { return static_cast<Term&>(*this); }
  const Term& term() const { return static_cast<const Term&>(*this); }
};

template <class Law>
class PairTerm final : public std::conditional_t<Law::kBonding, BondingPairTermOf<PairTerm<Law>>, PairTermBase> {
 public:
  using Normal = typename Law::Normal;
  using NormalHistory = typename Normal::History;
  using TangentialHistory = typename Law::Tangential::History;
  using RollingHistory = typename Law::Rolling::History;
  static constexpr bool kNormalHistory = !std::is_empty_v<NormalHistory>;
  static constexpr bool kSlip = Law::kNeedsSlip;

  // `bonds` is required for a bonding law and ignored otherwise. `uniform_sizes`: every
  // particle of the class has its material's diameter, so the class's scales (the law as
  // given) hold for every pair; otherwise each pair's law is rescaled to its two particles.
  PairTerm(std::string name, Law law, const PairScales& class_scales, bool uniform_sizes,
           graph::BondNetwork* bonds = nullptr)
      : name_(std::move(name)),
        law_(std::move(law)),
        class_scales_(class_scales),
        uniform_sizes_(uniform_sizes),
        bonds_(bonds) {}

  const std::string& name() const override { return name_; }
  bool bonding() const override { return Law::kBonding; }
  bool needs_rotation() const override { return kSlip; }
  const Law& law() const { return law_; }
  const PairList* pair_list() const override { return list_; }
  double contact_distance() const override { return law_.normal.contact_distance(); }
  // Per-pair normal-law state (bond states for a bonding law), parallel to the list.
  std::vector<NormalHistory>& normal_histories() { return normal_histories_; }
  graph::BondNetwork* bond_network() const { return bonds_; }
  // The pair's own normal law: the class's, or rescaled to the two particles.
  Normal pair_normal_law(std::uint32_t i, std::uint32_t j, const ParticleArrays& particles) const {
    return uniform_sizes_ ? law_.normal : law_.normal.rescaled(scales_of(i, j, particles));
  }

  void stash_history(const ParticleArrays& particles) override {
    if constexpr (kSlip) {
      stash_.clear();
      if (list_ == nullptr) return;
      for (std::size_t r = 0; r < list_->row_count(); ++r) {
        const ParticleId id_i = particles.id[list_->row_particle[r]];
        for (std::uint32_t k = list_->row_begin[r]; k < list_->row_begin[r + 1]; ++k) {
          const ParticleId id_j = particles.id[list_->neighbor[k] & kNeighborIndexMask];
          if (!has_history(k)) continue;
          stash_[key(id_i, id_j)] = oriented(k, id_i > id_j);
        }
      }
    } else {
      (void)particles;
    }
  }

  void attach(const PairList& list, const ParticleArrays& particles) override {
    list_ = &list;
    if constexpr (kNormalHistory) {
      normal_histories_.assign(list.pair_count(), NormalHistory{});
      if constexpr (Law::kBonding) {
        for (std::size_t r = 0; r < list.row_count(); ++r) {
          const ParticleId id_i = particles.id[list.row_particle[r]];
          for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k) {
            const graph::Bond* bond = bonds_->bond(id_i, particles.id[list.neighbor[k] & kNeighborIndexMask]);
            normal_histories_[k].bonded = bond != nullptr;
            normal_histories_[k].max_overlap_m = bond ? bond->max_overlap_m : 0.0;
          }
        }
      }
    }
    if constexpr (kSlip) {
      tangential_histories_.assign(list.pair_count(), TangentialHistory{});
      rolling_histories_.assign(list.pair_count(), RollingHistory{});
      if (!stash_.empty()) {
        for (std::size_t r = 0; r < list.row_count(); ++r) {
          const ParticleId id_i = particles.id[list.row_particle[r]];
          for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k) {
            const ParticleId id_j = particles.id[list.neighbor[k] & kNeighborIndexMask];
            const auto it = stash_.find(key(id_i, id_j));
            if (it == stash_.end()) continue;
            const SlipHistory h = id_i > id_j ? flipped(it->second) : it->second;
            tangential_histories_[k] = h.tangential;
            rolling_histories_[k] = h.rolling;
          }
        }
        stash_.clear();
      }
    } else {
      (void)particles;
    }
  }

  void accumulate(ParticleArrays& particles, const PeriodicImages& images, double time_s, OverlapWatch& watch,
                  ForceGroup group) override {
    // The springs' increment: the time since this term's last evaluation.
    double dt = 0.0;
    if constexpr (kSlip) {
      dt = std::max(0.0, time_s - last_time_s_);
      last_time_s_ = time_s;
    }
    if (group == ForceGroup::slow && Law::kBonding) {
      if constexpr (Law::kBonding && kSlip) accumulate_pairs<true>(particles, images, time_s, watch, dt);
      return;
    }
    accumulate_pairs<false>(particles, images, time_s, watch, dt);
  }

  double potential_energy(const ParticleArrays& particles, const PeriodicImages& images) const override {
    double energy = 0.0;
    auto state_of = [&](std::uint32_t k) -> const NormalHistory& {
      if constexpr (kNormalHistory) return normal_histories_[k]; else { (void)k; return no_history_; }
    };
    if (uniform_sizes_) {
      const double cd = law_.normal.contact_distance();
      for_each_pair_in_reach(law_.normal, *list_, state_of, particles, images,
                             [&](std::uint32_t k, std::uint32_t, std::uint32_t, const Vec3&, double r2) {
        energy += law_.normal.potential_energy(cd - std::sqrt(r2), state_of(k));
      });
    } else {
      for_each_listed_pair(*list_, particles.position.data(), images, [&](const ListedPair& p) {
        const Normal law = law_.normal.rescaled(scales_of(p.i, p.j, particles));
        const double r2 = norm_squared(p.d);
        if (r2 < law.reach_squared(state_of(p.k)))
          energy += law.potential_energy(law.contact_distance() - std::sqrt(r2), state_of(p.k));
      });
    }
    return energy;
  }

  std::size_t count_contacts(const ParticleArrays& particles, const PeriodicImages& images) const override {
    std::size_t contacts = 0;
    for_each_listed_pair(*list_, particles.position.data(), images, [&](const ListedPair& p) {
      const double cd = uniform_sizes_ ? law_.normal.contact_distance()
                                       : particles.radius[p.i] + particles.radius[p.j];
      const double r2 = norm_squared(p.d);
      bool bonded = false;
      if constexpr (Law::kBonding) bonded = normal_histories_[p.k].bonded;
      if (r2 < cd * cd || bonded) ++contacts;
    });
    return contacts;
  }

  void save_history(StateRecord& record, const std::string& prefix, const ParticleArrays& particles) const override {
    if constexpr (kSlip) {
      std::vector<std::uint32_t> id_i, id_j;
      std::vector<Vec3> tangential, rolling;
      for (std::size_t r = 0; r < list_->row_count(); ++r) {
        const ParticleId a = particles.id[list_->row_particle[r]];
        for (std::uint32_t k = list_->row_begin[r]; k < list_->row_begin[r + 1]; ++k) {
          if (!has_history(k)) continue;
          id_i.push_back(a);
          id_j.push_back(particles.id[list_->neighbor[k] & kNeighborIndexMask]);
          tangential.push_back(displacement_of(tangential_histories_[k]));
          rolling.push_back(displacement_of(rolling_histories_[k]));
        }
      }
      record.set(prefix + "_i", std::move(id_i), "1", "first particle id of each contact with a history");
      record.set(prefix + "_j", std::move(id_j), "1", "second particle id");
      record.set(prefix + "_tangential", std::move(tangential), "m", "tangential spring displacement (on i)");
      record.set(prefix + "_rolling", std::move(rolling), "m", "rolling spring displacement");
      record.set(prefix + "_time", last_time_s_, "s", "time of the term's last evaluation");
    } else {
      (void)record, (void)prefix, (void)particles;
    }
  }
  // Restores the histories into the stash; the attach() that follows puts them on the list.
  void load_history(const StateRecord& record, const std::string& prefix) override {
    if constexpr (kSlip) {
      stash_.clear();
      const auto& id_i = record.get<std::vector<std::uint32_t>>(prefix + "_i");
      const auto& id_j = record.get<std::vector<std::uint32_t>>(prefix + "_j");
      const auto& tangential = record.get<std::vector<Vec3>>(prefix + "_tangential");
      const auto& rolling = record.get<std::vector<Vec3>>(prefix + "_rolling");
      if (id_j.size() != id_i.size() || tangential.size() != id_i.size() || rolling.size() != id_i.size())
        throw std::runtime_error("checkpoint: contact histories of unequal lengths in " + prefix);
      for (std::size_t q = 0; q < id_i.size(); ++q) {
        SlipHistory h;
        set_displacement(h.tangential, tangential[q]);
        set_displacement(h.rolling, rolling[q]);
        stash_[key(id_i[q], id_j[q])] = id_i[q] > id_j[q] ? flipped(h) : h;
      }
      last_time_s_ = record.real(prefix + "_time");
    } else {
      (void)record, (void)prefix;
    }
  }
  double last_evaluation_time() const { return last_time_s_; }

 private:
  struct SlipHistory {
    TangentialHistory tangential{};
    RollingHistory rolling{};
  };
  static std::uint64_t key(ParticleId a, ParticleId b) {
    return a < b ? (std::uint64_t{a} << 32) | b : (std::uint64_t{b} << 32) | a;
  }
  template <class H>
  static Vec3 displacement_of(const H& h) {
    if constexpr (std::is_empty_v<H>) { (void)h; return {}; } else return h.displacement;
  }
  template <class H>
  static void set_displacement(H& h, const Vec3& x) {
    if constexpr (std::is_empty_v<H>) { (void)h, (void)x; } else h.displacement = x;
  }
  // Reset a contact's springs; written only when set (most listed pairs are not in contact).
  void clear_history(std::uint32_t k) {
    if (has_history(k)) {
      tangential_histories_[k] = {};
      rolling_histories_[k] = {};
    }
  }
  bool has_history(std::uint32_t k) const {
    return !(displacement_of(tangential_histories_[k]) == Vec3{}) || !(displacement_of(rolling_histories_[k]) == Vec3{});
  }
  // The history of pair k, as seen from the particle with the smaller id when `swap`: the
  // tangential displacement is i's relative to j (odd under the swap), the rolling one is even.
  SlipHistory oriented(std::uint32_t k, bool swap) const {
    SlipHistory h{tangential_histories_[k], rolling_histories_[k]};
    return swap ? flipped(h) : h;
  }
  static SlipHistory flipped(SlipHistory h) {
    set_displacement(h.tangential, -displacement_of(h.tangential));
    return h;
  }
  static PairScales scales_of(std::uint32_t i, std::uint32_t j, const ParticleArrays& particles) {
    return pair_scales(particles.radius[i], particles.radius[j], 1.0 / particles.inverse_mass[i],
                       1.0 / particles.inverse_mass[j]);
  }

  // The pair loop. kSlowOnly: the slip parts of a bonding law, the bond state read as it
  // stands (the sub-stepper owns it).
  template <bool kSlowOnly>
  void accumulate_pairs(ParticleArrays& particles, const PeriodicImages& images, double time_s, OverlapWatch& watch,
                        double dt) {
    (void)time_s;
    Vec3* v = particles.velocity.data();
    Vec3* f = particles.force.data();
    Vec3* w = nullptr;
    Vec3* torque = nullptr;
    if constexpr (kSlip) {
      w = particles.angular_velocity.data();
      torque = particles.torque.data();
    }
    auto state_of = [&](std::uint32_t k) -> NormalHistory& {
      if constexpr (kNormalHistory) return normal_histories_[k]; else { (void)k; return no_history_mutable_; }
    };
    auto contact = [&](const Normal& law, std::uint32_t k, std::uint32_t i, std::uint32_t j, const Vec3& d, double r,
                       auto& see) {
      const Vec3 n = d * (1.0 / r);
      const double overlap = law.contact_distance() - r;
      const double normal_velocity = dot(v[i] - v[j], n);
      NormalForce nf;
      if constexpr (kSlowOnly) {
        nf = law.current(state_of(k), overlap, normal_velocity);
      } else {
        nf = law.evaluate(state_of(k), overlap, normal_velocity);
        if constexpr (Law::kBonding) {
          NormalHistory& state = normal_histories_[k];
          if (nf.transition != BondTransition::none) {
            bonds_->record_transition(time_s, particles.id[i], particles.id[j],
                                      nf.transition == BondTransition::formed ? graph::BondEventKind::formed
                                                                               : graph::BondEventKind::ruptured,
                                      overlap, normal_velocity);
            state.max_overlap_m = std::max(0.0, overlap);
          } else if (state.bonded && overlap > state.max_overlap_m) {
            // The bond's loading history lives on its graph edge; the edge is touched only
            // when a new maximum is reached.
            state.max_overlap_m = overlap;
            bonds_->note_overlap(particles.id[i], particles.id[j], overlap);
          }
        }
        see(overlap, law.contact_distance(), i, j);
      }
      if constexpr (kSlip) {
        ContactForce cf;
        if constexpr (!kSlowOnly) cf.force_i = n * nf.normal_force_n;
        if (nf.in_contact) {
          ContactGeometry g;
          g.normal = n;
          g.overlap_m = overlap;
          g.normal_velocity_m_per_s = normal_velocity;
          // The contact point in the middle of the overlap: the arms sum to the centre
          // distance, so the pair's torques conserve angular momentum (contact_geometry.hpp).
          g.lever_i_m = particles.radius[i] - 0.5 * overlap;
          g.lever_j_m = particles.radius[j] - 0.5 * overlap;
          g.scales = uniform_sizes_ ? class_scales_ : scales_of(i, j, particles);
          add_slip_geometry(g, v[i] - v[j], w[i], w[j]);
          law_.add_slip(tangential_histories_[k], rolling_histories_[k], g, nf, dt, cf);
        } else {
          clear_history(k);
        }
        f[i] += cf.force_i;
        f[j] -= cf.force_i;
        torque[i] += cf.torque_i;
        torque[j] += cf.torque_j;
      } else {
        const Vec3 fij = n * nf.normal_force_n;
        f[i] += fij;
        f[j] -= fij;
      }
    };
    // Uniform sizes: the largest overlap is the largest fraction of the one contact distance.
    double worst_overlap = 0.0;
    std::uint32_t worst_i = 0, worst_j = 0;
    auto see = [&](double overlap, double contact_distance, std::uint32_t i, std::uint32_t j) {
      if (!uniform_sizes_) {
        watch.see(overlap, contact_distance, i, j);
      } else if (overlap > worst_overlap) {
        worst_overlap = overlap;
        worst_i = i;
        worst_j = j;
      }
    };
    if (uniform_sizes_ && !kSlip) {
      for_each_pair_in_reach(law_.normal, *list_, state_of, particles, images,
                             [&](std::uint32_t k, std::uint32_t i, std::uint32_t j, const Vec3& d, double r2) {
        contact(law_.normal, k, i, j, d, std::sqrt(r2), see);
      });
    } else {
      auto visit = [&](const Normal& law, const ListedPair& p) {
        const double r2 = norm_squared(p.d);
        if (r2 < law.reach_squared(state_of(p.k))) {
          contact(law, p.k, p.i, p.j, p.d, std::sqrt(r2), see);
        } else if constexpr (kSlip) {  // out of reach: the contact ended
          clear_history(p.k);
        }
      };
      for_each_listed_pair(*list_, particles.position.data(), images, [&](const ListedPair& p) {
        if (uniform_sizes_)
          visit(law_.normal, p);
        else
          visit(law_.normal.rescaled(scales_of(p.i, p.j, particles)), p);
      });
    }
    if (worst_overlap > 0.0) watch.see(worst_overlap, law_.normal.contact_distance(), worst_i, worst_j);
  }
 private:
  std::string name_;
  Law law_;
  PairScales class_scales_;  // the materials' nominal sizes
  bool uniform_sizes_;
  graph::BondNetwork* bonds_;
  const PairList* list_ = nullptr;
  std::vector<NormalHistory> normal_histories_;
  std::vector<TangentialHistory> tangential_histories_;
  std::vector<RollingHistory> rolling_histories_;
  std::unordered_map<std::uint64_t, SlipHistory> stash_;
  double last_time_s_ = 0.0;
  NormalHistory no_history_{};
  NormalHistory no_history_mutable_{};
};

}  // namespace dem
