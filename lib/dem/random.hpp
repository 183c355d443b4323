#pragma once
// A small, fully specified pseudo-random generator (SplitMix64; Steele, Lea & Flood 2014),
// so that a scene's random placement is the same on every platform and library version
// (std:: distributions are not). Used only when building scenes.
#include <cmath>
#include <cstdint>
#include <numbers>

#include "dem/vec3.hpp"

namespace dem {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1): the top 53 bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // A uniformly distributed unit vector (Archimedes: z uniform in [-1, 1], azimuth uniform).
  Vec3 unit_vector() {
    const double z = uniform(-1.0, 1.0);
    const double phi = 2.0 * std::numbers::pi * uniform();
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
  }

 private:
  std::uint64_t state_;
};

}  // namespace dem
