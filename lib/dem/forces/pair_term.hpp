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
#include "dem/parallel/parallel_for.hpp"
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
  // The class's law when it holds for every pair (every particle of the class has its
  // material's size), else nullptr: what normal_law_of returns for every pair then.
  virtual const HertzJkr* uniform_normal_law() const = 0;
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
  const HertzJkr* uniform_normal_law() const final { return term().uniform_sizes() ? &term().law().normal : nullptr; }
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
  bool uniform_sizes() const { return uniform_sizes_; }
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
    owners_stale_ = true;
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

  // The two per-sample sums below go over the list's rows as blocked sums
  // (dem/parallel/parallel_for.hpp): on the threads for a large list, the same bits on any
  // number of threads.
  double potential_energy(const ParticleArrays& particles, const PeriodicImages& images) const override {
    auto state_of = [&](std::uint32_t k) -> const NormalHistory& {
      if constexpr (kNormalHistory) return normal_histories_[k]; else { (void)k; return no_history_; }
    };
    return blocked_sum<double>(list_->row_count(), [&](std::size_t row) {
      double energy = 0.0;
      for_each_listed_pair_in_rows(*list_, row, row + 1, particles.position.data(), images, [&](const ListedPair& p) {
        const double r2 = norm_squared(p.d);
        if (uniform_sizes_) {
          if (r2 < law_.normal.reach_squared(state_of(p.k)))
            energy += law_.normal.potential_energy(law_.normal.contact_distance() - std::sqrt(r2), state_of(p.k));
        } else {
          const Normal law = law_.normal.rescaled(scales_of(p.i, p.j, particles));
          if (r2 < law.reach_squared(state_of(p.k)))
            energy += law.potential_energy(law.contact_distance() - std::sqrt(r2), state_of(p.k));
        }
      });
      return energy;
    });
  }

  std::size_t count_contacts(const ParticleArrays& particles, const PeriodicImages& images) const override {
    return blocked_sum<std::size_t>(list_->row_count(), [&](std::size_t row) {
      std::size_t contacts = 0;
      for_each_listed_pair_in_rows(*list_, row, row + 1, particles.position.data(), images, [&](const ListedPair& p) {
        const double cd = uniform_sizes_ ? law_.normal.contact_distance()
                                         : particles.radius[p.i] + particles.radius[p.j];
        const double r2 = norm_squared(p.d);
        bool bonded = false;
        if constexpr (Law::kBonding) bonded = normal_histories_[p.k].bonded;
        if (r2 < cd * cd || bonded) ++contacts;
      });
      return contacts;
    });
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

  // What one pair in reach exerts: the force on i (-force_i on j) and, with slip parts, the
  // torques on i and j.
  struct PairOutput {
    Vec3 force_i;
    Vec3 torque_i;
    Vec3 torque_j;
  };
  // A bond transition or a new largest overlap of a bond, noted by a pair evaluation and
  // recorded in the bond network after the pass, in pair order (the event log's order).
  struct BondNote {
    enum class Kind : unsigned char { formed, ruptured, max_overlap } kind;
    ParticleId i, j;
    double overlap_m;
    double normal_velocity_m_per_s;
  };
  // What a contiguous range of rows (a chunk: the whole list on one thread) notes besides the
  // forces: its worst overlap (first pair of the largest, as a serial loop with '>' finds it)
  // and its bond notes in pair order.
  struct alignas(64) PairChunk {  // (a cache line of its own: chunks run on different threads)
    OverlapWatch watch;          // non-uniform sizes: the largest fraction of each pair's contact distance
    double worst_overlap = 0.0;  // uniform sizes: the largest overlap
    std::uint32_t worst_i = 0, worst_j = 0;
    std::vector<BondNote> bond_notes;
    void reset() {
      watch = {};
      worst_overlap = 0.0;
      worst_i = worst_j = 0;
      bond_notes.clear();
    }
  };

  NormalHistory& normal_state(std::uint32_t k) {
    if constexpr (kNormalHistory) return normal_histories_[k]; else { (void)k; return no_history_mutable_; }
  }

  // One pair in reach at distance r: its force and torques; its per-pair history updated;
  // its bond transition or new largest overlap and its overlap noted in `chunk`. Touches
  // nothing of other pairs, so that pairs can be evaluated on any thread.
  template <bool kSlowOnly>
  PairOutput contact(const Normal& law, std::uint32_t k, std::uint32_t i, std::uint32_t j, const Vec3& d, double r,
                     const ParticleArrays& particles, double time_s, double dt, PairChunk& chunk) {
    (void)time_s, (void)dt;
    const Vec3* v = particles.velocity.data();
    const Vec3 n = d * (1.0 / r);
    const double overlap = law.contact_distance() - r;
    const double normal_velocity = dot(v[i] - v[j], n);
    NormalForce nf;
    if constexpr (kSlowOnly) {
      nf = law.current(normal_state(k), overlap, normal_velocity);
    } else {
      nf = law.evaluate(normal_state(k), overlap, normal_velocity);
      if constexpr (Law::kBonding) {
        NormalHistory& state = normal_histories_[k];
        if (nf.transition != BondTransition::none) {
          chunk.bond_notes.push_back({nf.transition == BondTransition::formed ? BondNote::Kind::formed
                                                                               : BondNote::Kind::ruptured,
                                      particles.id[i], particles.id[j], overlap, normal_velocity});
          state.max_overlap_m = std::max(0.0, overlap);
        } else if (state.bonded && overlap > state.max_overlap_m) {
          // The bond's loading history lives on its graph edge; the edge is touched only
          // when a new maximum is reached.
          state.max_overlap_m = overlap;
          chunk.bond_notes.push_back({BondNote::Kind::max_overlap, particles.id[i], particles.id[j], overlap, 0.0});
        }
      }
      if (!uniform_sizes_) {
        chunk.watch.see(overlap, law.contact_distance(), i, j);
      } else if (overlap > chunk.worst_overlap) {
        chunk.worst_overlap = overlap;
        chunk.worst_i = i;
        chunk.worst_j = j;
      }
    }
    PairOutput out;
    if constexpr (kSlip) {
      const Vec3* w = particles.angular_velocity.data();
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
      out.force_i = cf.force_i;
      out.torque_i = cf.torque_i;
      out.torque_j = cf.torque_j;
    } else {
      out.force_i = n * nf.normal_force_n;
    }
    return out;
  }

  // Rows [row_first, row_last) of the list, in order: every pair evaluated, its output
  // passed to out.pair(k, j, output) (out.out_of_reach(k) for a pair out of the law's
  // reach), and the row's sums of force_i and torque_i, accumulated in pair order from zero,
  // to out.row(r, i, force, torque).
  // (Not inlined into the parallel region: inlined there, its loop ran 1.25x slower on one
  // thread than the serial path's copy; out of line, 1.17x: docs/performance.md, "Scaling".)
  template <bool kSlowOnly, bool kUniform, class Out>
  [[gnu::noinline]] void pair_rows(std::size_t row_first, std::size_t row_last, const ParticleArrays& particles,
                 const PeriodicImages& images, double time_s, double dt, PairChunk& chunk, Out& out) {
    const PairList& list = *list_;
    const Vec3* x = particles.position.data();
    for (std::size_t r = row_first; r < row_last; ++r) {
      const std::uint32_t i = list.row_particle[r];
      const Vec3 xi = x[i];
      Vec3 force_sum{}, torque_sum{};
      const std::uint32_t end = list.row_begin[r + 1];
      for (std::uint32_t k = list.row_begin[r]; k < end; ++k) {
        const std::uint32_t code = list.neighbor[k];
        const std::uint32_t j = code & kNeighborIndexMask;
        const Vec3 d = xi - (x[j] + images.shift[code >> kNeighborIndexBits]);
        const double r2 = norm_squared(d);
        auto visit = [&](const Normal& law) {
          if (r2 < law.reach_squared(normal_state(k))) {
            const PairOutput o = contact<kSlowOnly>(law, k, i, j, d, std::sqrt(r2), particles, time_s, dt, chunk);
            force_sum += o.force_i;
            if constexpr (kSlip) torque_sum += o.torque_i;
            out.pair(k, j, o);
          } else {
            if constexpr (kSlip) clear_history(k);  // out of reach: the contact ended
            out.out_of_reach(k);
          }
        };
        if constexpr (kUniform)
          visit(law_.normal);
        else
          visit(law_.normal.rescaled(scales_of(i, j, particles)));
      }
      out.row(r, i, force_sum, torque_sum);
    }
  }

  // The pair loop. kSlowOnly: the slip parts of a bonding law, the bond state read as it
  // stands (the sub-stepper owns it).
  //
  // The order of the sums (docs/performance.md, "Threads"), the same on any number of
  // threads: for each row of the list in order, the pairs' forces on i summed in pair order
  // from zero while each pair's reaction is subtracted from f[j] at once, then the row's
  // sum added to f[i] (torques alike, the torque on j added). On one thread (or for a short
  // list) that is the loop itself; on several, each thread evaluates a chunk of the rows and
  // adds what goes to its own particles at once, and the few contributions that must wait
  // for another chunk's are added after it, in that same order (accumulate_on_threads).
  template <bool kSlowOnly>
  void accumulate_pairs(ParticleArrays& particles, const PeriodicImages& images, double time_s, OverlapWatch& watch,
                        double dt) {
    const std::size_t rows = list_->row_count();
    const int threads = threads_for(list_->pair_count());
    chunks_.resize(threads == 1 ? 1 : static_cast<std::size_t>(threads) * kChunksPerThread);
    for (PairChunk& c : chunks_) c.reset();
    if (threads == 1) {
      Vec3* f = particles.force.data();
      Vec3* torque = particles.torque.data();
      struct Direct {
        Vec3* f;
        Vec3* torque;
        void pair(std::uint32_t, std::uint32_t j, const PairOutput& o) {
          f[j] -= o.force_i;
          if constexpr (kSlip) torque[j] += o.torque_j;
        }
        void out_of_reach(std::uint32_t) {}
        void row(std::size_t, std::uint32_t i, const Vec3& force_sum, const Vec3& torque_sum) {
          f[i] += force_sum;
          if constexpr (kSlip) torque[i] += torque_sum;
        }
      } out{f, torque};
      if (uniform_sizes_)
        pair_rows<kSlowOnly, true>(0, rows, particles, images, time_s, dt, chunks_[0], out);
      else
        pair_rows<kSlowOnly, false>(0, rows, particles, images, time_s, dt, chunks_[0], out);
    } else {
      accumulate_on_threads<kSlowOnly>(particles, images, time_s, dt, threads);
    }
    // The chunks' notes in chunk order: pair order, as one loop would have made them.
    double worst_overlap = 0.0;
    std::uint32_t worst_i = 0, worst_j = 0;
    for (const PairChunk& c : chunks_) {
      if (c.watch.worst_fraction > watch.worst_fraction) watch = c.watch;
      if (c.worst_overlap > worst_overlap) {
        worst_overlap = c.worst_overlap;
        worst_i = c.worst_i;
        worst_j = c.worst_j;
      }
      if constexpr (Law::kBonding) {
        for (const BondNote& b : c.bond_notes) {
          if (b.kind == BondNote::Kind::max_overlap)
            bonds_->note_overlap(b.i, b.j, b.overlap_m);
          else
            bonds_->record_transition(time_s, b.i, b.j,
                                      b.kind == BondNote::Kind::formed ? graph::BondEventKind::formed
                                                                       : graph::BondEventKind::ruptured,
                                      b.overlap_m, b.normal_velocity_m_per_s);
        }
      }
    }
    // Uniform sizes: the largest overlap is the largest fraction of the one contact distance.
    if (worst_overlap > 0.0) watch.see(worst_overlap, law_.normal.contact_distance(), worst_i, worst_j);
  }

  // accumulate_pairs on `threads` threads, in one pass over the list and the same sums as
  // the serial loop. The rows are cut into kChunksPerThread chunks per thread, of about equal
  // pair counts; each thread takes its own block of chunks first, then helps with the others'
  // (PieceQueues: the same particles stay in a core's cache from step to step, and a thread
  // whose core is taken by another process holds up the others by one chunk at most). A
  // particle is owned by the first chunk that contributes to it (as its row or as a pair's
  // j), and only its owner's thread writes its force and torque. In the serial loop, particle
  // p receives its contributions (the pairs' reactions where it is j, its row's sum) in row
  // order, that is: its owner's, in pair order, then those of the later chunks, chunk by
  // chunk. So, per chunk c, in pair order while the rows are evaluated, a contribution to a
  // particle that c owns is added at once (most of them: the chunks are slabs of cells), and
  // one to a particle that an earlier chunk d owns goes to buffer (c -> d), in order. After a
  // barrier, chunk d adds the buffers (c -> d) for c > d in chunk order. A reaction is kept as
  // its negation (f - F == f + (-F) exactly); a pair out of reach contributes nothing, as in the
  // serial loop. Every force is the serial loop's, bit for bit, on any number of threads.
  // (Until 2026-12-24 the owner was the chunk holding the particle's row, and a particle that
  // an earlier chunk contributes to had all its contributions deferred: twice as many.)
  template <bool kSlowOnly>
  void accumulate_on_threads(ParticleArrays& particles, const PeriodicImages& images, double time_s, double dt,
                             int threads) {
    const std::size_t chunk_count = chunks_.size();
    if (owners_stale_ || owner_chunks_ != chunk_count || owner_chunk_.size() != particles.size())
      build_owners(particles.size(), chunk_count);
    Vec3* f = particles.force.data();
    Vec3* torque = particles.torque.data();
    const std::uint32_t* owner_chunk = owner_chunk_.data();
    (void)threads;  // (without OpenMP)
    PieceQueues evaluation(chunk_count, threads), sums(chunk_count, threads);
    DEM_OMP(omp parallel num_threads(threads))
    {
      evaluation.run(current_thread(), [&](std::size_t chunk) {
        Deferred** cursor = &deferred_cursor_[chunk * chunk_count];
        for (std::size_t d = 0; d < chunk_count; ++d) cursor[d] = deferred_[chunk * chunk_count + d].entries.data();
        OwnedRows out{f, torque, owner_chunk, cursor, static_cast<std::uint32_t>(chunk)};
        const std::size_t first = chunk_row_[chunk], last = chunk_row_[chunk + 1];
        PairChunk& notes = chunks_[chunk];
        if (uniform_sizes_)
          pair_rows<kSlowOnly, true>(first, last, particles, images, time_s, dt, notes, out);
        else
          pair_rows<kSlowOnly, false>(first, last, particles, images, time_s, dt, notes, out);
        for (std::size_t d = 0; d < chunk_count; ++d) {
          DeferredBuffer& b = deferred_[chunk * chunk_count + d];
          b.used = static_cast<std::size_t>(cursor[d] - b.entries.data());
        }
      });
      DEM_OMP(omp barrier)  // every buffer is written
      sums.run(current_thread(), [&](std::size_t chunk) {
        for (std::size_t c = chunk + 1; c < chunk_count; ++c) {  // (c -> d) is empty for c <= d
          const DeferredBuffer& b = deferred_[c * chunk_count + chunk];
          for (std::size_t n = 0; n < b.used; ++n) {
            const Deferred& e = b.entries[n];
            f[e.particle] += e.force;
            if constexpr (kSlip) torque[e.particle] += Vec3(e.torque);
          }
        }
      });
    }
  }

  // A contribution to a particle's force (and torque) kept for after the pass.
  // (The torque only for a law with a slip part: 32 bytes instead of 56 without.)
  struct NoTorque {
    NoTorque() = default;
    NoTorque(const Vec3&) {}
  };
  struct Deferred {
    std::uint32_t particle;
    Vec3 force;
    [[no_unique_address]] std::conditional_t<kSlip, Vec3, NoTorque> torque;
  };
  // A buffer's entries are sized at build_owners() to the contributions the list can send
  // through it, so that the pair loop writes them through a cursor, with no call.
  struct alignas(64) DeferredBuffer {  // (a cache line of its own, as PairChunk)
    std::vector<Deferred> entries;
    std::size_t used = 0;
  };
  // Chunks of the list per thread (accumulate_on_threads).
  static constexpr std::size_t kChunksPerThread = 2;
  // The pair loop's output on chunk `chunk` (accumulate_on_threads).
  struct OwnedRows {
    Vec3* f;
    Vec3* torque;
    const std::uint32_t* owner_chunk;
    Deferred** cursor;  // cursor[d]: the next free entry of buffer (chunk -> d)
    std::uint32_t chunk;
    void add(std::uint32_t p, const Vec3& force, const Vec3& torque_p) {
      const std::uint32_t owner = owner_chunk[p];
      if (owner == chunk) {
        f[p] += force;
        if constexpr (kSlip) torque[p] += torque_p;
      } else {
        *cursor[owner]++ = Deferred{p, force, torque_p};
      }
    }
    void pair(std::uint32_t, std::uint32_t j, const PairOutput& o) { add(j, -o.force_i, o.torque_j); }
    void out_of_reach(std::uint32_t) {}
    void row(std::size_t, std::uint32_t i, const Vec3& force_sum, const Vec3& torque_sum) {
      add(i, force_sum, torque_sum);
    }
  };

  // The chunks of the list (chunk c: rows [chunk_row_[c], chunk_row_[c + 1]), starting at the
  // first row at or after pair c * pairs / chunks) and the particles' owner codes. Built at
  // the first evaluation on threads after an attach() (or a change of the thread count).
  void build_owners(std::size_t particle_count, std::size_t chunk_count) {
    const PairList& list = *list_;
    const std::size_t rows = list.row_count(), pairs = list.pair_count();
    chunk_row_.resize(chunk_count + 1);
    for (std::size_t c = 0; c <= chunk_count; ++c) {
      const std::size_t first_pair = pairs * c / chunk_count;
      chunk_row_[c] = static_cast<std::size_t>(
          std::lower_bound(list.row_begin.begin(), list.row_begin.end() - 1, first_pair) - list.row_begin.begin());
    }
    chunk_row_[chunk_count] = rows;
    // The owner of a particle: the first chunk that contributes to it (as its row or as a j).
    constexpr std::uint32_t kUnowned = 0xffffffffu;
    owner_chunk_.assign(particle_count, kUnowned);
    for (std::size_t c = 0; c < chunk_count; ++c) {
      const auto mine = static_cast<std::uint32_t>(c);
      for (std::size_t r = chunk_row_[c]; r < chunk_row_[c + 1]; ++r) {
        std::uint32_t& row_owner = owner_chunk_[list.row_particle[r]];
        if (row_owner == kUnowned) row_owner = mine;
        for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k) {
          std::uint32_t& owner = owner_chunk_[list.neighbor[k] & kNeighborIndexMask];
          if (owner == kUnowned) owner = mine;
        }
      }
    }
    // Each buffer (c -> d) sized to the contributions of c's rows to particles that an
    // earlier chunk d owns (OwnedRows::add).
    std::vector<std::size_t> sends(chunk_count * chunk_count, 0);
    for (std::size_t c = 0; c < chunk_count; ++c) {
      const auto mine = static_cast<std::uint32_t>(c);
      auto count = [&](std::uint32_t p) {
        const std::uint32_t owner = owner_chunk_[p];
        if (owner != mine) ++sends[c * chunk_count + owner];
      };
      for (std::size_t r = chunk_row_[c]; r < chunk_row_[c + 1]; ++r) {
        count(list.row_particle[r]);
        for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k)
          count(list.neighbor[k] & kNeighborIndexMask);
      }
    }
    deferred_.resize(chunk_count * chunk_count);
    deferred_cursor_.resize(chunk_count * chunk_count);
    for (std::size_t b = 0; b < sends.size(); ++b) {
      deferred_[b].entries.resize(sends[b]);
      deferred_[b].used = 0;
    }
    owner_chunks_ = chunk_count;
    owners_stale_ = false;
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
  // The evaluation on threads (accumulate_on_threads): scratch kept between evaluations.
  std::vector<PairChunk> chunks_;
  std::vector<std::size_t> chunk_row_;
  bool owners_stale_ = true;
  std::size_t owner_chunks_ = 0;
  std::vector<std::uint32_t> owner_chunk_;  // per particle: the first chunk that contributes to it
  std::vector<DeferredBuffer> deferred_;  // buffer (c -> d) at c * chunks + d
  std::vector<Deferred*> deferred_cursor_;  // the pair loop's cursors into deferred_, alike
};

}  // namespace dem
