#pragma once
// A half neighbour list (each pair once) in compressed rows: row r holds particle
// row_particle[r] and its neighbours neighbor[row_begin[r] .. row_begin[r+1]). Only
// particles with at least one neighbour have a row, so a list that holds a few pairs
// (the agglomerate's) costs only those pairs to traverse.
//
// Each neighbour entry packs the index j (low 28 bits) and the periodic image of j
// (high 4 bits, see PeriodicImages): the pair vector is r_i - (r_j + image_shift).
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "dem/vec3.hpp"

namespace dem {

constexpr unsigned kNeighborIndexBits = 28;
constexpr std::uint32_t kNeighborIndexMask = (1u << kNeighborIndexBits) - 1u;
constexpr std::uint32_t kMaxParticles = kNeighborIndexMask;

// The 9 image shifts of a box periodic in x and y: code = (sx + 1) + 3 (sy + 1),
// shift = (sx L_x, sy L_y, 0); code 4 is the particle itself.
struct PeriodicImages {
  std::array<Vec3, 9> shift{};
  PeriodicImages() = default;
  PeriodicImages(double x_length, double y_length) {
    for (int sy = -1; sy <= 1; ++sy)
      for (int sx = -1; sx <= 1; ++sx) shift[code(sx, sy)] = {sx * x_length, sy * y_length, 0.0};
  }
  static constexpr unsigned code(int sx, int sy) { return static_cast<unsigned>((sx + 1) + 3 * (sy + 1)); }
};

struct PairList {
  std::vector<std::uint32_t> row_particle;
  std::vector<std::uint32_t> row_begin{0};
  std::vector<std::uint32_t> neighbor;

  void clear() {
    row_particle.clear();
    row_begin.assign(1, 0);
    neighbor.clear();
  }
  // Pairs must be added grouped by i (all pairs of one i consecutively).
  void add(std::uint32_t i, std::uint32_t j, unsigned image_code) {
    if (row_particle.empty() || row_particle.back() != i) {
      row_particle.push_back(i);
      row_begin.push_back(row_begin.back());
    }
    neighbor.push_back(j | (static_cast<std::uint32_t>(image_code) << kNeighborIndexBits));
    ++row_begin.back();
  }
  std::size_t pair_count() const { return neighbor.size(); }
  std::size_t row_count() const { return row_particle.size(); }
};

// One pair of a list as a traversal sees it.
struct ListedPair {
  std::uint32_t k;   // the pair's index in the list (for per-pair state)
  std::uint32_t i;   // particle indices
  std::uint32_t j;
  unsigned image;    // periodic image code of j (PeriodicImages)
  Vec3 d;            // r_i - (r_j + image shift)
};

// Visits every pair of rows [first_row, last_row) of a list: the one traversal of a pair
// list; the force loops, the integrators' pair scans and the restricted lists all build on it.
template <class Body>
inline void for_each_listed_pair_in_rows(const PairList& list, std::size_t first_row, std::size_t last_row,
                                         const Vec3* position, const PeriodicImages& images, Body&& body) {
  for (std::size_t r = first_row; r < last_row; ++r) {
    const std::uint32_t i = list.row_particle[r];
    const Vec3 xi = position[i];
    const std::uint32_t end = list.row_begin[r + 1];
    for (std::uint32_t k = list.row_begin[r]; k < end; ++k) {
      const std::uint32_t code = list.neighbor[k];
      const std::uint32_t j = code & kNeighborIndexMask;
      const unsigned image = code >> kNeighborIndexBits;
      body(ListedPair{k, i, j, image, xi - (position[j] + images.shift[image])});
    }
  }
}

// Visits every pair of a list.
template <class Body>
inline void for_each_listed_pair(const PairList& list, const Vec3* position, const PeriodicImages& images, Body&& body) {
  for_each_listed_pair_in_rows(list, 0, list.row_count(), position, images, std::forward<Body>(body));
}

}  // namespace dem
