// `dem bench`: speed of the fixed-step engine on the paper's scene. Prints figures; it
// checks nothing (tests do that). Every case runs in this one process, so ratios between
// cases are measured under the same machine load.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fmt/format.h>
#include <memory>
#include <vector>

#include "commands.hpp"
#include "dem/integrators/velocity_verlet.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"

namespace dem {

namespace {

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in kB on Linux
}

struct CaseResult {
  std::string name;
  std::size_t particles = 0;
  double particle_steps_per_s = 0.0;  // median over the windows
  double best_particle_steps_per_s = 0.0;
  double wall_s_per_period = 0.0;
  std::uint64_t steps = 0, rebuilds = 0;
  double pairs_per_particle = 0.0;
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

CaseResult run_case(const std::string& name, const Scene& scene, double dt, double particle_steps) {
  System system(scene);
  VelocityVerlet verlet(dt);
  const std::size_t n = system.particles().size();
  // Warm-up: 100 steps (first rebuilds, caches), not timed.
  for (int k = 0; k < 100; ++k) verlet.step(system);
  const std::uint64_t rebuilds0 = system.neighbor_search().build_count();
  constexpr int kWindows = 5;
  const auto steps_per_window = static_cast<std::uint64_t>(std::max(20.0, particle_steps / kWindows / static_cast<double>(n)));
  std::vector<double> rates;
  for (int w = 0; w < kWindows; ++w) {
    const auto start = std::chrono::steady_clock::now();
    for (std::uint64_t k = 0; k < steps_per_window; ++k) verlet.step(system);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    rates.push_back(static_cast<double>(steps_per_window * n) / seconds);
  }
  std::sort(rates.begin(), rates.end());
  CaseResult r;
  r.name = name;
  r.particles = n;
  r.particle_steps_per_s = rates[kWindows / 2];
  r.best_particle_steps_per_s = rates.back();
  const double period = scene.vibration ? 1.0 / scene.vibration->frequency_hz : 0.01;
  r.wall_s_per_period = period / dt * static_cast<double>(n) / r.particle_steps_per_s;
  r.steps = steps_per_window * kWindows;
  r.rebuilds = system.neighbor_search().build_count() - rebuilds0;
  std::size_t pairs = 0;
  for (const auto& term : system.pair_terms()) pairs += term->count_contacts(system.particles(), system.images());
  r.pairs_per_particle = static_cast<double>(pairs) / static_cast<double>(n);
  r.peak_rss_mb = peak_rss_mb();
  return r;
}

void print(const CaseResult& r) {
  std::printf("%-34s %8zu %12.3g %12.3g %11.3g %7llu %8llu %9.2f %9.1f\n", r.name.c_str(), r.particles,
              r.particle_steps_per_s, r.best_particle_steps_per_s, r.wall_s_per_period,
              static_cast<unsigned long long>(r.steps), static_cast<unsigned long long>(r.rebuilds),
              r.pairs_per_particle, r.peak_rss_mb);
  std::fflush(stdout);
}

}  // namespace

int bench_command(const BenchRequest& request) {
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
  std::printf("dem bench: fixed step dt = %.4g s, %.3g particle-steps per case (5 timed windows after 100 warm-up "
              "steps), from the initial lattice\n",
              request.dt_s, request.particle_steps);
  std::printf("%-34s %8s %12s %12s %11s %7s %8s %9s %9s\n", "case", "N", "p-steps/s", "best", "s/period", "steps",
              "rebuilds", "contacts/N", "peak MB");
  try {
    const CaseResult cohesive = run_case("paper scene (JKR agglomerate)", paper, request.dt_s, request.particle_steps);
    print(cohesive);
    const CaseResult plain = run_case("paper bed without cohesion", without_cohesion(paper), request.dt_s, request.particle_steps);
    print(plain);
    std::printf("ratio non-cohesive / cohesive speed: %.3f\n", plain.particle_steps_per_s / cohesive.particle_steps_per_s);
    if (request.large_bed) {
      const CaseResult big = run_case("64 x 64 x 64 bed (JKR agglomerate)", large, request.dt_s, request.particle_steps);
      print(big);
      std::printf("cost per particle-step, 64^3 bed / paper bed: %.3f\n",
                  cohesive.particle_steps_per_s / big.particle_steps_per_s);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem bench: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace dem
