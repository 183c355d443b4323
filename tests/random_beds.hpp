#pragma once
// Pieces of the random particle sets the neighbour-search tests build directly as arrays
// (not through System, whose checks refuse random overlaps): a uniform draw, the three
// materials' pair classes and a random material.
#include <cstdint>
#include <random>

#include "dem/neighbor/neighbor_search.hpp"
#include "scene_builders.hpp"

namespace dem::test {

// A double uniform in [0, 1) from the top 53 bits of one draw.
inline double unit_draw(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Three materials and four pair classes of different ranges (the cohesive pair's longer, as
// JKR's, 1.3 d); materials 1 and 2 and two particles of material 2 do not interact (class
// -1). The reaches are the largest pair's at diameters up to 1.2 d.
inline NeighborSearchConfig three_material_config(double x_length_m, double y_length_m, double skin_m) {
  NeighborSearchConfig c;
  c.x_length_m = x_length_m;
  c.y_length_m = y_length_m;
  c.skin_m = skin_m;
  c.material_count = 3;
  c.class_of_materials = {0, 1, 3,     // material 0 with 0, 1, 2
                          1, 2, -1,    // material 1 with 0, 1, 2
                          3, -1, -1};  // material 2 with 0, 1, 2
  c.class_range_m = {1.2 * kDiameter, 1.2 * kDiameter, 1.3 * kDiameter, 1.2 * kDiameter};
  return c;
}

// Material 0 with probability 3/4, 1 with 1/6, 2 with 1/12.
inline std::uint32_t random_material(std::mt19937_64& rng) {
  const std::uint64_t kind = rng() % 12;
  return kind < 9 ? 0u : kind < 11 ? 1u : 2u;
}

}  // namespace dem::test
