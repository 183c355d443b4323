#pragma once
// Particle order (docs/scene.md, neighbor.reorder; docs/performance.md, "Particle ordering
// (issue 11)"). The engine may permute its particle arrays at a neighbour rebuild, into the
// order of the cells the build bins them into, so that particles near in space are near in
// memory and the pair loop's reads of x[j], v[j] and writes of f[j] stay in cache in a bed
// that mixes. Everything keyed by engine index is permuted with the arrays; what the user sees
// is in particle-id order (ParticleArrays::id), whatever the engine's order.
//
// A permutation is held both ways: new index k holds the particle that was at old_of_new[k],
// and the particle at old index i is now at new_of_old[i].
#include <cstdint>
#include <span>
#include <vector>

namespace dem {

struct ParticleOrder {
  std::vector<std::uint32_t> old_of_new;
  std::vector<std::uint32_t> new_of_old;

  // From old_of_new (a permutation of 0 .. n-1).
  static ParticleOrder from_old_of_new(std::span<const std::uint32_t> old_of_new) {
    ParticleOrder order;
    order.old_of_new.assign(old_of_new.begin(), old_of_new.end());
    order.new_of_old.resize(old_of_new.size());
    for (std::size_t k = 0; k < old_of_new.size(); ++k) order.new_of_old[old_of_new[k]] = static_cast<std::uint32_t>(k);
    return order;
  }
  std::size_t size() const { return old_of_new.size(); }
  bool identity() const {
    for (std::size_t k = 0; k < old_of_new.size(); ++k)
      if (old_of_new[k] != k) return false;
    return true;
  }

  // a[k] := a_old[old_of_new[k]] for an array with one entry per particle (an empty array,
  // one the scene does not need, stays empty).
  template <class T>
  void permute(std::vector<T>& a) const {
    if (a.empty()) return;
    std::vector<T> permuted(a.size());
    for (std::size_t k = 0; k < old_of_new.size(); ++k) permuted[k] = a[old_of_new[k]];
    a.swap(permuted);
  }
  // Each entry, a particle index, mapped to its new index (the list keeps its order).
  void remap(std::vector<std::uint32_t>& indices) const {
    for (std::uint32_t& i : indices) i = new_of_old[i];
  }
  std::uint32_t new_index(std::uint32_t old_index) const { return new_of_old[old_index]; }
};

// What holds state keyed by engine index besides the System (the integrators' per-particle
// arrays, which may be live across the rebuild inside a step): told of each permutation.
class ParticleOrderListener {
 public:
  virtual void particles_reordered(const ParticleOrder& order) = 0;

 protected:
  ~ParticleOrderListener() = default;
};

}  // namespace dem
