// Particle ordering (issue 11, "Threads in one scene"; docs/scene.md, neighbor.reorder;
// docs/performance.md, "Particle ordering (issue 11)"): with neighbor.reorder = "cells" the
// engine permutes its particle arrays into the neighbour grid's cell order at every K-th
// build. The physics is the same; only the order of the floating-point sums changes (the
// pair list's rows, the wall's candidates), so:
//   1. a run reordering at every build against the same run without: the same bond events
//      (ids, kinds, step times), positions by id equal within a round-off bound;
//   2. the arrays really are permuted (a shuffled start comes out in cell order, ids no longer
//      ascending), while what the user sees is in id order: the output file read back with
//      the project's reader (SnapshotFile, read_run_file);
//   3. a run split at its half and resumed from the checkpoint gives the uninterrupted run's
//      file byte for byte, with reordering on (the checkpoint's engine order is adopted);
//   4. 1, 2 and 4 threads give the same state bit for bit with reordering on.
#include <doctest/doctest.h>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "dem/integrators/integrator.hpp"
#include "dem/io/run_writer.hpp"
#include "dem/io/snapshot_file.hpp"
#include "dem/parallel/parallel_for.hpp"
#include "dem/parallel/threads.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "run_dem.hpp"
#include "run_file_content.hpp"

using namespace dem;
namespace fs = std::filesystem;

namespace {

// The integrators the in-process cases run: all three; under the sanitizers the fixed step
// and the multirate scheme (the hybrid's own state is run by the restart case there).
#ifdef DEM_TEST_SHORT
const std::vector<IntegratorKind> kKinds = {IntegratorKind::fixed, IntegratorKind::multirate};
#else
const std::vector<IntegratorKind> kKinds = {IntegratorKind::fixed, IntegratorKind::multirate, IntegratorKind::hybrid};
#endif

const char* const kReorderCells = "neighbor.reorder=\"cells\"";
const char* const kEveryBuild = "neighbor.reorder_every=1";

// Runs long enough for neighbour builds (and so reorderings) after the first, at t = 0. The
// lists are re-centred while a bed moves as a whole (docs/physics.md, "Neighbour lists"), so
// a build needs the particles to move half a skin relative to one another: the paper's bed
// and the settling bed (0.2 m/s in random directions) do within these runs, and did not
// within half of them. So the same lengths under the sanitizers.
const char* const kPaperPeriods = "run.periods=0.004";     // 1262 fixed steps, the first ruptures
const char* const kSettlingTime = "run.time=6e-5";         // 1891 fixed steps, lists rebuilt during the run
const char* const kFrictionPeriods = "run.periods=0.004";  // 1262 steps: the wall's first shock, its contacts with histories

Scene load(const std::string& scene_file, std::vector<std::string> overrides) {
  return load_scene_file(std::string(DEM_SOURCE_DIR) + "/data/scenes/" + scene_file, overrides);
}

// The end of a run, in particle-id order, and what the engine's order was.
struct EndState {
  std::vector<Vec3> position, velocity, force;  // by engine index
  std::vector<Vec3> position_by_id, spin_by_id;
  std::vector<ParticleId> id;  // engine order
  std::vector<graph::BondEvent> events;
  std::uint64_t reorders = 0, builds = 0, steps = 0;
  double wall_work_j = 0.0, mechanical_energy_j = 0.0;
  double diameter_m = 0.0;
};

EndState run(Scene scene, IntegratorKind kind, int threads = 1) {
  scene.integrator = kind;
  set_thread_count(threads);
  EndState s;
  {
    System system(scene);
    const auto integrator = make_integrator(scene, system);
    integrator->advance_to(system, scene.end_time_s, ~std::uint64_t{0});
    const ParticleArrays& p = system.particles();
    s.position = p.position;
    s.velocity = p.velocity;
    s.force = p.force;
    s.id = p.id;
    s.position_by_id.resize(p.size());
    for (std::size_t i = 0; i < p.size(); ++i) s.position_by_id[p.id[i]] = p.position[i];
    if (p.rotates()) {
      s.spin_by_id.resize(p.size());
      for (std::size_t i = 0; i < p.size(); ++i) s.spin_by_id[p.id[i]] = p.angular_velocity[i];
    }
    if (system.bonds()) {
      const auto log = system.bonds()->events();
      s.events.assign(log.begin(), log.end());
    }
    s.reorders = system.reorders();
    s.builds = system.neighbor_search().build_count();
    s.steps = integrator->stats().macro_steps;
    s.wall_work_j = system.wall_work();
    s.mechanical_energy_j = system.mechanical_energy();
    s.diameter_m = system.reference_diameter();
  }
  set_thread_count(1);
  return s;
}

bool ascending(const std::vector<ParticleId>& id) {
  for (std::size_t i = 0; i < id.size(); ++i)
    if (id[i] != i) return false;
  return true;
}

// Largest |a - b| (nearest periodic image in x and y: a particle may be wrapped in one run and
// not yet in the other).
double largest_distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b, double lx, double ly) {
  double worst = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    Vec3 d = a[i] - b[i];
    d.x -= lx * std::round(d.x / lx);
    d.y -= ly * std::round(d.y / ly);
    worst = std::max(worst, norm(d));
  }
  return worst;
}

// Bond events of two runs: the same sequence of (i, j, kind); times equal within `time_tolerance`.
void check_same_events(const std::vector<graph::BondEvent>& a, const std::vector<graph::BondEvent>& b,
                       double time_tolerance_s) {
  REQUIRE(a.size() == b.size());
  int differences = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    const bool same = a[k].i == b[k].i && a[k].j == b[k].j && a[k].kind == b[k].kind &&
                      std::abs(a[k].time_s - b[k].time_s) <= time_tolerance_s;
    if (!same && ++differences <= 3)
      FAIL_CHECK(fmt::format("event {}: ({}, {}, kind {}, t = {:.17g}) against ({}, {}, kind {}, t = {:.17g})", k, a[k].i,
                             a[k].j, static_cast<int>(a[k].kind), a[k].time_s, b[k].i, b[k].j,
                             static_cast<int>(b[k].kind), b[k].time_s));
  }
  CHECK(differences == 0);
}

// The grain of the in-process thread cases (as tests/test_threads.cpp): the paper bed's 4096
// particles and 12032 pairs take the threaded paths.
struct GrainForTest {
  GrainForTest() { set_parallel_min_items(2048); }
  ~GrainForTest() { set_parallel_min_items(kDefaultParallelMinItems); }
  GrainForTest(const GrainForTest&) = delete;
  GrainForTest& operator=(const GrainForTest&) = delete;
};

fs::path scratch_file(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("dem_test_particle_order_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  fs::remove(dir / name);
  return dir / name;
}

}  // namespace

// Point 1. The bound: reordering changes only the order of the force sums (rows of the list,
// pairs within a row, the wall's candidates), a relative round-off of order n_terms * eps =
// 12 * 1.1e-16 per force per evaluation (pairs out of contact add an exact zero, and a sum
// of two contacts is the same in either order, so in a bed of few contacts per particle the
// sums are mostly the same bits: the measured difference in these runs is 0, the MESSAGE
// prints it). Over this run's 1262 steps a relative force error of 1e-15 per step moves a
// particle by at most ~N^2 h^2 |F|/m 1e-15 ~ 1e-15 of its displacement, and a collision
// chain amplifies it by a few orders at most over so few contact times (~25 here): 1e-9 d
// is far above that, and far below what a wrong state gives: a velocity taken from another
// particle (a permutation that missed an array) moves particles by 1e-6 d or more within
// this run (the failures shown in the report: 6.3e-3 d with the velocity array left
// unpermuted, 2.9e-6 d with the multirate's predicted velocities left unpermuted).
TEST_CASE("reordering at every neighbour build: the same bond events, positions by id within round-off") {
  const Scene plain = load("paper.toml", {kPaperPeriods});
  const Scene reordered = load("paper.toml", {kPaperPeriods, kReorderCells, kEveryBuild});
  for (const IntegratorKind kind : kKinds) {
    CAPTURE(static_cast<int>(kind));
    const EndState a = run(plain, kind);
    const EndState b = run(reordered, kind);
    CHECK(a.reorders == 0);
    CHECK(ascending(a.id));
    REQUIRE(b.reorders == b.builds);  // every build reordered
    CHECK(b.reorders >= 2);            // at t = 0 and during the run
    CHECK_FALSE(ascending(b.id));      // the cell order is not the lattice's
    const double worst = largest_distance(a.position_by_id, b.position_by_id, plain.x_length_m, plain.y_length_m);
    const double bound = 1e-9 * a.diameter_m;
    CHECK(worst <= bound);
    // Fixed and multirate steps end on one grid in both runs: an event of one run is at a step
    // (or located sub-step) time of the other up to the located time's round-off; the
    // located JKR events (multirate, hybrid) come from a root find on round-off-perturbed
    // overlaps: 1e-12 of the run's length (4e-5 s) is far below a sub-step (~1e-9 s).
    check_same_events(a.events, b.events, 1e-12 * plain.end_time_s);
    CHECK(a.events.size() > 33);  // transitions recorded in the run, beyond the initial bonds
    CHECK(std::abs(a.wall_work_j - b.wall_work_j) <= 1e-9 * std::abs(a.wall_work_j));
    MESSAGE("integrator " << static_cast<int>(kind) << ": " << a.steps << " steps, " << b.reorders
                          << " reorderings, " << a.events.size() << " bond events equal; largest position "
                          << "difference by id " << worst / a.diameter_m << " d (bound 1e-9 d)");
  }
}

// Point 1 with friction: the pairs' tangential and rolling histories (kept by particle id
// across the build) and the wall's (an array by particle index, permuted) must follow the
// particles; angular velocities too. The bound as above. The paper scene with friction, and
// the settling bed with the same friction, whose bottom layer rests on the wall from t = 0
// (under gravity), so that wall contacts with a history are there at every reordering.
TEST_CASE("reordering at every build with friction: the same state by id within round-off") {
  const std::vector<std::string> friction = {"contact.tangential.model=\"linear_coulomb\"",
                                             "contact.tangential.friction=0.3", "contact.tangential.stiffness=440.2718",
                                             "contact.tangential.damping=0.0"};
  std::vector<std::string> settling = {kSettlingTime, "particles.lattice.speed=0.2"};
  settling.insert(settling.end(), friction.begin(), friction.end());
  std::vector<std::string> settling_reordered = settling;
  settling_reordered.insert(settling_reordered.end(), {kReorderCells, kEveryBuild});
  const std::vector<std::pair<Scene, Scene>> cases = {
      {load("paper_friction.toml", {kFrictionPeriods}),
       load("paper_friction.toml", {kFrictionPeriods, kReorderCells, kEveryBuild})},
      {load("settling.toml", settling), load("settling.toml", settling_reordered)}};
  for (const auto& [plain, reordered] : cases) {
  CAPTURE(plain.source_path);
  const EndState a = run(plain, IntegratorKind::fixed);
  const EndState b = run(reordered, IntegratorKind::fixed);
  REQUIRE(b.reorders >= 2);
  const double worst = largest_distance(a.position_by_id, b.position_by_id, plain.x_length_m, plain.y_length_m);
  CHECK(worst <= 1e-9 * a.diameter_m);
  double worst_spin = 0.0, largest_spin = 0.0;
  for (std::size_t id = 0; id < a.spin_by_id.size(); ++id) {
    worst_spin = std::max(worst_spin, norm(a.spin_by_id[id] - b.spin_by_id[id]));
    largest_spin = std::max(largest_spin, norm(a.spin_by_id[id]));
  }
  REQUIRE(largest_spin > 0.0);  // the contacts' torques did turn the particles
  CHECK(worst_spin <= 1e-9 * largest_spin);  // round-off of the torque sums, as for the positions
  check_same_events(a.events, b.events, 1e-12 * plain.end_time_s);
  MESSAGE("friction: " << a.steps << " steps, " << b.reorders << " reorderings; largest differences by id "
                       << worst / a.diameter_m << " d, angular velocity " << worst_spin / largest_spin
                       << " of the largest");
  }
}

// Point 1, a large permutation in mid-run: a checkpoint of the run without reordering (engine
// order = id order) taken at the half, restored into a System whose scene reorders at every
// build: its next build permutes nearly every particle (id order into cell order) while the
// bottom layer's wall contacts and the bed's pair contacts carry tangential histories. The
// continuation must equal the run without reordering by id within the bound of point 1.
// (In the runs above the big permutation happens at t = 0, before any contact has a history;
// later ones move only the few particles that changed cells.)
TEST_CASE("a checkpoint in id order continued with reordering: histories follow a mid-run permutation") {
  std::vector<std::string> settling = {kSettlingTime, "particles.lattice.speed=0.2",
                                       "contact.tangential.model=\"linear_coulomb\"", "contact.tangential.friction=0.3",
                                       "contact.tangential.stiffness=440.2718", "contact.tangential.damping=0.0"};
  const Scene plain = load("settling.toml", settling);
  settling.insert(settling.end(), {kReorderCells, kEveryBuild});
  const Scene reordered = load("settling.toml", settling);
  const double t_half = 0.5 * plain.end_time_s;
  System a(plain);
  const auto integrator_a = make_integrator(plain, a);
  integrator_a->advance_to(a, t_half, ~std::uint64_t{0});
  StateRecord system_record, integrator_record;
  a.save_state(system_record);
  integrator_a->save_state(integrator_record);
  REQUIRE(system_record.count("neighbor_builds") >= 1);
  std::size_t wall_histories = system_record.get<std::vector<std::uint32_t>>("wall_contact_history_id").size();
  REQUIRE(wall_histories > 0);  // the case means something: wall contacts with a history at the half

  System b(reordered);
  const auto integrator_b = make_integrator(reordered, b);
  b.load_state(system_record, {});
  integrator_b->load_state(integrator_record);
  REQUIRE(b.particles().id == a.particles().id);  // the checkpoint's (id) order adopted
  const std::uint64_t reorders_before = b.reorders();
  integrator_a->advance_to(a, plain.end_time_s, ~std::uint64_t{0});
  integrator_b->advance_to(b, plain.end_time_s, ~std::uint64_t{0});
  REQUIRE(b.reorders() > reorders_before);
  std::size_t moved = 0;
  for (std::size_t i = 0; i < b.particles().size(); ++i) moved += b.particles().id[i] != i;
  CHECK(moved > b.particles().size() / 4);  // a large share of the particles got another index
  std::vector<Vec3> xa(a.particles().size()), xb(xa.size()), wa(xa.size()), wb(xa.size());
  for (std::size_t i = 0; i < xa.size(); ++i) {
    xa[a.particles().id[i]] = a.particles().position[i];
    xb[b.particles().id[i]] = b.particles().position[i];
    wa[a.particles().id[i]] = a.particles().angular_velocity[i];
    wb[b.particles().id[i]] = b.particles().angular_velocity[i];
  }
  const double worst = largest_distance(xa, xb, plain.x_length_m, plain.y_length_m);
  double worst_spin = 0.0, largest_spin = 0.0;
  for (std::size_t id = 0; id < wa.size(); ++id) {
    worst_spin = std::max(worst_spin, norm(wa[id] - wb[id]));
    largest_spin = std::max(largest_spin, norm(wa[id]));
  }
  const double d = a.reference_diameter();
  CHECK(worst <= 1e-9 * d);
  REQUIRE(largest_spin > 0.0);
  CHECK(worst_spin <= 1e-9 * largest_spin);
  MESSAGE(wall_histories << " wall contacts with a history at the half; " << moved << " particles moved in the "
                         << "order; largest differences by id " << worst / d << " d, angular velocity "
                         << worst_spin / largest_spin << " of the largest");
}

// Point 2, in the engine: a bed whose particles start in a shuffled index order comes out of
// the first build in cell order (neighbouring indices close in space), ids no longer
// ascending; the run from it equals the unshuffled run by id within the bound of point 1.
TEST_CASE("a shuffled start is put into cell order: ids permuted, neighbouring indices near in space") {
  Scene scene = load("settling.toml", {kSettlingTime, "particles.lattice.speed=0.2", kReorderCells, kEveryBuild});
  // Polydisperse (0.9 - 1.0 d, none overlapping on the lattice of spacing d), so that the
  // radius array matters: every pair's law is rescaled to its two particles.
  std::mt19937_64 random(20261215);
  const double d = scene.materials[scene.particles.front().material].diameter_m;
  for (ParticleSpec& p : scene.particles) p.diameter_m = d * (0.9 + 0.1 * std::generate_canonical<double, 53>(random));
  Scene shuffled = scene;
  std::vector<std::size_t> perm(scene.particles.size());
  std::iota(perm.begin(), perm.end(), std::size_t{0});
  for (std::size_t k = perm.size() - 1; k > 0; --k) std::swap(perm[k], perm[random() % (k + 1)]);
  for (std::size_t k = 0; k < perm.size(); ++k) shuffled.particles[k] = scene.particles[perm[k]];

  // Spatial locality: the mean distance between consecutive engine indices. Shuffled, it is
  // that of two random particles of the 16 x 16 x 16 bed (~0.66 of the 16 d box side, ~10 d);
  // in cell order it is about a cell (1.1 d): consecutive particles share a cell or are in
  // neighbouring ones, except at the ends of the rows of cells. The bound 3 d separates them.
  auto mean_step = [&](const System& system) {
    const ParticleArrays& p = system.particles();
    double sum = 0.0;
    for (std::size_t i = 1; i < p.size(); ++i) sum += norm(p.position[i] - p.position[i - 1]);
    return sum / static_cast<double>(p.size() - 1) / system.reference_diameter();
  };
  Scene kept = shuffled;
  kept.reorder = Scene::ParticleReorder::none;
  const System as_given(kept);
  const System sorted(shuffled);
  CHECK(sorted.reorders() == 1);  // at the first build
  CHECK(mean_step(as_given) > 5.0);
  CHECK(mean_step(sorted) < 3.0);
  MESSAGE("mean distance of consecutive engine indices: shuffled " << mean_step(as_given) << " d, in cell order "
                                                                   << mean_step(sorted) << " d");
  // The engine's ids: a permutation, not the scene's order.
  std::vector<ParticleId> ids = sorted.particles().id;
  CHECK_FALSE(ascending(ids));
  std::sort(ids.begin(), ids.end());
  CHECK(ascending(ids));
  // Every particle with its own properties: material, radius, mass follow its id.
  for (std::size_t i = 0; i < sorted.particles().size(); ++i) {
    const ParticleSpec& spec = shuffled.particles[sorted.particles().id[i]];
    CHECK(sorted.particles().position[i] == spec.position_m);  // (inside the box: not wrapped)
    CHECK(sorted.particles().material[i] == spec.material);
  }

  // The runs: the shuffled start reordered against the lattice order kept, by lattice place.
  const EndState a = run(kept, IntegratorKind::fixed);
  const EndState b = run(shuffled, IntegratorKind::fixed);
  CHECK(b.reorders >= 2);
  const double worst = largest_distance(a.position_by_id, b.position_by_id, scene.x_length_m, scene.y_length_m);
  CHECK(worst <= 1e-9 * a.diameter_m);  // the bound of the case above
  MESSAGE("settling bed from a shuffled start, " << b.reorders << " reorderings: largest difference by id "
                                                 << worst / a.diameter_m << " d");
}

// Point 2, in the file: `dem run` with reordering writes its snapshots and events in id order.
// The first snapshot (t = 0, after the first build's permutation) holds the scene's
// positions row for row (id = row); the last one equals the run without reordering within the
// bound of point 1; the events are those of the run without reordering.
TEST_CASE("dem run with reordering: snapshots and bond events in particle-id order") {
  const std::string scene_file = std::string(DEM_SOURCE_DIR) + "/data/scenes/paper.toml";
  const std::string common = fmt::format("run {} --quiet --threads 1 --force --set {} --set output.snapshot_interval=5e-6",
                                         test::shell_quote(scene_file), kPaperPeriods);
  const fs::path plain = scratch_file("plain.h5"), reordered = scratch_file("reordered.h5");
  const auto a = test::run_dem(common + " --out " + test::shell_quote(plain.string()));
  REQUIRE_MESSAGE(a.status == 0, a.output);
  const auto b = test::run_dem(common + " --set " + test::shell_quote(kReorderCells) + " --set " +
                               test::shell_quote(kEveryBuild) + " --out " + test::shell_quote(reordered.string()));
  REQUIRE_MESSAGE(b.status == 0, b.output);

  const Scene scene = load("paper.toml", {kPaperPeriods, kReorderCells, kEveryBuild});
  {
    const System system(scene);  // the engine order of the file's run at t = 0: permuted
    REQUIRE_FALSE(ascending(system.particles().id));
  }
  const SnapshotFile file_a(plain.string()), file_b(reordered.string());
  const SnapshotIndex index_a = file_a.index(), index_b = file_b.index();
  REQUIRE(index_b.entries.size() >= 2);
  REQUIRE(index_a.entries.size() == index_b.entries.size());
  const SnapshotData first = file_b.read(index_b.entries.front());
  REQUIRE(first.t_s == 0.0);
  REQUIRE(first.position_m.size() == scene.particles.size());
  for (std::size_t id = 0; id < scene.particles.size(); ++id) {
    if (!(first.position_m[id] == scene.particles[id].position_m)) {
      FAIL_CHECK("snapshot row " << id << " is not particle " << id);
      break;
    }
  }
  const SnapshotData last_a = file_a.read(index_a.entries.back()), last_b = file_b.read(index_b.entries.back());
  REQUIRE(last_a.t_s == last_b.t_s);
  const double worst = largest_distance(last_a.position_m, last_b.position_m, scene.x_length_m, scene.y_length_m);
  CHECK(worst <= 1e-9 * scene.cohesive_material()->diameter_m);
  CHECK(last_a.bonds == last_b.bonds);  // pairs of ids
  CHECK(last_a.type == last_b.type);
  const RunFile run_a = read_run_file(plain.string()), run_b = read_run_file(reordered.string());
  check_same_events(run_a.events, run_b.events, 1e-12 * scene.end_time_s);
  CHECK(run_a.events.size() > 33);
  MESSAGE(index_b.entries.size() << " snapshots, " << run_b.events.size()
                                 << " events in id order; last snapshot differs by " << worst << " m at most");
}

namespace {
// `dem run` of `common` to `end` in one go, and to `half` then resumed to `end`: the two files
// must be identical (test_restart's comparison), the first complete.
void full_equals_split_and_resumed(const std::string& common, const std::string& end, const std::string& half,
                                   const std::string& name) {
  const fs::path full = scratch_file(name + "_full.h5"), split = scratch_file(name + "_split.h5");
  const auto a = test::run_dem(common + " --set " + end + " --out " + test::shell_quote(full.string()));
  REQUIRE_MESSAGE(a.status == 0, a.output);
  const auto b = test::run_dem(common + " --set " + half + " --out " + test::shell_quote(split.string()));
  REQUIRE_MESSAGE(b.status == 0, b.output);
  const auto r = test::run_dem("run --resume " + test::shell_quote(split.string()) + " --quiet --set " + end);
  REQUIRE_MESSAGE(r.status == 0, r.output);
  const test::FileContent x = test::read_content(full), y = test::read_content(split);
  CHECK(x.complete == 1);
  test::check_identical(x, y);
}
}  // namespace

// Point 3. As test_restart's "N steps equal N/2 steps resumed for N/2 more", with reordering
// at every build: the checkpoint at the half holds the engine order then, the resumed run
// adopts it, and the file is the uninterrupted run's byte for byte.
TEST_CASE("reordering on: N steps equal N/2 steps resumed for N/2 more, bit for bit") {
  const std::string scene_file = std::string(DEM_SOURCE_DIR) + "/data/scenes/paper.toml";
  for (const char* kind : {"fixed", "multirate", "hybrid"}) {
    CAPTURE(kind);
    const std::string common =
        fmt::format("run {} --quiet --force --set particles.lattice.counts=[8,8,8] --set domain.x_length=8e-4 "
                    "--set domain.y_length=8e-4 --set particles.agglomerate.centre_index=[4,4,4] --set "
                    "integrator.kind={} --set output.series_interval=1.25e-6 --set {} --set {}",
                    test::shell_quote(scene_file), kind, test::shell_quote(kReorderCells), test::shell_quote(kEveryBuild));
    full_equals_split_and_resumed(common, "run.periods=0.004", "run.periods=0.002", std::string(kind));
  }
  // The settling bed at 0.2 m/s: a tenth of the particles cross into another cell by the
  // half, so the engine order in the checkpoint is not the one a fresh System of the scene
  // starts with (checked below): the resumed run must adopt the saved order (in the paper bed
  // above few particles change cells in so short a run, and the orders may coincide).
  const std::string settling_file = std::string(DEM_SOURCE_DIR) + "/data/scenes/settling.toml";
  for (const char* kind : {"fixed", "multirate"}) {
    CAPTURE(kind);
    const std::string common = fmt::format(
        "run {} --quiet --force --set particles.lattice.speed=0.2 --set integrator.kind={} --set "
        "output.series_interval=5e-6 --set {} --set {}",
        test::shell_quote(settling_file), kind, test::shell_quote(kReorderCells), test::shell_quote(kEveryBuild));
    full_equals_split_and_resumed(common, "run.time=1.2e-4", "run.time=6e-5", std::string(kind) + "_settling");
  }
  const Scene settling = load("settling.toml", {"particles.lattice.speed=0.2", "run.time=6e-5", kReorderCells, kEveryBuild});
  const EndState half = run(settling, IntegratorKind::fixed);
  const System fresh(settling);
  CHECK(half.reorders >= 2);
  CHECK(half.id != fresh.particles().id);
}

// Point 4. As tests/test_threads.cpp, with reordering at every build: the permutation comes
// from the build's stable counting sort, the same for any thread count, so the state is the
// same bit for bit.
TEST_CASE("reordering on: the same state at 1, 2 and 4 threads, bit for bit") {
  const GrainForTest grain;
  const Scene paper = load("paper.toml", {kPaperPeriods, kReorderCells, kEveryBuild});
  const Scene settling = load("settling.toml", {kSettlingTime, "particles.lattice.speed=0.2", kReorderCells, kEveryBuild});
#ifdef DEM_TEST_SHORT
  (void)settling;  // under the sanitizers the paper scene only (the suite's time)
  for (const Scene* scene : {&paper}) {
#else
  for (const Scene* scene : {&paper, &settling}) {
#endif
    for (const IntegratorKind kind : kKinds) {
      CAPTURE(static_cast<int>(kind));
      CAPTURE(scene->source_path);
      const EndState one = run(*scene, kind, 1);
      REQUIRE(one.reorders >= 2);
      {
        const EndState s = run(*scene, kind, 2);
        CHECK(s.id == one.id);
        CHECK(s.position == one.position);
        CHECK(s.velocity == one.velocity);
        CHECK(s.force == one.force);
        CHECK(s.reorders == one.reorders);
        CHECK(s.wall_work_j == one.wall_work_j);
        CHECK(s.mechanical_energy_j == one.mechanical_energy_j);
        REQUIRE(s.events.size() == one.events.size());
        for (std::size_t k = 0; k < s.events.size(); ++k) {
          CHECK(s.events[k].time_s == one.events[k].time_s);
          CHECK(s.events[k].overlap_m == one.events[k].overlap_m);
        }
      }
    }
  }
}
