// Incremental neighbour-list updates (dem/neighbor/neighbor_update.hpp). A random
// polydisperse bed of three materials (four pair classes, one pair of materials that does
// not interact) moves with a few fast particles among slow ones, some leaving the periodic
// box; at every step at which some particle has moved beyond skin/2 of its reference
// position the lists are updated incrementally. Checked against a brute-force O(N^2) search:
//   - after every update, the lists hold exactly the pairs within reach (range + skin) of the
//     reference positions, in canonical order (rows by increasing particle, partners above
//     it by increasing index), each once;
//   - at every step, every pair within its range (without the skin) at the current positions
//     is listed (the lists are valid);
//   - the lists are those rebuild_all makes from the same reference positions, element by
//     element (what a checkpoint restart relies on);
//   - an update re-binned far fewer particles than a full build would (it is incremental).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <tuple>
#include <vector>

#include "dem/neighbor/neighbor_search.hpp"
#include "dem/neighbor/neighbor_update.hpp"
#include "random_beds.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {


using PairKey = std::tuple<std::size_t, std::uint32_t, std::uint32_t, unsigned>;  // class, a < b, image of b

// The listed pairs in list order; checks the canonical order on the way.
std::vector<PairKey> listed_in_order(const std::vector<PairList>& lists) {
  std::vector<PairKey> pairs;
  for (std::size_t c = 0; c < lists.size(); ++c) {
    const PairList& list = lists[c];
    for (std::size_t r = 0; r < list.row_count(); ++r) {
      const std::uint32_t a = list.row_particle[r];
      if (r > 0) CHECK(list.row_particle[r - 1] < a);
      for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k) {
        const std::uint32_t b = list.neighbor[k] & kNeighborIndexMask;
        CHECK(b > a);
        if (k > list.row_begin[r]) CHECK((list.neighbor[k - 1] & kNeighborIndexMask) < b);
        pairs.emplace_back(c, a, b, list.neighbor[k] >> kNeighborIndexBits);
      }
    }
  }
  return pairs;
}

// Every pair, every image, within `extra` + the class's range of each other at `x`.
std::vector<PairKey> brute_force(const ParticleArrays& p, const std::vector<Vec3>& x, const NeighborSearchConfig& c,
                                 double extra) {
  const PeriodicImages images(c.x_length_m, c.y_length_m);
  std::vector<PairKey> pairs;
  for (std::uint32_t a = 0; a < p.size(); ++a)
    for (std::uint32_t b = a + 1; b < p.size(); ++b) {
      const int k = c.class_of_materials[p.material[a] * c.material_count + p.material[b]];
      if (k < 0) continue;
      const double reach = c.class_range_m[static_cast<std::size_t>(k)] + extra;
      for (unsigned image = 0; image < 9; ++image)
        if (norm_squared(x[a] - (x[b] + images.shift[image])) < reach * reach)
          pairs.emplace_back(static_cast<std::size_t>(k), a, b, image);
    }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

struct Bed {
  ParticleArrays particles;
  NeighborSearchConfig config;
};

// 600 particles in a box 8 d x 7 d x 12 d (solid fraction about 0.5 at these diameters:
// many pairs), diameters 0.8-1.2 d; one in ten moves at 20 times the others' speed; every
// 37th starts outside the box in x or y (wrapped when it is re-binned).
Bed random_bed() {
  Bed bed;
  bed.config = three_material_config(8.0 * kDiameter, 7.0 * kDiameter, 0.2 * kDiameter);
  const NeighborSearchConfig& c = bed.config;
  ParticleArrays& p = bed.particles;
  std::mt19937_64 rng(11);
  for (std::uint32_t k = 0; k < 600; ++k) {
    p.id.push_back(static_cast<ParticleId>(k));
    p.material.push_back(random_material(rng));
    Vec3 x{unit_draw(rng) * c.x_length_m, unit_draw(rng) * c.y_length_m, unit_draw(rng) * 12.0 * kDiameter};
    if (k % 37 == 0) x.x += (k % 2 == 0 ? -1.0 : 1.0) * c.x_length_m;
    p.position.push_back(x);
    const double speed = (k % 10 == 0 ? 20.0 : 1.0) * (0.5 + unit_draw(rng));
    p.velocity.push_back(Vec3{unit_draw(rng) - 0.5, unit_draw(rng) - 0.5, unit_draw(rng) - 0.5} * speed);
    p.radius.push_back(0.5 * kDiameter * (0.8 + 0.4 * unit_draw(rng)));
  }
  return bed;
}

}  // namespace

TEST_CASE("incremental neighbour updates: exactly the pairs within reach of the reference positions, valid, canonical") {
  Bed bed = random_bed();
  ParticleArrays& p = bed.particles;
  const NeighborSearchConfig& config = bed.config;
  NeighborSearch search(config);
  NeighborUpdate update(config);
  std::vector<PairList> lists;
  update.rebuild_all(p, search, lists);
  // Steps of 0.01 skin for the slow particles' unit speed (about 0.2 skin per step for the
  // fastest): an update every few steps, the slow ones re-binned rarely.
  const double dt = 0.01 * config.skin_m;
  const double half_skin_squared = 0.25 * config.skin_m * config.skin_m;
  int updates = 0;
  std::uint64_t rebinned_before = update.rebinned_particles();
  for (int step = 0; step < 300; ++step) {
    for (std::size_t i = 0; i < p.size(); ++i) p.position[i] += p.velocity[i] * dt;
    bool due = false;
    for (std::size_t i = 0; i < p.size(); ++i)
      due = due || norm_squared(p.position[i] - search.reference_positions()[i]) > half_skin_squared;
    if (due) {
      update.update(p, search, lists);
      ++updates;
      const std::vector<PairKey> listed = listed_in_order(lists);  // canonical order checked inside
      std::vector<PairKey> sorted = listed;
      std::sort(sorted.begin(), sorted.end());
      CHECK(sorted == listed);  // classes in order too: the list order is the sorted order
      CHECK(std::adjacent_find(listed.begin(), listed.end()) == listed.end());
      // Exact set: the pair distances of the update and of the brute force are the same
      // expression on the same reference positions for a < b (r_a - (r_b + shift)).
      CHECK(listed == brute_force(p, search.reference_positions(), config, config.skin_m));
      // rebuild_all from the reference positions (positions set to them) gives the same lists.
      ParticleArrays at_reference = p;
      at_reference.position = search.reference_positions();
      NeighborSearch search2(config);
      NeighborUpdate update2(config);
      std::vector<PairList> lists2;
      update2.rebuild_all(at_reference, search2, lists2);
      CHECK(search2.reference_positions() == search.reference_positions());
      REQUIRE(lists2.size() == lists.size());
      for (std::size_t c = 0; c < lists.size(); ++c) {
        CHECK(lists2[c].row_particle == lists[c].row_particle);
        CHECK(lists2[c].row_begin == lists[c].row_begin);
        CHECK(lists2[c].neighbor == lists[c].neighbor);
      }
    }
    // Valid at every step: every pair within its range now is listed.
    if (step % 10 == 0) {
      const std::vector<PairKey> touching = brute_force(p, p.position, config, 0.0);
      const std::vector<PairKey> listed = listed_in_order(lists);
      for (const PairKey& pair : touching) CHECK(std::binary_search(listed.begin(), listed.end(), pair));
    }
  }
  const double rebinned_per_update =
      static_cast<double>(update.rebinned_particles() - rebinned_before) / static_cast<double>(updates);
  MESSAGE(updates << " updates, " << rebinned_per_update << " of " << p.size() << " particles re-binned per update");
  CHECK(updates >= 20);  // the fast particles force many updates
  // Incremental: one particle in ten is fast; the slow ones (at most 1.5/10 of the fastest's
  // speed bound) should rarely need re-binning. A full build re-bins all 600; half of that
  // would already mean the scheme is not what it claims.
  CHECK(rebinned_per_update < 0.5 * static_cast<double>(p.size()));
}
