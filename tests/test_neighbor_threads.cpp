// The neighbour build with threads (docs/performance.md, "Neighbour build with threads"): the
// pair lists built with 1, 2, 3 and 4 threads are the same row for row and entry for entry
// (the force sums follow the list order, so bit-identical runs for any thread count rest on
// this), and they hold exactly the pairs a brute-force O(N^2) search finds within reach.
// Beds: the paper's (16^3 lattice, after some steps) and a random polydisperse bed of two
// materials with a dense layer, a dilute gas above, a particle far above (the capped z grid)
// and particles outside the periodic box in x and y (wrapped by the build).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "dem/integrators/velocity_verlet.hpp"
#include "dem/neighbor/neighbor_search.hpp"
#include "dem/parallel/threads.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "listed_pairs.hpp"
#include "random_beds.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {

// Restores the process's thread count when a test case ends, however it ends, and lowers the
// loops' grain meanwhile, so that these beds (2201 and 4096 particles, not above the default
// grain) are built on the threads.
struct ThreadCountGuard {
  int saved = thread_count();
  ThreadCountGuard() { set_parallel_min_items(256); }
  ~ThreadCountGuard() {
    set_thread_count(saved);
    set_parallel_min_items(kDefaultParallelMinItems);
  }
  ThreadCountGuard(const ThreadCountGuard&) = delete;
  ThreadCountGuard& operator=(const ThreadCountGuard&) = delete;
};

// Every pair of particles, every one of the 9 images, against each class's reach
// (range + skin), with the positions the build left (x and y wrapped).
std::vector<PairKey> brute_force_pairs(const ParticleArrays& p, const NeighborSearchConfig& config) {
  const PeriodicImages images(config.x_length_m, config.y_length_m);
  std::vector<PairKey> pairs;
  for (std::uint32_t i = 0; i < p.size(); ++i) {
    for (std::uint32_t j = i + 1; j < p.size(); ++j) {
      const int c = config.class_of_materials[p.material[i] * config.material_count + p.material[j]];
      if (c < 0) continue;
      const double reach = config.class_range_m[static_cast<std::size_t>(c)] + config.skin_m;
      for (unsigned image = 0; image < 9; ++image)
        if (norm_squared(p.position[i] - (p.position[j] + images.shift[image])) < reach * reach)
          pairs.emplace_back(static_cast<std::size_t>(c), i, j, image);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

struct Built {
  ParticleArrays particles;  // as the build left them (wrapped)
  std::vector<PairList> lists;
  std::size_t cells = 0;
};

Built build_with(int threads, const ParticleArrays& particles, const NeighborSearchConfig& config) {
  set_thread_count(threads);
  Built b{particles, {}, 0};
  NeighborSearch search(config);
  search.build(b.particles, b.lists);
  b.cells = search.cell_count();
  CHECK(search.reference_positions() == b.particles.position);
  return b;
}

// The lists of 1, 2, 3 and 4 threads equal element by element; the 1-thread ones hold the
// brute force's pairs. Returns the pair count.
std::size_t check_thread_independence(const ParticleArrays& particles, const NeighborSearchConfig& config) {
  ThreadCountGuard guard;
  const Built one = build_with(1, particles, config);
  for (const int threads : {2, 3, 4}) {
    CAPTURE(threads);
    const Built many = build_with(threads, particles, config);
    CHECK(many.cells == one.cells);
    CHECK(many.particles.position == one.particles.position);
    REQUIRE(many.lists.size() == one.lists.size());
    for (std::size_t c = 0; c < one.lists.size(); ++c) {
      CAPTURE(c);
      CHECK(many.lists[c].row_particle == one.lists[c].row_particle);
      CHECK(many.lists[c].row_begin == one.lists[c].row_begin);
      CHECK(many.lists[c].neighbor == one.lists[c].neighbor);
    }
  }
  const std::vector<PairKey> listed = listed_pairs(one.lists);
  // Each pair once: no duplicates in the list.
  CHECK(std::adjacent_find(listed.begin(), listed.end()) == listed.end());
  // The same pairs as the brute force, exactly. A pair whose distance lay within a rounding
  // of its reach could be computed on either side of it by the two (they subtract the
  // positions in possibly opposite orders); the beds' distances are random or lattice
  // spacings, far from the reaches in units of the rounding, and a coincidence would show
  // here as a failure, not be hidden.
  CHECK(listed == brute_force_pairs(one.particles, config));
  std::size_t rows = 0;
  for (const PairList& list : one.lists) {
    rows += list.row_count();
    CHECK(list.pair_count() > 0);  // every class of both beds has pairs: each is exercised
    // Rows by i: no particle has two rows in one list.
    std::vector<std::uint32_t> row_particles = list.row_particle;
    std::sort(row_particles.begin(), row_particles.end());
    CHECK(std::adjacent_find(row_particles.begin(), row_particles.end()) == row_particles.end());
  }
  return listed.size();
}

// needs_rebuild and first_non_finite give the same answers with 1 and 4 threads.
void check_rebuild_checks(const ParticleArrays& particles, const NeighborSearchConfig& config) {
  ThreadCountGuard guard;
  for (const int threads : {1, 4}) {
    CAPTURE(threads);
    set_thread_count(threads);
    ParticleArrays p = particles;
    std::vector<PairList> lists;
    NeighborSearch search(config);
    CHECK(search.needs_rebuild(p));  // never built
    search.build(p, lists);
    CHECK_FALSE(search.needs_rebuild(p));
    const double half_skin = 0.5 * config.skin_m;
    const std::size_t last = p.size() - 1;
    p.position[last].z += 0.99 * half_skin;  // within skin/2 of the reference
    CHECK_FALSE(search.needs_rebuild(p));
    p.position[last].z += 0.02 * half_skin;  // beyond it
    CHECK(search.needs_rebuild(p));
    p.position[last].z = NAN;
    CHECK(search.needs_rebuild(p));
    CHECK(NeighborSearch::first_non_finite(p) == static_cast<std::int64_t>(last));
    p.velocity[p.size() / 3].x = INFINITY;
    CHECK(NeighborSearch::first_non_finite(p) == static_cast<std::int64_t>(p.size() / 3));
    p.velocity[p.size() / 3].x = 0.0;
    p.position[last].z = 0.0;
    CHECK(NeighborSearch::first_non_finite(p) == -1);
  }
}

// The random bed: a box 12 d x 10 d; 1800 particles in a dense layer 8 d deep, 400 in a
// dilute gas up to 60 d, one at 2000 d (its slab exceeds the z cap: the last layer absorbs
// the rest), and every 97th particle moved a box length or more outside in x or y; diameters
// 0.8-1.2 d; three materials and four pair classes (three_material_config, random_beds.hpp).
// Built as arrays, not through System, whose checks refuse the random overlaps; the
// neighbour search is what is tested.
struct RandomBed {
  ParticleArrays particles;
  NeighborSearchConfig config;
};

RandomBed random_polydisperse_bed() {
  RandomBed bed;
  bed.config = three_material_config(12.0 * kDiameter, 10.0 * kDiameter, 0.1 * kDiameter);
  const NeighborSearchConfig& c = bed.config;
  ParticleArrays& p = bed.particles;
  std::mt19937_64 rng(2026);
  auto add = [&](double z_low, double z_high) {
    p.id.push_back(static_cast<ParticleId>(p.size()));
    p.material.push_back(random_material(rng));
    p.position.push_back({unit_draw(rng) * c.x_length_m, unit_draw(rng) * c.y_length_m,
                          z_low + unit_draw(rng) * (z_high - z_low)});
    p.velocity.push_back({});
    p.radius.push_back(0.5 * kDiameter * (0.8 + 0.4 * unit_draw(rng)));
  };
  for (int k = 0; k < 1800; ++k) add(0.5 * kDiameter, 8.0 * kDiameter);
  for (int k = 0; k < 400; ++k) add(8.0 * kDiameter, 60.0 * kDiameter);
  add(2000.0 * kDiameter, 2000.0 * kDiameter);
  for (std::size_t k = 0; k < p.size(); k += 97) {
    Vec3& x = p.position[k];
    if (k % 2 == 0)
      x.x += (k % 3 == 0 ? -1.0 : 2.0) * c.x_length_m;
    else
      x.y -= 1.5 * c.y_length_m;
  }
  return bed;
}

}  // namespace

TEST_CASE("the paper's bed: the same pair lists for 1, 2, 3 and 4 threads, and the brute force's pairs") {
  const std::string source = std::getenv("DEM_SOURCE_DIR") ? std::getenv("DEM_SOURCE_DIR") : DEM_SOURCE_DIR;
  const Scene scene = load_scene_file(source + "/data/scenes/paper.toml", {});
  System sys(scene);
  REQUIRE(sys.particles().size() == 4096);
  const NeighborSearchConfig& config = sys.neighbor_search().config();
  REQUIRE(config.class_range_m.size() >= 2);  // bed-bed (linear) and agglomerate (JKR) classes
  // At t = 0 a simple cubic lattice of 16^3 at spacing d, periodic in x and y: every
  // particle's 6 nearest neighbours are within reach (range d + skin 0.1 d, a little more for
  // the JKR class) and the next ones, at sqrt(2) d, are not: 16^3 pairs along x, 16^3 along
  // y and 16^2 x 15 along z, 12032 in all.
  CHECK(check_thread_independence(sys.particles(), config) == 2 * 4096 + 256 * 15);
  // After 200 steps of the paper's step (the wall has moved 0.025 d, the agglomerate's bonds
  // pull) the lattice is no longer exact.
  VelocityVerlet verlet(sys.default_time_step());
  for (int s = 0; s < 200; ++s) verlet.step(sys);
  const std::size_t pairs = check_thread_independence(sys.particles(), config);
  MESSAGE("paper bed after 200 steps: " << pairs << " pairs");
  check_rebuild_checks(sys.particles(), config);
}

TEST_CASE("a random polydisperse bed: the same pair lists for 1, 2, 3 and 4 threads, and the brute force's pairs") {
  const RandomBed bed = random_polydisperse_bed();
  // Particles outside the box (every 97th): the build wraps them.
  REQUIRE(std::any_of(bed.particles.position.begin(), bed.particles.position.end(),
                      [&](const Vec3& x) { return x.x < 0.0; }));
  const std::size_t pairs = check_thread_independence(bed.particles, bed.config);
  MESSAGE("random bed: " << pairs << " pairs");
  CHECK(pairs > 1000);
  check_rebuild_checks(bed.particles, bed.config);
}
