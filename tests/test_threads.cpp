// Threads in one scene (issue 11, point 1; docs/performance.md, "Threads"): results do not
// depend on the thread count, bit for bit. Each case runs a scene in this process at 1, 2
// and 4 threads (dem::set_thread_count; 4 threads on this 2-core machine too: the result
// must not depend on how the work is split, not only on how many cores there are) and
// compares every particle's position, velocity and force (angular velocity and torque when
// the laws rotate), the wall work, and the bond event log, with ==: the tolerance is zero,
// because the order of every floating-point sum is fixed by the data alone.
//
// The in-process cases lower the loops' grain (dem::set_parallel_min_items) to kTestGrain, so
// that the threaded paths run on these small scenes: the bed's pair list and the particles
// hold more than kTestGrain items (checked), so
// the threaded pair loop (its chunks and deferred contributions), the threaded kick-drift and
// the wall's blocks are what is compared with the one-thread loops.
#include <doctest/doctest.h>

#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dem/forces/pair_term.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/parallel/parallel_for.hpp"
#include "dem/parallel/threads.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"

using namespace dem;

namespace {

// The grain of the in-process cases: below the paper bed's 4096 particles and 12032 pairs
// (the default, kDefaultParallelMinItems = 4096, keeps the wall's few hundred candidates on
// one thread).
constexpr std::size_t kTestGrain = 2048;
struct GrainForTest {
  GrainForTest() { set_parallel_min_items(kTestGrain); }
  ~GrainForTest() { set_parallel_min_items(kDefaultParallelMinItems); }
  GrainForTest(const GrainForTest&) = delete;
  GrainForTest& operator=(const GrainForTest&) = delete;
};

#ifdef DEM_TEST_SHORT
// Under the sanitizers (10-20 times slower): a few hundred steps each.
const char* const kPaperPeriods = "run.periods=0.001";
const char* const kSettlingTime = "run.time=1e-5";
const char* const kFrictionPeriods = "run.periods=0.0005";
#else
const char* const kPaperPeriods = "run.periods=0.004";   // 1262 fixed steps
const char* const kSettlingTime = "run.time=6e-5";       // 1891 fixed steps
const char* const kFrictionPeriods = "run.periods=0.002";
#endif

// Everything a run's future depends on, and what its file holds, at the end of a run.
struct EndState {
  std::vector<Vec3> position, velocity, force, angular_velocity, torque;
  std::vector<graph::BondEvent> events;
  double wall_work_j = 0.0;
  double mechanical_energy_j = 0.0;
  std::uint64_t steps = 0, rebuilds = 0;
  std::size_t largest_pair_list = 0;
};

Scene load(const std::string& scene_file, std::vector<std::string> overrides) {
  return load_scene_file(std::string(DEM_SOURCE_DIR) + "/data/scenes/" + scene_file, overrides);
}

// Runs `scene` to `t_end` with `kind` at `threads` threads. The thread count is restored to 1
// at the end, so that a failing case does not change the next.
EndState run_at(Scene scene, IntegratorKind kind, int threads, double t_end) {
  scene.integrator = kind;
  set_thread_count(threads);
  EndState s;
  {
    System system(scene);
    const auto integrator = make_integrator(scene, system);
    integrator->advance_to(system, t_end, ~std::uint64_t{0});
    const ParticleArrays& p = system.particles();
    s.position = p.position;
    s.velocity = p.velocity;
    s.force = p.force;
    s.angular_velocity = p.angular_velocity;
    s.torque = p.torque;
    if (system.bonds()) {
      const auto log = system.bonds()->events();
      s.events.assign(log.begin(), log.end());
    }
    s.wall_work_j = system.wall_work();
    s.mechanical_energy_j = system.mechanical_energy();
    s.steps = integrator->stats().macro_steps;
    s.rebuilds = system.neighbor_search().build_count();
    for (const auto& term : system.pair_terms())
      s.largest_pair_list = std::max(s.largest_pair_list, term->pair_list()->pair_count());
  }
  set_thread_count(1);
  return s;
}

// The first particle whose `what` differs, for the message.
std::string first_difference(const std::vector<Vec3>& a, const std::vector<Vec3>& b, const char* what) {
  if (a.size() != b.size()) return fmt::format("{}: {} against {} entries", what, a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(a[i] == b[i]))
      return fmt::format("{} of particle {}: ({:.17g}, {:.17g}, {:.17g}) against ({:.17g}, {:.17g}, {:.17g})", what, i,
                         a[i].x, a[i].y, a[i].z, b[i].x, b[i].y, b[i].z);
  return "";
}

bool same_events(const std::vector<graph::BondEvent>& a, const std::vector<graph::BondEvent>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    const graph::BondEvent& x = a[k];
    const graph::BondEvent& y = b[k];
    if (x.time_s != y.time_s || x.i != y.i || x.j != y.j || x.kind != y.kind || x.overlap_m != y.overlap_m ||
        x.normal_velocity_m_per_s != y.normal_velocity_m_per_s)
      return false;
  }
  return true;
}

// Runs the scene at 1, 2 and 4 threads with each integrator and requires the same end state,
// bit for bit. Returns the one-thread runs (for the callers' checks that the case means
// something: events happened, the lists are long enough).
std::vector<EndState> check_thread_independence(const Scene& scene, double t_end, const std::string& name) {
#ifndef _OPENMP
  MESSAGE("built without OpenMP: one thread only, nothing to compare");
#endif
  std::vector<EndState> one_thread;
  for (const IntegratorKind kind : {IntegratorKind::fixed, IntegratorKind::multirate, IntegratorKind::hybrid}) {
    const EndState reference = run_at(scene, kind, 1, t_end);
    CAPTURE(name);
    CAPTURE(static_cast<int>(kind));
    REQUIRE(reference.steps > 0);
    for (const int threads : {2, 4}) {
      CAPTURE(threads);
      const EndState s = run_at(scene, kind, threads, t_end);
      CHECK(s.steps == reference.steps);
      CHECK(s.rebuilds == reference.rebuilds);
      CHECK_MESSAGE(s.position == reference.position, first_difference(s.position, reference.position, "position"));
      CHECK_MESSAGE(s.velocity == reference.velocity, first_difference(s.velocity, reference.velocity, "velocity"));
      CHECK_MESSAGE(s.force == reference.force, first_difference(s.force, reference.force, "force"));
      CHECK_MESSAGE(s.angular_velocity == reference.angular_velocity,
                    first_difference(s.angular_velocity, reference.angular_velocity, "angular velocity"));
      CHECK_MESSAGE(s.torque == reference.torque, first_difference(s.torque, reference.torque, "torque"));
      CHECK(same_events(s.events, reference.events));
      CHECK(s.wall_work_j == reference.wall_work_j);
      CHECK(s.mechanical_energy_j == reference.mechanical_energy_j);
    }
    MESSAGE(name << ", integrator " << static_cast<int>(kind) << ": " << reference.steps << " steps, "
                 << reference.rebuilds << " neighbour builds, " << reference.events.size() << " bond events, "
                 << reference.largest_pair_list << " pairs in the longest list; compared at 2 and 4 threads");
    one_thread.push_back(reference);
  }
  return one_thread;
}

}  // namespace

TEST_CASE("the paper scene gives the same state at 1, 2 and 4 threads, with every integrator") {
  const GrainForTest grain;
  // The first rupture events of the agglomerate under the wall's first shock.
  const Scene scene = load("paper.toml", {kPaperPeriods});
  const auto runs = check_thread_independence(scene, scene.end_time_s, "paper scene");
  for (const EndState& r : runs) {
    CHECK(r.largest_pair_list >= kTestGrain);  // the bed's list takes the threaded path
    CHECK(r.position.size() >= kTestGrain);     // and so do the particle loops
    CHECK(r.events.size() > 33);  // more than the initial bonds: transitions recorded in the run
  }
}

TEST_CASE("more threads than PieceQueues keeps counters for inline (12): the same state as one thread") {
  const GrainForTest grain;
  // Beyond 8 threads the pieces' counters are allocated (dem/parallel/parallel_for.hpp). 12
  // threads oversubscribe a machine of fewer cores (2 here), so the run is a tenth of the others'.
  const Scene scene = load("paper.toml", {kPaperPeriods});
  const double t_end = scene.end_time_s / 10.0;
  const EndState reference = run_at(scene, IntegratorKind::fixed, 1, t_end);
  const EndState s = run_at(scene, IntegratorKind::fixed, 12, t_end);
  REQUIRE(reference.steps > 0);
  CHECK(s.steps == reference.steps);
  CHECK_MESSAGE(s.position == reference.position, first_difference(s.position, reference.position, "position"));
  CHECK_MESSAGE(s.velocity == reference.velocity, first_difference(s.velocity, reference.velocity, "velocity"));
  CHECK_MESSAGE(s.force == reference.force, first_difference(s.force, reference.force, "force"));
  CHECK(s.mechanical_energy_j == reference.mechanical_energy_j);
  CHECK(reference.largest_pair_list >= kTestGrain);
}

TEST_CASE("the settling bed (mixed by random velocities, no cohesion) gives the same state at 1, 2 and 4 threads") {
  const GrainForTest grain;
  // data/scenes/settling.toml: the paper's bed at rest on the wall, every particle given
  // a speed in a random direction: the lattice's symmetry is broken at once, every particle
  // touches its neighbours (spacing = d) and the pairs' order in the sums matters everywhere.
  // At 0.2 m/s (the scene's 0.05 m/s raised) a particle crosses half the skin (5e-6 m) in
  // 2.5e-5 s: the lists are rebuilt during the run, and the gather index with them.
  const Scene scene = load("settling.toml", {kSettlingTime, "particles.lattice.speed=0.2"});
  const auto runs = check_thread_independence(scene, scene.end_time_s, "settling bed");
  for (const EndState& r : runs) {
    CHECK(r.largest_pair_list >= kTestGrain);
#ifndef DEM_TEST_SHORT
    CHECK(r.rebuilds > 1);  // lists rebuilt during the run: the gather index too
#endif
  }
}

TEST_CASE("the paper scene with friction (torques, slip histories) gives the same state at 1, 2 and 4 threads") {
  const GrainForTest grain;
  const Scene scene = load("paper_friction.toml", {kFrictionPeriods});
  const auto runs = check_thread_independence(scene, scene.end_time_s, "paper scene with friction");
  for (const EndState& r : runs) {
    CHECK(r.largest_pair_list >= kTestGrain);
    REQUIRE(!r.torque.empty());
    bool some_torque = false;
    for (const Vec3& t : r.torque) some_torque = some_torque || !(t == Vec3{});
    CHECK(some_torque);  // the slip parts acted
  }
}

// The default thread count honours OMP_NUM_THREADS (tools/test.sh sets it to 1 so that the
// tests ctest runs at once do not share the cores between more threads than there are).
TEST_CASE("threads_for: one rule for every threaded loop (the grain, at most one thread per quarter grain)") {
  const int saved = thread_count();
  set_thread_count(8);
  if (thread_count() == 8) {  // (without OpenMP the count stays 1)
    CHECK(threads_for(kDefaultParallelMinItems - 1) == 1);  // below the grain: the calling thread
    CHECK(threads_for(kDefaultParallelMinItems) == 4);      // at it: one thread per 512 items
    CHECK(threads_for(2 * kDefaultParallelMinItems) == 8);
    CHECK(threads_for(std::size_t{1} << 20) == 8);          // never more than the process's
    CHECK(threads_for(15, 16) == 1);                        // a loop of blocks, its own grain
    CHECK(threads_for(16, 16) == 4);
    CHECK(worth_threads(kDefaultParallelMinItems));
    CHECK_FALSE(worth_threads(kDefaultParallelMinItems - 1));
    set_parallel_min_items(64);  // as tests lower it: 16 items a thread
    CHECK(threads_for(63) == 1);
    CHECK(threads_for(64) == 4);
    CHECK(threads_for(400) == 8);
    set_parallel_min_items(kDefaultParallelMinItems);
  }
  set_thread_count(1);
  CHECK(threads_for(std::size_t{1} << 20) == 1);
  set_thread_count(saved);
}

TEST_CASE("the default thread count: OMP_NUM_THREADS when it holds a positive count, else every core") {
  const char* saved = std::getenv("OMP_NUM_THREADS");
  const std::string kept = saved ? saved : "";
  auto with = [](const char* value) {
    ::setenv("OMP_NUM_THREADS", value, 1);
    return dem::default_thread_count();
  };
  CHECK(with("3") == 3);
  CHECK(with("2,1") == 2);  // a list: its first level
  CHECK(with("0") == dem::available_cores());
  CHECK(with("many") == dem::available_cores());
  CHECK(with("4x") == dem::available_cores());
  ::unsetenv("OMP_NUM_THREADS");
  CHECK(dem::default_thread_count() == dem::available_cores());
  if (saved) ::setenv("OMP_NUM_THREADS", kept.c_str(), 1);
}

// run.threads (docs/scene.md, [run]): an integer from 1 to kMaxThreadCount, not part of the
// run: the resolved scene, which the output stores and --resume reads, omits it.
TEST_CASE("run.threads: read, checked, and left out of the resolved scene") {
  const std::string paper = std::string(DEM_SOURCE_DIR) + "/data/scenes/paper.toml";
  const Scene given = load_scene_file(paper, {"run.threads=3"});
  REQUIRE(given.threads.has_value());
  CHECK(*given.threads == 3);
  CHECK(given.resolved_toml.find("threads") == std::string::npos);
  const Scene plain = load_scene_file(paper, {});
  CHECK_FALSE(plain.threads.has_value());
  CHECK(given.resolved_toml == plain.resolved_toml);  // the same run, whatever the threads
  // The resolved text read back: no threads, the same text again.
  const Scene again = load_scene_text(given.resolved_toml, "resolved", {});
  CHECK_FALSE(again.threads.has_value());
  CHECK(again.resolved_toml == given.resolved_toml);

  for (const char* bad : {"run.threads=0", "run.threads=-2", "run.threads=2.5", "run.threads=\"two\"",
                          "run.threads=1025", "run.threads=true"}) {
    CAPTURE(bad);
    try {
      (void)load_scene_file(paper, {bad});
      FAIL("accepted");
    } catch (const SceneError& e) {
      CHECK(e.key() == "run.threads");
      CHECK(e.file() == paper + " (--set)");
      CHECK(e.reason().find("expected an integer from 1 to 1024") != std::string::npos);
    }
  }
}

namespace {

struct Command {
  int status = -1;
  std::string output;
};

// Runs a shell command line, stdout and stderr to a scratch file; its exit status and output.
Command shell(const std::string& line, const std::filesystem::path& dir) {
  const std::filesystem::path log = dir / "command.log";
  const int raw = std::system((line + " > '" + log.string() + "' 2>&1").c_str());
  Command c;
  c.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  c.output = text.str();
  return c;
}

std::filesystem::path scratch_dir() {
  const auto dir = std::filesystem::temp_directory_path() / ("dem_test_threads_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace

// `dem run --threads N`: the whole file, compared by h5diff (every dataset and attribute,
// exit status 0 when nothing differs), for N = 1, 2, 4 and run.threads = 2, with snapshots
// and checkpoints; and a bad --threads is bad input (exit status 2).
TEST_CASE("dem run writes the same file at --threads 1, 2 and 4 and with run.threads") {
  const char* exe = std::getenv("DEM_EXE");
  REQUIRE_MESSAGE(exe != nullptr, "DEM_EXE must be set (ctest sets it)");
  const auto dir = scratch_dir();
  const std::string run = std::string("'") + exe + "' run '" + DEM_SOURCE_DIR +
                          "/data/scenes/paper.toml' --quiet --force --set " + kPaperPeriods +
                          " --set output.snapshot_interval=1e-5 --set output.series_interval=2e-6"
                          " --set output.checkpoint_interval=1e-5";
  auto file = [&](const std::string& name) { return (dir / (name + ".h5")).string(); };
  REQUIRE(shell(run + " --threads 1 --out " + file("t1"), dir).status == 0);
  for (const std::string& variant : {std::string("--threads 2"), std::string("--threads 4"),
                                     std::string("--set run.threads=2"),
                                     std::string("--set run.threads=1 --threads 2")}) {
    CAPTURE(variant);
    const std::string out = file("variant");
    const Command r = shell(run + " " + variant + " --out " + out, dir);
    CAPTURE(r.output);
    REQUIRE(r.status == 0);
    const Command diff = shell("h5diff '" + file("t1") + "' '" + out + "'", dir);
    CAPTURE(diff.output);
    CHECK(diff.status == 0);  // 0: identical; 1: differences found
  }
  // h5diff does see a difference: another run length differs.
  REQUIRE(shell(run + " --set run.periods=0.003 --threads 2 --out " + file("shorter"), dir).status == 0);
  CHECK(shell("h5diff '" + file("t1") + "' '" + file("shorter") + "'", dir).status == 1);

  for (const char* bad : {"--threads 0", "--threads -1", "--threads two", "--threads 1025"}) {
    CAPTURE(bad);
    const Command r = shell(run + " " + bad + " --out " + file("bad"), dir);
    CHECK(r.status == 2);
    CHECK(r.output.find("--threads") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(file("bad")));
  }
  std::filesystem::remove_all(dir);
}
