#pragma once
// Walls: the bottom wall, moved by a prescribed WallMotion (wall_motion.hpp), with a contact
// law, and the reflective top wall.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "dem/contact/contact_law.hpp"
#include "dem/forces/wall_motion.hpp"
#include "dem/parallel/parallel_for.hpp"
#include "dem/particle_order.hpp"
#include "dem/particles.hpp"
#include "dem/state_record.hpp"

namespace dem {

// A plane below the particles, moving along z. Contact: a composed contact law
// (dem/contact/contact_law.hpp) on the overlap R - (z - z_w), with the normal n = +z, the
// relative velocity v - v_w e_z and the wall's side of the contact at rest in rotation
// (R* = R, m* = m). The paper's wall is a smooth, perfectly elastic linear spring. Only
// particles that can reach the wall before the next neighbour rebuild are checked.
class BottomWall {
 public:
  explicit BottomWall(std::unique_ptr<const WallMotion> motion) : motion_(std::move(motion)) {}
  virtual ~BottomWall() = default;

  const WallMotion& motion() const { return *motion_; }
  virtual std::string law_name() const = 0;
  virtual bool needs_rotation() const = 0;

  // The particles (of all, or of the listed ones) whose surface is within `skin` of the wall's
  // highest position, at their positions, or at `at` (the neighbour lists' reference
  // positions, NeighborSearch::recentre) when given.
  void select_candidates(const ParticleArrays& particles, double skin_m, const std::vector<std::uint32_t>* among = nullptr,
                         const std::vector<Vec3>* at = nullptr) {
    candidates_.clear();
    const double reach = motion_->highest_position() + skin_m;
    const std::vector<Vec3>& x = at ? *at : particles.position;
    auto consider = [&](std::size_t i) {
      if (x[i].z - particles.radius[i] < reach) candidates_.push_back(static_cast<std::uint32_t>(i));
    };
    if (among) {
      for (const std::uint32_t i : *among) consider(i);
    } else {
      for (std::size_t i = 0; i < particles.size(); ++i) consider(i);
    }
  }

  // Adds the wall forces (and torques) at time t; remembers the largest overlap
  // (numerical-trouble check) and the power delivered.
  virtual void accumulate(ParticleArrays& particles, double time_s) = 0;
  // Power the wall delivered to the particles at the last accumulate (W).
  double power() const { return power_w_; }

  std::size_t count_contacts(const ParticleArrays& particles, double time_s) const {
    const double z_wall = motion_->position(time_s);
    std::size_t n = 0;
    for (const std::uint32_t i : candidates_) n += particles.radius[i] - (particles.position[i].z - z_wall) > 0.0;
    return n;
  }
  virtual double potential_energy(const ParticleArrays& particles, double time_s) const = 0;
  double worst_overlap() const { return worst_overlap_m_; }
  std::uint32_t worst_particle() const { return worst_particle_; }
  std::size_t candidate_count() const { return candidates_.size(); }
  // The particles reflect() looks at (those within a skin of the plane at the last selection).
  const std::vector<std::uint32_t>& candidates() const { return candidates_; }
  // Checkpoints: the contacts' tangential and rolling histories (entries `prefix`_*).
  virtual void save_history(StateRecord& record, const std::string& prefix, const ParticleArrays& particles) const = 0;
  // Restores them onto the particles by id (`particles`: the engine's current order).
  virtual void load_history(const StateRecord& record, const std::string& prefix, const ParticleArrays& particles) = 0;
  // The per-particle histories follow a permutation of the particle arrays; the candidates are
  // selected anew after it (select_candidates).
  virtual void permute(const ParticleOrder& order) = 0;

 protected:
  std::unique_ptr<const WallMotion> motion_;
  std::vector<std::uint32_t> candidates_;
  double worst_overlap_m_ = 0.0;
  std::uint32_t worst_particle_ = 0;
  double power_w_ = 0.0;
};

// The wall with law `Law` (a ContactLaw): one law per material (the particle's material and
// the wall's), rescaled to a particle's own size and mass when its material is polydisperse.
template <class Law>
class BottomWallOf final : public BottomWall {
 public:
  using Normal = typename Law::Normal;
  static constexpr bool kSlip = Law::kNeedsSlip;

  // laws[m]: the law against a particle of material m with the material's nominal size;
  // uniform[m]: every particle of material m has that size.
  BottomWallOf(std::unique_ptr<const WallMotion> motion, std::vector<Law> laws, std::vector<bool> uniform,
               std::size_t particle_count)
      : BottomWall(std::move(motion)), laws_(std::move(laws)), uniform_(std::move(uniform)) {
    if constexpr (kSlip) {
      tangential_.resize(particle_count);
      rolling_.resize(particle_count);
    } else {
      (void)particle_count;
    }
  }
  std::string law_name() const override { return Law::name(); }
  bool needs_rotation() const override { return kSlip; }

  // Each particle's wall force depends on that particle alone: the candidates are split
  // into fixed blocks of kSumBlock, worked on by the threads; the power's sum and the worst
  // overlap (the first candidate of the largest, as one loop with '>' finds it) are taken
  // per block in candidate order, then over the blocks in block order: the same bits on any
  // number of threads (docs/performance.md, "Threads").
  // A candidate costs a few nanoseconds when it does not touch the wall (most of them): the
  // loop goes to the threads from 16 blocks on, so that the paper's bed (4 blocks) does not
  // start a team for a microsecond of work (docs/performance.md, "Scaling, fourth round").
  static constexpr std::size_t kWallMinBlocks = 16;
  void accumulate(ParticleArrays& particles, double time_s) override {
    const double z_wall = motion_->position(time_s);
    const double v_wall = motion_->velocity(time_s);
    double dt = 0.0;
    if constexpr (kSlip) {
      dt = std::max(0.0, time_s - last_time_s_);
      last_time_s_ = time_s;
    }
    const std::size_t n = candidates_.size();
    const std::size_t blocks = (n + kSumBlock - 1) / kSumBlock;
    blocks_.resize(blocks);
    parallel_for(blocks, [&](std::size_t b) {
      WallBlock& block = blocks_[b];
      block = {};
      const std::size_t end = std::min(n, (b + 1) * kSumBlock);
      for (std::size_t q = b * kSumBlock; q < end; ++q) {
        const std::uint32_t i = candidates_[q];
        const double overlap = particles.radius[i] - (particles.position[i].z - z_wall);
        if (overlap <= 0.0) {
          if constexpr (kSlip) {
            tangential_[i] = {};
            rolling_[i] = {};
          }
          continue;
        }
        with_law_of(i, particles, [&](const Law& law) {
          block.total_force_n += contact(law, i, overlap, v_wall, dt, particles);
        });
        if (overlap > block.worst_overlap_m) {
          block.worst_overlap_m = overlap;
          block.worst_particle = i;
        }
      }
    }, std::max(kWallMinBlocks, parallel_min_blocks()));
    worst_overlap_m_ = 0.0;
    double total = 0.0;
    for (std::size_t b = 0; b < blocks; ++b) {
      total = b == 0 ? blocks_[b].total_force_n : total + blocks_[b].total_force_n;
      if (blocks_[b].worst_overlap_m > worst_overlap_m_) {
        worst_overlap_m_ = blocks_[b].worst_overlap_m;
        worst_particle_ = blocks_[b].worst_particle;
      }
    }
    power_w_ = total * v_wall;
  }

  double potential_energy(const ParticleArrays& particles, double time_s) const override {
    const double z_wall = motion_->position(time_s);
    double e = 0.0;
    for (const std::uint32_t i : candidates_) {
      const double overlap = particles.radius[i] - (particles.position[i].z - z_wall);
      with_law_of(i, particles, [&](const Law& law) { e += law.normal.potential_energy(overlap); });
    }
    return e;
  }

  void save_history(StateRecord& record, const std::string& prefix, const ParticleArrays& particles) const override {
    if constexpr (kSlip) {
      std::vector<std::uint32_t> id;
      std::vector<Vec3> tangential, rolling;
      for (std::size_t i = 0; i < tangential_.size(); ++i) {
        const Vec3 t = displacement_of(tangential_[i]), r = displacement_of(rolling_[i]);
        if (t == Vec3{} && r == Vec3{}) continue;
        id.push_back(particles.id[i]);
        tangential.push_back(t);
        rolling.push_back(r);
      }
      record.set(prefix + "_id", std::move(id), "1", "particle id of each wall contact with a history");
      record.set(prefix + "_tangential", std::move(tangential), "m", "tangential spring displacement");
      record.set(prefix + "_rolling", std::move(rolling), "m", "rolling spring displacement");
      record.set(prefix + "_time", last_time_s_, "s", "time of the wall's last evaluation");
    } else {
      (void)record, (void)prefix, (void)particles;
    }
  }
  void load_history(const StateRecord& record, const std::string& prefix, const ParticleArrays& particles) override {
    if constexpr (kSlip) {
      std::vector<std::uint32_t> index_of(particles.size());
      for (std::size_t i = 0; i < particles.size(); ++i) index_of[particles.id[i]] = static_cast<std::uint32_t>(i);
      const auto& id = record.get<std::vector<std::uint32_t>>(prefix + "_id");
      const auto& tangential = record.get<std::vector<Vec3>>(prefix + "_tangential");
      const auto& rolling = record.get<std::vector<Vec3>>(prefix + "_rolling");
      if (tangential.size() != id.size() || rolling.size() != id.size())
        throw std::runtime_error("checkpoint: wall contact histories of unequal lengths");
      std::fill(tangential_.begin(), tangential_.end(), typename Law::Tangential::History{});
      std::fill(rolling_.begin(), rolling_.end(), typename Law::Rolling::History{});
      for (std::size_t q = 0; q < id.size(); ++q) {
        if (id[q] >= tangential_.size()) throw std::runtime_error("checkpoint: wall contact of an unknown particle");
        set_displacement(tangential_[index_of[id[q]]], tangential[q]);
        set_displacement(rolling_[index_of[id[q]]], rolling[q]);
      }
      last_time_s_ = record.real(prefix + "_time");
    } else {
      (void)record, (void)prefix, (void)particles;
    }
  }
  void permute(const ParticleOrder& order) override {
    if constexpr (kSlip) {
      order.permute(tangential_);
      order.permute(rolling_);
    } else {
      (void)order;
    }
  }

 private:
  // body(law) with the law for particle i: its material's, rescaled when the material is
  // polydisperse (a copy on the stack: the threads share nothing).
  template <class Body>
  void with_law_of(std::uint32_t i, const ParticleArrays& particles, Body&& body) const {
    const std::uint32_t m = particles.material[i];
    if (uniform_[m]) {
      body(laws_[m]);
    } else {
      const Law law = laws_[m].rescaled({particles.radius[i], particles.radius[i], 1.0 / particles.inverse_mass[i]});
      body(law);
    }
  }
  // Particle i's contact with the wall at overlap > 0: adds its force (and torque); returns
  // the normal force (for the wall's power).
  double contact(const Law& law, std::uint32_t i, double overlap, double v_wall, double dt,
                 ParticleArrays& particles) {
    (void)dt;
    const double normal_velocity = particles.velocity[i].z - v_wall;  // > 0 separating
    typename Normal::History no_history{};
    const NormalForce nf = law.normal.evaluate(no_history, overlap, normal_velocity);
    const double f = nf.normal_force_n;
    particles.force[i].z += f;
    if constexpr (kSlip) {
      ContactGeometry g;
      g.normal = {0.0, 0.0, 1.0};
      g.overlap_m = overlap;
      g.normal_velocity_m_per_s = normal_velocity;
      g.lever_i_m = particles.radius[i];
      g.scales = {particles.radius[i], particles.radius[i], 1.0 / particles.inverse_mass[i]};
      add_slip_geometry(g, particles.velocity[i] - Vec3{0.0, 0.0, v_wall}, particles.angular_velocity[i], Vec3{});
      ContactForce cf;
      law.add_slip(tangential_[i], rolling_[i], g, nf, dt, cf);
      particles.force[i] += cf.force_i;
      particles.torque[i] += cf.torque_i;
    }
    return f;
  }
  // One block's share of an accumulate.
  struct WallBlock {
    double total_force_n = 0.0;
    double worst_overlap_m = 0.0;
    std::uint32_t worst_particle = 0;
  };
  template <class H>
  static Vec3 displacement_of(const H& h) {
    if constexpr (std::is_empty_v<H>) { (void)h; return {}; } else return h.displacement;
  }
  template <class H>
  static void set_displacement(H& h, const Vec3& x) {
    if constexpr (std::is_empty_v<H>) { (void)h, (void)x; } else h.displacement = x;
  }

  std::vector<Law> laws_;
  std::vector<bool> uniform_;
  std::vector<WallBlock> blocks_;
  std::vector<typename Law::Tangential::History> tangential_;
  std::vector<typename Law::Rolling::History> rolling_;
  double last_time_s_ = 0.0;
};

// A reflective plane at z_top (LAMMPS fix wall/reflect): a particle whose surface has
// crossed it is mirrored back and its vertical velocity reversed.
class TopWall {
 public:
  explicit TopWall(double z_m) : z_(z_m) {}
  double z() const { return z_; }

  // As BottomWall::select_candidates.
  void select_candidates(const ParticleArrays& particles, double skin_m, const std::vector<std::uint32_t>* among = nullptr,
                         const std::vector<Vec3>* at = nullptr) {
    candidates_.clear();
    const std::vector<Vec3>& x = at ? *at : particles.position;
    auto consider = [&](std::size_t i) {
      if (x[i].z + particles.radius[i] > z_ - skin_m) candidates_.push_back(static_cast<std::uint32_t>(i));
    };
    if (among) {
      for (const std::uint32_t i : *among) consider(i);
    } else {
      for (std::size_t i = 0; i < particles.size(); ++i) consider(i);
    }
  }
  // Returns whether any particle was reflected.
  bool reflect(ParticleArrays& particles) const {
    bool any = false;
    for (const std::uint32_t i : candidates_) {
      Vec3& x = particles.position[i];
      const double highest = z_ - particles.radius[i];
      if (x.z > highest) {
        x.z = 2.0 * highest - x.z;
        particles.velocity[i].z = -std::abs(particles.velocity[i].z);
        any = true;
      }
    }
    return any;
  }
  std::size_t candidate_count() const { return candidates_.size(); }
  // The particles reflect() looks at (those within a skin of the plane at the last selection).
  const std::vector<std::uint32_t>& candidates() const { return candidates_; }

 private:
  double z_;
  std::vector<std::uint32_t> candidates_;
};

}  // namespace dem
