// Neighbour lists whose reference positions move with the bed (NeighborSearch::recentre; the
// argument in dem/neighbor/neighbor_search.hpp): a bed that moves as a whole keeps its lists,
// and the lists stay complete. Checked against a brute-force O(N^2) search over the 9
// periodic images at every step, with 1 and 4 threads, and in a run of the paper's bed
// (every contact and every wall contact found through the lists and the wall's candidates).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "dem/forces/walls.hpp"
#include "dem/integrators/integrator.hpp"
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

// Restores the thread count and the loops' grain when a case ends (the grain lowered so that
// a 400-particle bed takes the threaded paths).
struct ThreadCountGuard {
  int saved = thread_count();
  ThreadCountGuard() { set_parallel_min_items(64); }
  ~ThreadCountGuard() {
    set_thread_count(saved);
    set_parallel_min_items(kDefaultParallelMinItems);
  }
  ThreadCountGuard(const ThreadCountGuard&) = delete;
  ThreadCountGuard& operator=(const ThreadCountGuard&) = delete;
};

// The pairs within their class's range (no skin) at the present positions, every image.
std::vector<PairKey> pairs_in_range(const ParticleArrays& p, const NeighborSearchConfig& config) {
  const PeriodicImages images(config.x_length_m, config.y_length_m);
  std::vector<PairKey> pairs;
  for (std::uint32_t i = 0; i < p.size(); ++i)
    for (std::uint32_t j = i + 1; j < p.size(); ++j) {
      const int c = config.class_of_materials[p.material[i] * config.material_count + p.material[j]];
      if (c < 0) continue;
      const double range = config.class_range_m[static_cast<std::size_t>(c)];
      for (unsigned image = 0; image < 9; ++image)
        if (norm_squared(p.position[i] - (p.position[j] + images.shift[image])) < range * range)
          pairs.emplace_back(static_cast<std::size_t>(c), i, j, image);
    }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

// How many pairs within range the lists miss.
std::size_t missing(const std::vector<PairKey>& listed, const std::vector<PairKey>& needed) {
  std::size_t count = 0;
  for (const PairKey& k : needed) count += !std::binary_search(listed.begin(), listed.end(), k);
  return count;
}

// 400 particles of three materials in a box 8 d x 8 d, 6 d deep; each with its own small
// constant velocity (up to 0.01 skin per step in each component) on top of the bed's common
// one (0.02, -0.01, 0.12 skin per step): 300 steps carry the bed 36 skins up and 6 to the
// side, and the particles up to 3 skins apart.
struct MovingBed {
  NeighborSearchConfig config;
  ParticleArrays particles;
  std::vector<Vec3> own_step;
  Vec3 common_step;
};

MovingBed moving_bed() {
  MovingBed bed;
  bed.config = three_material_config(8.0 * kDiameter, 8.0 * kDiameter, 0.1 * kDiameter);
  const double skin = bed.config.skin_m;
  std::mt19937_64 rng(1225);
  ParticleArrays& p = bed.particles;
  for (int k = 0; k < 400; ++k) {
    p.id.push_back(static_cast<ParticleId>(k));
    p.material.push_back(random_material(rng));
    p.position.push_back({unit_draw(rng) * bed.config.x_length_m, unit_draw(rng) * bed.config.y_length_m,
                          unit_draw(rng) * 6.0 * kDiameter});
    p.velocity.push_back({});
    p.radius.push_back(0.5 * kDiameter);
    bed.own_step.push_back({(2.0 * unit_draw(rng) - 1.0) * 0.01 * skin, (2.0 * unit_draw(rng) - 1.0) * 0.01 * skin,
                            (2.0 * unit_draw(rng) - 1.0) * 0.01 * skin});
  }
  bed.common_step = {0.02 * skin, -0.01 * skin, 0.12 * skin};
  return bed;
}

// Pairs closer than `contact` at the present positions (every pair, every image).
std::size_t touching_pairs(const ParticleArrays& p, const PeriodicImages& images, double contact) {
  std::size_t touching = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j)
      for (unsigned image = 0; image < 9; ++image)
        touching += norm_squared(p.position[i] - (p.position[j] + images.shift[image])) < contact * contact;
  return touching;
}

enum class Refresh { recentre_or_build, build_only, never };

struct Walk {
  std::vector<int> decisions;  // per step: 0 nothing due, 1 re-centred, 2 built
  std::uint64_t builds = 0, recentres = 0;
  std::size_t worst_missing = 0;  // the most pairs within range missing from the lists at a step
  std::vector<Vec3> reference;    // at the end
};

Walk walk(MovingBed bed, Refresh refresh, int threads) {
  set_thread_count(threads);
  NeighborSearch search(bed.config);
  std::vector<PairList> lists;
  search.build(bed.particles, lists);
  Walk w;
  for (int step = 0; step < 300; ++step) {
    for (std::size_t i = 0; i < bed.particles.size(); ++i) bed.particles.position[i] += bed.common_step + bed.own_step[i];
    int decision = 0;
    if (refresh != Refresh::never && search.needs_rebuild(bed.particles)) {
      if (refresh == Refresh::recentre_or_build && search.recentre(bed.particles)) {
        decision = 1;
        CHECK_FALSE(search.needs_rebuild(bed.particles));  // every particle near its new reference
      } else {
        search.build(bed.particles, lists);
        decision = 2;
      }
    }
    w.decisions.push_back(decision);
    w.worst_missing = std::max(w.worst_missing, missing(listed_pairs(lists), pairs_in_range(bed.particles, bed.config)));
  }
  w.builds = search.build_count();
  w.recentres = search.recentre_count();
  w.reference = search.reference_positions();
  return w;
}

}  // namespace

TEST_CASE("lists re-centred with a bed that moves as a whole stay complete, on 1 and 4 threads") {
  ThreadCountGuard guard;
  const MovingBed bed = moving_bed();
  const Walk recentred = walk(bed, Refresh::recentre_or_build, 1);
  const Walk built = walk(bed, Refresh::build_only, 1);
  const Walk stale = walk(bed, Refresh::never, 1);
  MESSAGE("300 steps: re-centring " << recentred.recentres << " times and building " << recentred.builds
                                    << " times; building only: " << built.builds << " builds; never refreshed: "
                                    << stale.worst_missing << " pairs within range missing at worst");
  // The brute force sees what stale lists miss (so the checks below can fail) ...
  CHECK(stale.worst_missing > 0);
  // ... and no pair within range is missing from the re-centred lists, at any step.
  CHECK(recentred.worst_missing == 0);
  CHECK(built.worst_missing == 0);
  // The common motion (0.12 skin per step) alone makes the build-only lists due every ~4
  // steps; the particles' relative motion (at most 0.01 skin per step per component, ~0.017
  // in all) reaches 3/4 of skin/2 from the box centre only after ~20 steps.
  CHECK(recentred.recentres > 20);
  CHECK(built.builds > 3 * recentred.builds);
  // The same decisions and the same reference positions, bit for bit, on 4 threads.
  const Walk four = walk(bed, Refresh::recentre_or_build, 4);
  CHECK(four.decisions == recentred.decisions);
  CHECK(four.reference == recentred.reference);
  CHECK(four.worst_missing == 0);
}

TEST_CASE("recentre keeps a translated bed's lists and refuses motion within the bed") {
  MovingBed bed = moving_bed();
  NeighborSearch search(bed.config);
  std::vector<PairList> lists;
  search.build(bed.particles, lists);
  const std::vector<Vec3> built_at = bed.particles.position;
  const double half_skin = 0.5 * bed.config.skin_m;
  // A translation by 3 skins: the lists are kept and every reference moves by it.
  const Vec3 translation{0.5 * half_skin, -2.0 * half_skin, 6.0 * half_skin};
  ParticleArrays moved = bed.particles;
  for (Vec3& x : moved.position) x += translation;
  REQUIRE(search.needs_rebuild(moved));
  REQUIRE(search.recentre(moved));
  CHECK_FALSE(search.needs_rebuild(moved));
  CHECK(search.build_count() == 1);
  REQUIRE(search.reference_shift().has_value());
  double worst = 0.0;
  for (std::size_t i = 0; i < moved.size(); ++i)
    worst = std::max(worst, norm(search.reference_positions()[i] - moved.position[i]));
  CHECK(worst < 1e-12 * half_skin);  // the shift is the translation up to rounding
  CHECK(search.build_positions() == built_at);
  // Two particles moved apart by 0.8 skin/2 each way (the box's centre stays): beyond 3/4 of
  // skin/2 from any one shift, refused, and nothing changes.
  ParticleArrays spread = moved;
  spread.position[10].z += 0.8 * half_skin;
  spread.position[20].z -= 0.8 * half_skin;
  const std::vector<Vec3> before = search.reference_positions();
  CHECK_FALSE(search.recentre(spread));
  CHECK(search.reference_positions() == before);
  // Within it (0.7 skin/2 each way): kept.
  spread.position[10].z -= 0.1 * half_skin;
  spread.position[20].z += 0.1 * half_skin;
  CHECK(search.recentre(spread));
  // A position that is not finite: refused.
  spread.position[5].x = NAN;
  CHECK_FALSE(search.recentre(spread));
  // A bed that drifted sideways by more than half a period: refused (a build wraps it).
  ParticleArrays sideways = bed.particles;
  for (Vec3& x : sideways.position) x.x += 0.51 * bed.config.x_length_m;
  CHECK_FALSE(search.recentre(sideways));
  for (Vec3& x : sideways.position) x.x -= 0.02 * bed.config.x_length_m;  // 0.49 periods
  CHECK(search.recentre(sideways));
  // One particle's reference set while shifted (an incremental update that does not re-bin
  // every particle after a re-centring) is refused; all of them clear the shift.
  CHECK_THROWS_AS(search.set_reference_position(0, sideways.position[0]), std::logic_error);
  search.set_reference_positions(sideways.position);
  CHECK_FALSE(search.reference_shift().has_value());
  search.set_reference_position(0, sideways.position[0]);
  // A build clears the shift.
  REQUIRE(search.recentre(moved));
  search.build(moved, lists);
  CHECK_FALSE(search.reference_shift().has_value());
  CHECK(search.reference_positions() == moved.position);
}

TEST_CASE("the paper's bed re-centres its lists as it is shaken, and no contact or wall contact is missed") {
  const std::string source = std::getenv("DEM_SOURCE_DIR") ? std::getenv("DEM_SOURCE_DIR") : DEM_SOURCE_DIR;
  // The paper's bed of 8 x 8 x 8 without cohesion (the linear law only: every contact is a
  // pair closer than d); its wall rises at up to 0.99 m/s and the bed moves with it.
  const Scene scene = load_scene_file(source + "/data/scenes/paper_no_cohesion.toml",
                                      {"particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4", "domain.y_length=8e-4"});
  System sys(scene);
  REQUIRE(sys.particles().size() == 512);
  REQUIRE(sys.bottom_wall() != nullptr);
  REQUIRE(sys.pair_terms().size() == 1);
  VelocityVerlet verlet(sys.default_time_step());
  const double contact = sys.pair_terms()[0]->contact_distance();
  const PeriodicImages& images = sys.images();
  std::size_t checked = 0, contacts_seen = 0, wall_contacts_seen = 0;
  for (int s = 1; s <= 3000; ++s) {
    verlet.step(sys);
    if (s % 10 != 0) continue;
    const ParticleArrays& p = sys.particles();
    // Every pair closer than the contact distance, by brute force, against the lists' count.
    const std::size_t touching = touching_pairs(p, images, contact);
    CHECK(sys.pair_terms()[0]->count_contacts(p, images) == touching);
    // Every particle below the wall's surface, against the wall's candidates.
    const double z_wall = sys.bottom_wall()->motion().position(sys.time());
    std::size_t on_wall = 0;
    for (std::size_t i = 0; i < p.size(); ++i) on_wall += p.position[i].z - p.radius[i] < z_wall;
    CHECK(sys.bottom_wall()->count_contacts(p, sys.time()) == on_wall);
    contacts_seen += touching;
    wall_contacts_seen += on_wall;
    ++checked;
  }
  const NeighborSearch& search = sys.neighbor_search();
  MESSAGE("paper bed 8^3, 3000 steps: " << search.build_count() << " builds, " << search.recentre_count()
                                        << " re-centrings; " << contacts_seen << " contacts and " << wall_contacts_seen
                                        << " wall contacts checked at " << checked << " steps");
  CHECK(search.recentre_count() > 0);
  CHECK(contacts_seen > 0);
  CHECK(wall_contacts_seen > 0);
}

namespace {

// The lattice (spacing d: no contact, so no relative motion) lifted until its lowest surface
// is 4 d (40 skins) above the wall's highest position and thrown down at 4 m/s: it falls as a
// whole until it meets the rising wall (after ~7600 steps). No particle is a wall candidate
// of the first build: only the re-centrings' re-selections can find the wall contacts. The
// state is checked after every `chunk` base steps (the hybrid's free particles are on their
// paths only at the ends of its intervals); `kind`: "fixed" or "hybrid" (incremental lists).
void falling_bed(const std::string& kind, int chunk) {
  const std::string source = std::getenv("DEM_SOURCE_DIR") ? std::getenv("DEM_SOURCE_DIR") : DEM_SOURCE_DIR;
  const Scene scene =
      load_scene_file(source + "/data/scenes/paper_no_cohesion.toml",
                      {"particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4", "domain.y_length=8e-4", "integrator.kind=" + kind});
  System sys(scene);
  REQUIRE(sys.bottom_wall() != nullptr);
  std::vector<Vec3> x = sys.particles().position, v(x.size(), Vec3{0.0, 0.0, -4.0});
  double lowest = INFINITY;
  for (std::size_t i = 0; i < x.size(); ++i) lowest = std::min(lowest, x[i].z - sys.particles().radius[i]);
  const double lift = sys.bottom_wall()->motion().highest_position() + 4.0 * kDiameter - lowest;
  for (Vec3& p : x) p.z += lift;
  sys.set_particle_state(x, v, 0.0);
  const auto integrator = make_integrator(scene, sys);
  REQUIRE(sys.bottom_wall()->candidates().empty());
  const std::uint64_t builds_at_start = sys.neighbor_search().build_count();
  std::uint64_t builds_before_wall = 0, recentres_before_wall = 0;
  const double dt = sys.default_time_step();
  const double contact = sys.pair_terms()[0]->contact_distance();
  const PeriodicImages& images = sys.images();
  std::size_t wall_contacts_seen = 0, steps_to_wall = 0;
  for (int s = chunk; s <= 9000; s += chunk) {
    integrator->advance_to(sys, static_cast<double>(s) * dt, ~std::uint64_t{0});
    const ParticleArrays& p = sys.particles();
    const double z_wall = sys.bottom_wall()->motion().position(sys.time());
    std::size_t on_wall = 0;
    for (std::size_t i = 0; i < p.size(); ++i) on_wall += p.position[i].z - p.radius[i] < z_wall;
    CHECK(sys.bottom_wall()->count_contacts(p, sys.time()) == on_wall);
    if (on_wall > 0 && steps_to_wall == 0) {
      steps_to_wall = static_cast<std::size_t>(s);
      builds_before_wall = sys.neighbor_search().build_count() - builds_at_start;
      recentres_before_wall = sys.neighbor_search().recentre_count();
    }
    wall_contacts_seen += on_wall;
    if (s % 100 == 0) CHECK(sys.pair_terms()[0]->count_contacts(p, images) == touching_pairs(p, images, contact));
  }
  const NeighborSearch& search = sys.neighbor_search();
  const std::uint64_t builds = search.build_count() - builds_at_start;
  MESSAGE("falling 8^3 bed, " << kind << ", 9000 steps: wall reached after " << steps_to_wall << " steps, with "
                              << builds_before_wall << " builds and " << recentres_before_wall
                              << " re-centrings; in all " << builds << " builds, " << search.recentre_count()
                              << " re-centrings; " << wall_contacts_seen << " wall contacts checked");
  CHECK(steps_to_wall > 0);
  CHECK(wall_contacts_seen > 0);
  // The fall (~35 skins) is all common motion: re-centrings (one per skin/2), no build until
  // the bed meets the wall.
  CHECK(builds_before_wall == 0);
  CHECK(recentres_before_wall > 50);
  CHECK(builds > 0);  // the bed deforms on the wall: its relative motion forces builds
}

}  // namespace

TEST_CASE("a bed falling as a whole onto the wall is re-centred, not rebuilt, and meets the wall through its candidates") {
  falling_bed("fixed", 1);
}

TEST_CASE("the same with the hybrid's incremental lists, checked at the ends of its intervals") {
  falling_bed("hybrid", 64);
}
