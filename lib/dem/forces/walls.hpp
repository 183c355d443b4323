#pragma once
// Walls: the smooth bottom wall, moved by a prescribed WallMotion (wall_motion.hpp), and the
// reflective top wall.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/forces/wall_motion.hpp"
#include "dem/particles.hpp"

namespace dem {

// A smooth plane below the particles. Contact: the linear spring on the overlap
// R - (z - z_w), with the dashpot acting on v_z - v_w (none for the elastic wall: the
// paper's wall is perfectly elastic). Only particles that can reach the wall before the
// next neighbour rebuild are checked.
class BottomWall {
 public:
  // The law's contact distance is unused: the wall's contact distance is each particle's radius.
  BottomWall(std::unique_ptr<const WallMotion> motion, LinearSpringDashpot law) : motion_(std::move(motion)), law_(law) {}

  const WallMotion& motion() const { return *motion_; }
  const LinearSpringDashpot& law() const { return law_; }

  // Particles whose surface is within `skin` of the wall's highest position (of all, or of
  // the listed ones).
  void select_candidates(const ParticleArrays& particles, double skin_m, const std::vector<std::uint32_t>* among = nullptr) {
    candidates_.clear();
    const double reach = motion_->highest_position() + skin_m;
    auto consider = [&](std::size_t i) {
      if (particles.position[i].z - particles.radius[i] < reach) candidates_.push_back(static_cast<std::uint32_t>(i));
    };
    if (among) {
      for (const std::uint32_t i : *among) consider(i);
    } else {
      for (std::size_t i = 0; i < particles.size(); ++i) consider(i);
    }
  }

  // Adds the wall forces at time t; remembers the largest overlap (numerical-trouble check).
  void accumulate(ParticleArrays& particles, double time_s) {
    const double z_wall = motion_->position(time_s);
    const double v_wall = motion_->velocity(time_s);
    worst_overlap_m_ = 0.0;
    double total = 0.0;
    for (const std::uint32_t i : candidates_) {
      const double overlap = particles.radius[i] - (particles.position[i].z - z_wall);
      if (overlap <= 0.0) continue;
      const double normal_velocity = particles.velocity[i].z - v_wall;  // > 0 separating
      const double f = law_.normal_force(overlap, normal_velocity);
      particles.force[i].z += f;
      total += f;
      if (overlap > worst_overlap_m_) {
        worst_overlap_m_ = overlap;
        worst_particle_ = i;
      }
    }
    power_w_ = total * v_wall;
  }
  // Power the wall delivered to the particles at the last accumulate (W).
  double power() const { return power_w_; }

  std::size_t count_contacts(const ParticleArrays& particles, double time_s) const {
    const double z_wall = motion_->position(time_s);
    std::size_t n = 0;
    for (const std::uint32_t i : candidates_) n += particles.radius[i] - (particles.position[i].z - z_wall) > 0.0;
    return n;
  }
  double potential_energy(const ParticleArrays& particles, double time_s) const {
    const double z_wall = motion_->position(time_s);
    double e = 0.0;
    for (const std::uint32_t i : candidates_) {
      const double overlap = particles.radius[i] - (particles.position[i].z - z_wall);
      e += law_.potential_energy(overlap);
    }
    return e;
  }
  double worst_overlap() const { return worst_overlap_m_; }
  std::uint32_t worst_particle() const { return worst_particle_; }
  std::size_t candidate_count() const { return candidates_.size(); }

 private:
  std::unique_ptr<const WallMotion> motion_;  // never null
  LinearSpringDashpot law_;
  std::vector<std::uint32_t> candidates_;
  double worst_overlap_m_ = 0.0;
  std::uint32_t worst_particle_ = 0;
  double power_w_ = 0.0;
};

// A reflective plane at z_top (LAMMPS fix wall/reflect): a particle whose surface has
// crossed it is mirrored back and its vertical velocity reversed.
class TopWall {
 public:
  explicit TopWall(double z_m) : z_(z_m) {}
  double z() const { return z_; }

  void select_candidates(const ParticleArrays& particles, double skin_m, const std::vector<std::uint32_t>* among = nullptr) {
    candidates_.clear();
    auto consider = [&](std::size_t i) {
      if (particles.position[i].z + particles.radius[i] > z_ - skin_m) candidates_.push_back(static_cast<std::uint32_t>(i));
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

 private:
  double z_;
  std::vector<std::uint32_t> candidates_;
};

}  // namespace dem
