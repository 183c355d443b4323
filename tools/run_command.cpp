// `dem run SCENE.toml [--set key=value]... [--out FILE.h5]`: the main job.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <memory>

#include "commands.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/multirate.hpp"
#include "dem/io/run_writer.hpp"
#include "dem/numerical_error.hpp"
#include "dem/observables.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "progress_line.hpp"

#ifndef DEM_VERSION
#define DEM_VERSION "unknown"
#endif

namespace dem {

namespace {

std::string default_output_path(const std::string& scene_path) {
  return std::filesystem::path(scene_path).stem().string() + ".h5";
}

RunMetadata metadata_of(const Scene& scene, const System& system, const Integrator& integrator) {
  RunMetadata m;
  m.scene_toml = scene.resolved_toml;
  m.version = DEM_VERSION;
  m.n_particles = system.particles().size();
  m.n0 = system.cohesive_particles().size();
  m.d_m = system.reference_diameter();
  m.phi = energy_ratio(scene);
  m.amplitude_m = scene.vibration ? scene.vibration->amplitude_m : 0.0;
  m.frequency_hz = scene.vibration ? scene.vibration->frequency_hz : 0.0;
  m.integrator = integrator.kind();
  m.dt_s = integrator.next_step_size();
  return m;
}

// Particle data in id order (the engine may hold them in another order).
void write_snapshot(RunWriter& writer, const System& system) {
  const ParticleArrays& p = system.particles();
  std::vector<Vec3> x(p.size()), v(p.size());
  std::vector<std::int32_t> type(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    x[p.id[i]] = p.position[i];
    v[p.id[i]] = p.velocity[i];
    type[p.id[i]] = static_cast<std::int32_t>(p.material[i]);
  }
  writer.write_snapshot(system.time(), x, v, type);
}

}  // namespace

int run_command(const RunRequest& request) {
  // Everything that can be wrong with the input is found before the output file exists.
  Scene scene;
  std::unique_ptr<System> system;
  std::unique_ptr<Integrator> integrator;
  try {
    scene = load_scene_file(request.scene_path, request.overrides);
    system = std::make_unique<System>(scene);
    integrator = make_integrator(scene, *system);
  } catch (const SceneError& e) {
    std::fprintf(stderr, "dem: %s\n", e.what());
    return 2;
  } catch (const NumericalError& e) {
    std::fprintf(stderr, "dem: %s: the initial state is not usable: %s\n", request.scene_path.c_str(), e.what());
    return 2;
  }

  const std::string output_path = request.output_path.empty() ? default_output_path(request.scene_path) : request.output_path;
  std::unique_ptr<RunWriter> writer;
  try {
    writer = std::make_unique<RunWriter>(output_path, metadata_of(scene, *system, *integrator), sample_columns());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem: cannot write the output: %s\n", e.what());
    return 1;
  }

  // The effective settings of an adaptive integrator (the resolved scene holds what was
  // given; the ceiling of the macro step may be the integrator's default).
  if (const auto* multirate = dynamic_cast<const Multirate*>(integrator.get())) {
    writer->set_attribute("integrator_base_dt", multirate->settings().base_step_s);
    writer->set_attribute("integrator_max_dt", multirate->settings().max_step_s);
    writer->set_attribute("integrator_tolerance", multirate->settings().substeps.tolerance);
    writer->set_attribute("integrator_min_dt", multirate->settings().substeps.min_step_s);
  }

  const auto wall_start = std::chrono::steady_clock::now();
  const graph::BondNetwork* bonds = system->bonds();
  std::size_t events_written = 0;
  const std::size_t bonds_at_start = bonds ? bonds->bond_count() : 0;
  const double end_time = scene.end_time_s;
  const double sample_interval = scene.series_interval_s;
  const double period = scene.vibration ? 1.0 / scene.vibration->frequency_hz : 0.0;
  std::uint64_t samples_taken = 0, snapshots_taken = 0;
  double last_sample_time = -1.0;
  ProgressLine progress(request.progress);

  // One sample: /series row, new events, snapshot when due, then flush (so an interrupted
  // run's file holds everything up to here).
  auto take_sample = [&] {
    system->check_speeds();
    writer->append_sample(sample_values(measure(*system)));
    if (bonds) {
      writer->append_events(bonds->events().subspan(events_written));
      events_written = bonds->event_count();
    }
    if (scene.snapshot_interval_s &&
        system->time() >= static_cast<double>(snapshots_taken) * *scene.snapshot_interval_s - 1e-9 * sample_interval) {
      write_snapshot(*writer, *system);
      ++snapshots_taken;
    }
    writer->flush();
    last_sample_time = system->time();
    ++samples_taken;
  };

  int status = 0;
  try {
    take_sample();
    // Advance in chunks of about 2e6 particle-steps (tens of ms) so the progress line moves.
    const std::uint64_t chunk = std::max<std::uint64_t>(1, 2'000'000 / system->particles().size());
    while (integrator->advance_to(*system, std::min(static_cast<double>(samples_taken) * sample_interval, end_time),
                                  chunk) > 0) {
      if (system->time() >= static_cast<double>(samples_taken) * sample_interval * (1.0 - 1e-12)) take_sample();
      progress.update([&] {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
        const double done = system->time() / end_time;
        return fmt::format("t = {:.4g} s ({:.1f}%){}  bonds {}  events {}  {:.3g} particle-steps/s  ETA {:.0f} s",
                           system->time(), 100.0 * done,
                           period > 0 ? fmt::format("  t* = {:.4f}", system->time() / period) : std::string(),
                           bonds ? bonds->bond_count() : 0, bonds ? bonds->event_count() : 0,
                           static_cast<double>(integrator->stats().particle_steps) / std::max(elapsed, 1e-9),
                           elapsed * (1.0 - done) / std::max(done, 1e-9));
      });
    }
    if (system->time() != last_sample_time) take_sample();
    progress.finish();
    for (const auto& [name, value] : integrator->report()) writer->set_attribute("integrator_" + name, value);
    writer->finish();
  } catch (const NumericalError& e) {
    progress.finish();
    std::fprintf(stderr, "dem: numerical trouble, run stopped: %s\n", e.what());
    std::fprintf(stderr, "dem: %s holds the run up to t = %.9g s (marked incomplete)\n", output_path.c_str(),
                 last_sample_time);
    status = 1;
  } catch (const std::exception& e) {
    progress.finish();
    std::fprintf(stderr, "dem: run failed at t = %.9g s: %s\n", system->time(), e.what());
    status = 1;
  }
  if (bonds && events_written < bonds->event_count()) {
    // Events after the last sample of a failed run are still worth keeping.
    try {
      writer->append_events(bonds->events().subspan(events_written));
      writer->flush();
    } catch (const std::exception&) {
    }
  }
  writer.reset();

  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  std::size_t formed = 0, formed_at_start = 0;
  if (bonds)
    for (const auto& e : bonds->events())
      if (e.kind == graph::BondEventKind::formed) {
        ++formed;
        formed_at_start += e.time_s == 0.0;
      }
  const std::size_t n_events = bonds ? bonds->event_count() : 0;
  const IntegratorStats& stats = integrator->stats();
  std::printf("dem run: %s -> %s%s\n", request.scene_path.c_str(), output_path.c_str(), status ? " (incomplete)" : "");
  std::printf("  particles %zu, agglomerate N0 = %zu, integrator %s, dt = %.4g s\n", system->particles().size(),
              system->cohesive_particles().size(), integrator->kind().c_str(), integrator->next_step_size());
  std::printf("  simulated %.6g s%s in %llu steps, %llu samples\n", system->time(),
              period > 0 ? fmt::format(" ({:.4g} periods)", system->time() / period).c_str() : "",
              static_cast<unsigned long long>(stats.macro_steps), static_cast<unsigned long long>(samples_taken));
  if (bonds) {
    std::printf("  bonds: %zu at start, %zu at end; events: %zu formed (%zu at t = 0), %zu ruptured\n", bonds_at_start,
                bonds->bond_count(), formed, formed_at_start, n_events - formed);
    std::printf("  largest bonded cluster: %zu of %zu\n", bonds->largest_cluster_size(), bonds->member_count());
  }
  if (integrator->kind() != "fixed") {
    std::string line = "  integrator:";
    for (const auto& [name, value] : integrator->report())
      line += fmt::format(" {} {}{}", name, name == "saved_fraction" ? fmt::format("{:.3f}", value) : fmt::format("{:.0f}", value), ",");
    line.pop_back();
    std::printf("%s\n", line.c_str());
  }
  std::printf("  wall time %.3f s, %.3g particle-steps/s, %llu neighbour rebuilds\n", wall_s,
              static_cast<double>(stats.particle_steps) / std::max(wall_s, 1e-9),
              static_cast<unsigned long long>(system->neighbor_search().build_count()));
  return status;
}

}  // namespace dem
