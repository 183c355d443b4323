// `dem bench`: speed of the fixed-step engine on the paper's scene (or, with
// --checksum-cost, what the file's checksums cost a run; with --vec3-vs-eigen, the pair
// loop over Eigen's vectors against dem::Vec3, bench_vec3_eigen.cpp). Prints figures; it
// checks nothing (tests do that). Every case runs in this one process, so ratios between
// cases are measured under the same machine load.
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fmt/format.h>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "bench_vec3_eigen.hpp"
#include "commands.hpp"
#include "dem/integrators/velocity_verlet.hpp"
#include "dem/parallel/threads.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"

namespace dem {

namespace {

struct CaseResult {
  std::string name;
  std::size_t particles = 0;
  double particle_steps_per_s = 0.0;  // median over the windows
  double best_particle_steps_per_s = 0.0;
  double wall_s_per_period = 0.0;
  std::uint64_t steps = 0, rebuilds = 0;
  double contacts_per_particle = 0.0;
  double peak_rss_mb = 0.0;
};

// A bed without cohesion: every particle of a cohesive material moves to the first
// non-cohesive material, and [contact.jkr] goes. The bed is otherwise identical.
Scene without_cohesion(Scene scene) {
  std::uint32_t plain = 0;
  while (plain < scene.materials.size() && scene.materials[plain].cohesive) ++plain;
  for (auto& p : scene.particles)
    if (scene.materials[p.material].cohesive) p.material = plain;
  scene.jkr.reset();
  return scene;
}

// One benchmark case: a system stepped in timed windows.
struct Case {
  std::string name;
  Scene scene;
  std::unique_ptr<System> system;
  std::unique_ptr<VelocityVerlet> verlet;
  std::vector<double> rates;
  std::uint64_t timed_steps = 0, rebuilds_before = 0;
  double peak_rss_mb = 0.0;

  Case(std::string n, Scene s, double dt) : name(std::move(n)), scene(std::move(s)) {
    system = std::make_unique<System>(scene);
    verlet = std::make_unique<VelocityVerlet>(dt);
    verlet->advance_to(*system, INFINITY, 100);  // warm-up, not timed
    rebuilds_before = system->neighbor_search().build_count();
    peak_rss_mb = peak_rss_mb_now();
  }
  static double peak_rss_mb_now() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in kB on Linux
  }
  // Start from another case's particle state (same particles, same order).
  void adopt_state_of(const Case& other) {
    system->set_particle_state(other.system->particles().position, other.system->particles().velocity,
                               other.system->time());
  }
  void window(std::uint64_t steps) {
    const auto start = std::chrono::steady_clock::now();
    verlet->advance_to(*system, INFINITY, steps);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    rates.push_back(static_cast<double>(steps * system->particles().size()) / seconds);
    timed_steps += steps;
  }
  CaseResult result(double dt) const {
    std::vector<double> sorted = rates;
    std::sort(sorted.begin(), sorted.end());
    CaseResult r;
    r.name = name;
    r.particles = system->particles().size();
    r.particle_steps_per_s = sorted[sorted.size() / 2];
    r.best_particle_steps_per_s = sorted.back();
    const double period = scene.vibration ? 1.0 / scene.vibration->frequency_hz : 0.01;
    r.wall_s_per_period = period / dt * static_cast<double>(r.particles) / r.particle_steps_per_s;
    r.steps = timed_steps;
    r.rebuilds = system->neighbor_search().build_count() - rebuilds_before;
    std::size_t contacts = 0;
    for (const auto& term : system->pair_terms()) contacts += term->count_contacts(system->particles(), system->images());
    r.contacts_per_particle = static_cast<double>(contacts) / static_cast<double>(r.particles);
    r.peak_rss_mb = peak_rss_mb;
    return r;
  }
};

void print(const CaseResult& r) {
  std::printf("%-36s %7zu %11.3g %11.3g %10.3g %6llu %8llu %10.2f %8.1f\n", r.name.c_str(), r.particles,
              r.particle_steps_per_s, r.best_particle_steps_per_s, r.wall_s_per_period,
              static_cast<unsigned long long>(r.steps), static_cast<unsigned long long>(r.rebuilds),
              r.contacts_per_particle, r.peak_rss_mb);
}

// stdout to /dev/null while it lives: run_command's summary would bury the bench's table.
class QuietStdout {
 public:
  QuietStdout() {
    std::fflush(stdout);
    saved_ = ::dup(STDOUT_FILENO);
    const int null = ::open("/dev/null", O_WRONLY);
    if (null >= 0) {
      ::dup2(null, STDOUT_FILENO);
      ::close(null);
    }
  }
  ~QuietStdout() {
    std::fflush(stdout);
    if (saved_ >= 0) {
      ::dup2(saved_, STDOUT_FILENO);
      ::close(saved_);
    }
  }
  QuietStdout(const QuietStdout&) = delete;
  QuietStdout& operator=(const QuietStdout&) = delete;

 private:
  int saved_ = -1;
};

// CPU time (user + system) of this process (RUSAGE_SELF) or of its reaped children.
double cpu_s(int who) {
  rusage usage{};
  getrusage(who, &usage);
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// `dem bench --checksum-cost`: the scene run by run_command exactly as `dem run` runs it
// (writer process, a sample and flush every series interval, checkpoints), with a snapshot at
// every sample, once with the checksums and once without, `windows` times each, in the order
// on, off, off, on, ... so that a drift of the machine's load cancels. Wall time is what a
// user waits, but on a shared machine it varies by tens of percent from run to run; CPU time
// (this process plus the writer, which is reaped inside run_command) varies much less; the
// writer's CPU time alone is where the checksums are computed.
int checksum_cost(const BenchRequest& request) {
  std::vector<std::string> overrides = {"run.periods=0.1", "output.snapshot_interval=1e-4"};
  overrides.insert(overrides.end(), request.overrides.begin(), request.overrides.end());  // later ones win
  std::error_code ec;
  std::string dir = (std::filesystem::temp_directory_path(ec) / "dem-bench-XXXXXX").string();
  if (::mkdtemp(dir.data()) == nullptr) {
    std::fprintf(stderr, "dem bench: cannot create a directory for the runs' files: %s\n", std::strerror(errno));
    return 1;
  }
  std::printf("dem bench --checksum-cost: dem run %s", request.scene_path.c_str());
  for (const std::string& o : overrides) std::printf(" --set %s", o.c_str());
  std::printf(", %d runs with checksums and %d without, interleaved (on, off, off, on, ...)\n", request.windows,
              request.windows);
  std::vector<double> wall[2], cpu[2], writer_cpu[2];  // [0] with checksums, [1] without
  std::vector<std::pair<int, double>> order;             // (off, wall s) of every run, in order
  int status = 0;
  for (int k = 0; k < 2 * request.windows && status == 0; ++k) {
    const int off = (k % 4 == 1 || k % 4 == 2) ? 1 : 0;
    RunRequest run;
    run.scene_path = request.scene_path;
    run.overrides = overrides;
    run.output_path = dir + (off ? "/off.h5" : "/on.h5");
    run.progress = false;
    run.batch_log = false;
    run.force = true;  // each case rewrites its own file
    run.checksums = off == 0;
    const double self_before = cpu_s(RUSAGE_SELF), writer_before = cpu_s(RUSAGE_CHILDREN);
    const auto start = std::chrono::steady_clock::now();
    {
      QuietStdout quiet;
      status = run_command(run);
    }
    wall[off].push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    order.emplace_back(off, wall[off].back());
    writer_cpu[off].push_back(cpu_s(RUSAGE_CHILDREN) - writer_before);
    cpu[off].push_back(cpu_s(RUSAGE_SELF) - self_before + writer_cpu[off].back());
  }
  std::uintmax_t bytes[2] = {std::filesystem::file_size(dir + "/on.h5", ec), std::filesystem::file_size(dir + "/off.h5", ec)};
  std::filesystem::remove_all(dir, ec);
  if (status != 0) {
    std::fprintf(stderr, "dem bench: a run failed (exit status %d)\n", status);
    return 1;
  }
  std::printf("%-18s %10s %10s %10s %10s %13s %10s\n", "case", "wall s", "min s", "max s", "CPU s", "writer CPU s",
              "file MB");
  for (int off = 0; off < 2; ++off)
    std::printf("%-18s %10.3f %10.3f %10.3f %10.3f %13.4f %10.3f\n", off ? "without checksums" : "with checksums",
                median(wall[off]), *std::min_element(wall[off].begin(), wall[off].end()),
                *std::max_element(wall[off].begin(), wall[off].end()), median(cpu[off]), median(writer_cpu[off]),
                static_cast<double>(bytes[off]) / 1e6);
  std::printf("wall s, CPU s, writer CPU s: medians over the runs; CPU s is dem's and its writer's together\n");
  std::printf("every run in order (wall s):");
  for (const auto& [off, seconds] : order) std::printf(" %s %.3f", off ? "off" : "on", seconds);
  std::printf("\n");
  std::printf("wall time ratio, with / without checksums (medians): %.4f\n", median(wall[0]) / median(wall[1]));
  // Runs 2k and 2k + 1 are one with and one without (on, off, off, on, ...): the ratio of
  // each such pair sees the load of its few seconds only.
  std::vector<double> pair_ratios;
  for (std::size_t k = 0; k < order.size(); k += 2)
    pair_ratios.push_back(order[k].first == 0 ? order[k].second / order[k + 1].second
                                              : order[k + 1].second / order[k].second);
  std::printf("wall time ratio, with / without checksums (median over %zu adjacent pairs): %.4f\n",
              pair_ratios.size(), median(pair_ratios));
  std::printf("wall time ratio, with / without checksums (fastest runs): %.4f\n",
              *std::min_element(wall[0].begin(), wall[0].end()) / *std::min_element(wall[1].begin(), wall[1].end()));
  std::printf("CPU time ratio, with / without checksums (medians): %.4f\n", median(cpu[0]) / median(cpu[1]));
  const double checksum_cpu = median(writer_cpu[0]) - median(writer_cpu[1]);
  std::printf("writer CPU time, with - without checksums (medians): %.4f s per run\n", checksum_cpu);
  // The checksums are the only work that differs, all of it in the writer; even if the run
  // waited for every bit of it (it does not: the writer works while dem computes), the run
  // would be slower by at most this share.
  std::printf("slowdown bound, writer CPU difference / CPU time without checksums: %.3f%%\n",
              100.0 * checksum_cpu / median(cpu[1]));
  return 0;
}

// Pins the calling thread to one core (-1: back to the cores it had), for the per-core
// windows of thread_scaling. Returns false where the system refuses.
bool pin_to_core(int core, const cpu_set_t& original) {
  cpu_set_t set = original;
  if (core >= 0) {
    CPU_ZERO(&set);
    CPU_SET(core, &set);
  }
  return pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
}

// The time a cache line takes to go from core a to core b and back (ns, the mean over
// `trips`): a thread pinned to b answers each store of one pinned to a (an atomic counter).
// What one synchronisation between the two threads costs at least; on a virtual machine it
// changes with where the host places the two virtual cores (docs/performance.md, "Scaling").
// Returns a negative number where the system refuses the pinning.
double cache_line_round_trip_ns(int core_a, int core_b, const cpu_set_t& original, long trips = 20000) {
  std::atomic<long> flag{0};
  std::atomic<bool> pinned_b{true};
  std::thread answer([&] {
    pinned_b = pin_to_core(core_b, original);
    for (long i = 0; i < trips; ++i) {
      while (flag.load(std::memory_order_acquire) != 2 * i + 1) {
        if (!pinned_b.load()) return;
      }
      flag.store(2 * i + 2, std::memory_order_release);
    }
  });
  const bool pinned_a = pin_to_core(core_a, original);
  const auto start = std::chrono::steady_clock::now();
  for (long i = 0; i < trips && pinned_b.load(); ++i) {
    flag.store(2 * i + 1, std::memory_order_release);
    while (flag.load(std::memory_order_acquire) != 2 * i + 2) {
      if (!pinned_b.load()) break;
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  answer.join();
  pin_to_core(-1, original);
  return pinned_a && pinned_b ? seconds * 1e9 / static_cast<double>(trips) : -1.0;
}

// `dem bench --threads A,B,...`: the paper scene (and the 64^3 bed) at each thread count,
// one System per scene and count, every one from the initial lattice. Results do not depend
// on the thread count, so the systems of one scene follow the same trajectory bit for bit
// and every window does the same work at every count (checked at the end). The windows
// interleave: for each window, each scene, each count (ascending in even windows,
// descending in odd ones, so that a drift of the load cancels).
// The cores of a shared machine need not be equal (another tenant's work on the same
// physical core slows one of them), and then no thread count reaches its count times one
// thread's speed. So each window also runs one thread pinned to each core in turn (systems
// of their own, from the same lattice), and the ceiling of T threads is printed beside the
// ratio: the sum of the T fastest cores' one-thread speeds over the one-thread run's.
int thread_scaling(const BenchRequest& request, const Scene& paper, const Scene& large) {
  const std::vector<int>& counts = request.threads;
  struct Scaled {
    std::string scene_name;
    std::vector<std::unique_ptr<Case>> at;  // one per count
  };
  std::vector<Scaled> scenes;
  auto add = [&](const std::string& name, const Scene& scene) {
    Scaled s{name, {}};
    for (const int count : counts) {
      set_thread_count(count);
      s.at.push_back(std::make_unique<Case>(fmt::format("{}, {} thread{}", name, count, count == 1 ? "" : "s"), scene,
                                            request.dt_s));
    }
    scenes.push_back(std::move(s));
  };
  add("paper scene (JKR agglomerate)", paper);
  if (request.large_bed) add("64 x 64 x 64 bed (JKR agglomerate)", large);
  cpu_set_t original_cores;
  CPU_ZERO(&original_cores);
  const bool can_pin = pthread_getaffinity_np(pthread_self(), sizeof original_cores, &original_cores) == 0;
  std::vector<int> cores;  // the cores this process may run on
  for (int c = 0; c < CPU_SETSIZE && can_pin; ++c)
    if (CPU_ISSET(c, &original_cores)) cores.push_back(c);
  set_thread_count(1);
  std::vector<std::vector<std::unique_ptr<Case>>> pinned(scenes.size());  // [scene][core]
  for (std::size_t k = 0; k < scenes.size(); ++k)
    for (const int core : cores)
      pinned[k].push_back(std::make_unique<Case>(fmt::format("{}, 1 thread on core {}", scenes[k].scene_name, core),
                                                 k == 0 ? paper : large, request.dt_s));
  std::printf("grain: %zu items\n", parallel_min_items());
  std::printf("threads: ");
  for (std::size_t c = 0; c < counts.size(); ++c) std::printf("%s%d", c ? ", " : "", counts[c]);
  std::printf(" (this machine has %d cores)\n", available_cores());
  std::vector<double> round_trips_ns;  // per window, between the first two cores
  for (int w = 0; w < request.windows; ++w) {
    for (Scaled& s : scenes) {
      for (std::size_t n = 0; n < counts.size(); ++n) {
        const std::size_t c = w % 2 == 0 ? n : counts.size() - 1 - n;
        set_thread_count(counts[c]);
        s.at[c]->window(request.steps_per_window);
      }
    }
    set_thread_count(1);
    for (std::size_t k = 0; k < scenes.size(); ++k)
      for (std::size_t c = 0; c < cores.size(); ++c)
        if (pin_to_core(cores[c], original_cores)) pinned[k][c]->window(request.steps_per_window);
    pin_to_core(-1, original_cores);
    if (cores.size() > 1) {
      const double ns = cache_line_round_trip_ns(cores[0], cores[1], original_cores);
      if (ns > 0.0) round_trips_ns.push_back(ns);
    }
  }
  std::printf("%-48s %7s %11s %11s %11s %6s %8s\n", "case", "N", "p-steps/s", "min", "max", "steps", "rebuilds");
  for (const Scaled& s : scenes) {
    for (const auto& c : s.at) {
      const CaseResult r = c->result(request.dt_s);
      std::printf("%-48s %7zu %11.3g %11.3g %11.3g %6llu %8llu\n", r.name.c_str(), r.particles,
                  r.particle_steps_per_s, *std::min_element(c->rates.begin(), c->rates.end()),
                  *std::max_element(c->rates.begin(), c->rates.end()), static_cast<unsigned long long>(r.steps),
                  static_cast<unsigned long long>(r.rebuilds));
    }
  }
  for (const auto& per_core : pinned)
    for (const auto& c : per_core) {
      if (c->rates.empty()) continue;  // the system refused the pinning
      const CaseResult r = c->result(request.dt_s);
      std::printf("%-48s %7zu %11.3g %11.3g %11.3g %6llu %8llu\n", r.name.c_str(), r.particles,
                  r.particle_steps_per_s, *std::min_element(c->rates.begin(), c->rates.end()),
                  *std::max_element(c->rates.begin(), c->rates.end()), static_cast<unsigned long long>(r.steps),
                  static_cast<unsigned long long>(r.rebuilds));
    }
  std::printf("p-steps/s: median over the windows\n");
  if (!round_trips_ns.empty()) {
    std::printf("round trip of a cache line between cores %d and %d, per window (ns):", cores[0], cores[1]);
    for (const double ns : round_trips_ns) std::printf(" %.0f", ns);
    std::printf("\n");
  }
  bool all_same = true;
  for (std::size_t k = 0; k < scenes.size(); ++k) {
    const Scaled& s = scenes[k];
    const Case& base = *s.at[0];
    std::vector<double> core_speeds;  // median one-thread speed per core, fastest first
    for (const auto& c : pinned[k])
      if (!c->rates.empty()) core_speeds.push_back(median(c->rates));
    std::sort(core_speeds.rbegin(), core_speeds.rend());
    if (core_speeds.size() > 1)
      std::printf("cores, %s: one thread pinned to each runs at %.3f to %.3f of the fastest core's speed\n",
                  s.scene_name.c_str(), core_speeds.back() / core_speeds.front(), 1.0);
    for (std::size_t c = 1; c < counts.size(); ++c) {
      const Case& other = *s.at[c];
      // The ratio in each window (the two counts' windows ran back to back), and of the medians.
      std::vector<double> ratios;
      for (std::size_t w = 0; w < base.rates.size(); ++w) ratios.push_back(other.rates[w] / base.rates[w]);
      std::printf("speed ratio, %s, %d / %d threads: %.3f (median of the per-window ratios; min %.3f, max %.3f; "
                  "ratio of the medians %.3f)\n",
                  s.scene_name.c_str(), counts[c], counts[0], median(ratios),
                  *std::min_element(ratios.begin(), ratios.end()), *std::max_element(ratios.begin(), ratios.end()),
                  median(other.rates) / median(base.rates));
      std::printf("  per window:");
      for (const double r : ratios) std::printf(" %.3f", r);
      std::printf("\n");
      // On the threads when some loop is at the grain: the particle loops count particles, the
      // pair loop a list's pairs (worth_threads, dem/parallel/parallel_for.hpp).
      std::size_t largest_loop = base.system->particles().size();
      for (const auto& term : base.system->pair_terms())
        if (const PairList* list = term->pair_list()) largest_loop = std::max(largest_loop, list->pair_count());
      const bool on_threads = largest_loop >= parallel_min_items();
      if (!on_threads)
        std::printf("  (the bed is under the grain of %zu items: every count ran it on one thread)\n",
                    parallel_min_items());
      if (on_threads && counts[0] == 1 && static_cast<std::size_t>(counts[c]) <= core_speeds.size()) {
        double fastest_sum = 0.0;
        for (int q = 0; q < counts[c]; ++q) fastest_sum += core_speeds[static_cast<std::size_t>(q)];
        std::printf("  ceiling on these cores: %.3f (the %d fastest cores' one-thread speeds over the %d-thread run's, "
                    "medians)\n",
                    fastest_sum / median(base.rates), counts[c], counts[0]);
      }
      const ParticleArrays& a = base.system->particles();
      const ParticleArrays& b = other.system->particles();
      const bool same = a.position == b.position && a.velocity == b.velocity && a.force == b.force &&
                        a.angular_velocity == b.angular_velocity && a.torque == b.torque;
      all_same = all_same && same;
      std::printf("  state after %llu steps, %d against %d threads: %s\n",
                  static_cast<unsigned long long>(other.timed_steps + 100), counts[c], counts[0],
                  same ? "identical, bit for bit" : "DIFFERENT");
    }
  }
  return all_same ? 0 : 1;
}

// The scene's particles in a random order (a fixed seed): the index order of a bed that has
// mixed completely, the worst case for the memory locality of the pair loop.
Scene shuffled(Scene scene) {
  std::mt19937_64 random(20261215);
  auto& p = scene.particles;
  for (std::size_t k = p.size() - 1; k > 0; --k) std::swap(p[k], p[random() % (k + 1)]);
  return scene;
}

// The scene with neighbor.reorder = "cells" (its reorder_every as given: --set
// neighbor.reorder=\"cells\" --set neighbor.reorder_every=K), and with "none".
Scene reordered(Scene scene) {
  scene.reorder = Scene::ParticleReorder::cells;
  return scene;
}
Scene not_reordered(Scene scene) {
  scene.reorder = Scene::ParticleReorder::none;
  return scene;
}

// `dem bench --particle-order`: each bed with neighbor.reorder = "none" and = "cells" (every
// Scene::reorder_every-th build), one System each, windows interleaved in the order none,
// cells, cells, none, ... so that a drift of the load cancels; the speed ratio of each
// adjacent pair of windows, their median and spread. Both systems of a bed follow the same
// trajectory (the reordering changes only the order of the sums, so the positions by id
// agree to round-off): the largest difference is printed.
int particle_order(const BenchRequest& request, const Scene& paper, const Scene& large) {
  struct Pair {
    std::string name;
    std::unique_ptr<Case> none, cells;
    std::unique_ptr<Case> unshuffled;  // the 64^3 bed in its lattice order, reorder none: what mixing cost
  };
  std::vector<Pair> beds;
  if (request.large_bed) {
    const Scene bed = shuffled(large);
    beds.push_back({"64^3 bed, shuffled start",
                    std::make_unique<Case>("64^3 bed, shuffled, reorder none", not_reordered(bed), request.dt_s),
                    std::make_unique<Case>("64^3 bed, shuffled, reorder cells", reordered(bed), request.dt_s),
                    std::make_unique<Case>("64^3 bed, lattice order, reorder none", not_reordered(large), request.dt_s)});
  }
  beds.push_back({"paper scene", std::make_unique<Case>("paper scene, reorder none", not_reordered(paper), request.dt_s),
                  std::make_unique<Case>("paper scene, reorder cells", reordered(paper), request.dt_s), nullptr});
  std::printf("threads: %d; neighbor.reorder_every = %u\n", thread_count(), reordered(paper).reorder_every);
  for (int w = 0; w < request.windows; ++w) {
    for (Pair& b : beds) {
      if (w % 2 == 0) {
        b.none->window(request.steps_per_window);
        b.cells->window(request.steps_per_window);
        if (b.unshuffled) b.unshuffled->window(request.steps_per_window);
      } else {
        if (b.unshuffled) b.unshuffled->window(request.steps_per_window);
        b.cells->window(request.steps_per_window);
        b.none->window(request.steps_per_window);
      }
    }
  }
  std::printf("%-40s %7s %11s %11s %11s %6s %8s %9s\n", "case", "N", "p-steps/s", "min", "max", "steps", "rebuilds",
              "reorders");
  for (const Pair& b : beds) {
    for (const Case* c : {b.none.get(), b.cells.get(), b.unshuffled.get()}) {
      if (c == nullptr) continue;
      const CaseResult r = c->result(request.dt_s);
      std::printf("%-40s %7zu %11.3g %11.3g %11.3g %6llu %8llu %9llu\n", r.name.c_str(), r.particles,
                  r.particle_steps_per_s, *std::min_element(c->rates.begin(), c->rates.end()),
                  *std::max_element(c->rates.begin(), c->rates.end()), static_cast<unsigned long long>(r.steps),
                  static_cast<unsigned long long>(r.rebuilds), static_cast<unsigned long long>(c->system->reorders()));
    }
  }
  std::printf("p-steps/s: median over the windows\n");
  for (const Pair& b : beds) {
    std::vector<double> ratios;
    for (std::size_t w = 0; w < b.none->rates.size(); ++w) ratios.push_back(b.cells->rates[w] / b.none->rates[w]);
    const ParticleArrays& x = b.none->system->particles();
    const ParticleArrays& y = b.cells->system->particles();
    std::vector<Vec3> by_id(x.size());
    for (std::size_t i = 0; i < y.size(); ++i) by_id[y.id[i]] = y.position[i];
    double worst = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) worst = std::max(worst, norm(x.position[x.id[i]] - by_id[x.id[i]]));
    std::printf("speed ratio, %s, reorder cells / none: %.3f (median of the per-window ratios; min %.3f, max %.3f); "
                "largest position difference by id after %llu steps: %.3g m\n",
                b.name.c_str(), median(ratios), *std::min_element(ratios.begin(), ratios.end()),
                *std::max_element(ratios.begin(), ratios.end()),
                static_cast<unsigned long long>(b.none->timed_steps + 100), worst);
    if (b.unshuffled) {
      std::vector<double> own;
      for (std::size_t w = 0; w < b.none->rates.size(); ++w) own.push_back(b.cells->rates[w] / b.unshuffled->rates[w]);
      std::printf("speed ratio, %s reordered / the same bed in its lattice order (reorder none): %.3f (min %.3f, max %.3f)\n",
                  b.name.c_str(), median(own), *std::min_element(own.begin(), own.end()),
                  *std::max_element(own.begin(), own.end()));
    }
  }
  return 0;
}

}  // namespace

int bench_command(const BenchRequest& request) {
  if (request.checksum_cost) return checksum_cost(request);
  if (request.vec3_vs_eigen) return bench_vec3_vs_eigen(request);
  set_thread_count(request.threads.empty() ? default_thread_count() : request.threads.front());
  if (request.grain > 0) set_parallel_min_items(request.grain);
  Scene paper, large;
  try {
    paper = load_scene_file(request.scene_path, request.overrides);
    if (request.large_bed) {
      std::vector<std::string> scaled = request.overrides;
      for (const char* o : {"particles.lattice.counts=[64,64,64]", "domain.x_length=6.4e-3", "domain.y_length=6.4e-3",
                            "particles.agglomerate.centre_index=[32,32,32]"})
        scaled.emplace_back(o);
      large = load_scene_file(request.scene_path, scaled);
    }
  } catch (const SceneError& e) {
    std::fprintf(stderr, "dem: %s\n", e.what());
    return 2;
  }
  std::printf("dem bench: %s, fixed step dt = %.4g s; every case starts from the initial lattice, runs 100 untimed "
              "steps, then %d timed windows of %llu steps, the cases' windows interleaved so that they share the "
              "machine's load\n",
              request.scene_path.c_str(), request.dt_s, request.windows, static_cast<unsigned long long>(request.steps_per_window));
  if (request.particle_order) {
    try {
      return particle_order(request, paper, large);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dem bench: %s\n", e.what());
      return 1;
    }
  }
  if (request.threads.size() > 1) {
    try {
      return thread_scaling(request, paper, large);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dem bench: %s\n", e.what());
      return 1;
    }
  }
  std::printf("threads: %d\n", thread_count());
  try {
    std::vector<std::unique_ptr<Case>> cases;
    cases.push_back(std::make_unique<Case>("paper scene (JKR agglomerate)", paper, request.dt_s));
    cases.push_back(std::make_unique<Case>("paper bed, agglomerate not cohesive", without_cohesion(paper), request.dt_s));
    // The paper's cases are built first, so their peak memory excludes the large bed.
    if (request.large_bed)
      cases.push_back(std::make_unique<Case>("64 x 64 x 64 bed (JKR agglomerate)", large, request.dt_s));
    // The bed without cohesion starts every window from the paper scene's state: without the
    // JKR agglomerate's pull the lattice keeps its symmetry and its columns never mix, so from
    // t = 0 the two would do different work; from the same state they differ only in the
    // agglomerate's contact law.
    for (int w = 0; w < request.windows; ++w) {
      cases[1]->adopt_state_of(*cases[0]);
      for (auto& c : cases) c->window(request.steps_per_window);
    }
    std::printf("%-36s %7s %11s %11s %10s %6s %8s %10s %8s\n", "case", "N", "p-steps/s", "best", "s/period",
                "steps", "rebuilds", "contacts/N", "peak MB");
    std::vector<CaseResult> results;
    for (const auto& c : cases) {
      results.push_back(c->result(request.dt_s));
      print(results.back());
    }
    std::printf("p-steps/s: median over the windows; s/period: wall time per simulated period at the median speed; "
                "peak MB: process peak RSS once the case was built\n");
    std::printf("speed ratio, bed without cohesion / paper scene (same states): %.3f\n",
                results[1].particle_steps_per_s / results[0].particle_steps_per_s);
    if (request.large_bed)
      std::printf("cost per particle-step ratio, 64^3 bed / paper scene: %.3f\n",
                  results[0].particle_steps_per_s / results[2].particle_steps_per_s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem bench: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace dem
