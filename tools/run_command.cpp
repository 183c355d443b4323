// `dem run SCENE.toml [--set key=value]... [--out FILE.h5] [--force] [--log FILE]
// [--checkpoint-every SECONDS]`: the main job.
// `dem run --resume FILE.h5 [--set run.periods=P | --set run.time=T]`: continue a run from
// its latest checkpoint, in place (docs/output.md, "/checkpoint"; docs/reliability.md).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <fmt/format.h>
#include <memory>
#include <optional>
#include <span>
#include <unistd.h>

#include "commands.hpp"
#include "dem/integrators/hybrid.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/multirate.hpp"
#include "dem/integrators/run_loop.hpp"
#include "dem/io/run_file_check.hpp"
#include "dem/io/run_writer.hpp"
#include "dem/io/system_snapshot.hpp"
#include "dem/io/writer_process.hpp"
#include "dem/numerical_error.hpp"
#include "dem/observables.hpp"
#include "dem/parallel/threads.hpp"
#include "dem/scene/initial_state.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "output_file_check.hpp"
#include "progress_line.hpp"
#include "run_log.hpp"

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
  m.phi = scene.vibration && scene.vibration->phi ? *scene.vibration->phi : energy_ratio(scene);  // phi as given
  m.amplitude_m = scene.vibration ? scene.vibration->amplitude_m : 0.0;
  m.frequency_hz = scene.vibration ? scene.vibration->frequency_hz : 0.0;
  m.integrator = integrator.kind();
  m.dt_s = integrator.next_step_size();
  return m;
}

// Particle data in id order, with what a viewer colours by (docs/output.md, "/snapshots").
void write_snapshot(WriterProcess& writer, const System& system) {
  const SnapshotData s = snapshot_of(system);
  writer.write_snapshot(s.t_s, s.position_m, s.velocity_m_per_s, s.type, extras_of(s));
}

// SIGINT / SIGTERM: the first one asks the run loop to stop at its next sample with a
// checkpoint; a second one stops the process at once (default action). Only the flag is set
// here: no HDF5, no stdio.
volatile std::sig_atomic_t g_stop_signal = 0;

extern "C" void on_stop_signal(int sig) {
  if (g_stop_signal != 0) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_stop_signal = sig;
}

// Installs the handlers for the life of the run; restores the previous ones.
class StopSignals {
 public:
  StopSignals() {
    g_stop_signal = 0;
    struct sigaction action {};
    action.sa_handler = on_stop_signal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    sigaction(SIGINT, &action, &old_int_);
    sigaction(SIGTERM, &action, &old_term_);
  }
  ~StopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  int pending() const { return g_stop_signal; }

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

const char* signal_name(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "signal"; }

// The next checkpoint index after a checkpoint at t: checkpoints fall at the first sample at
// or after each multiple of the interval (a function of t alone, so a resumed run keeps the
// schedule of the uninterrupted one).
std::uint64_t next_checkpoint_index(double t, double interval) {
  return static_cast<std::uint64_t>(std::floor(t / interval * (1.0 + 1e-12))) + 1;
}

// Particles advanced, summed over macro steps: those integrated and those the hybrid
// integrator flew ballistically (N per macro step whatever the integrator).
struct ParticleSteps {
  std::uint64_t integrated = 0, ballistic = 0;
  std::uint64_t total() const { return integrated + ballistic; }
};
ParticleSteps particle_steps_of(const Integrator& integrator) {
  ParticleSteps p;
  p.integrated = integrator.stats().particle_steps;
  if (const auto* hybrid = dynamic_cast<const Hybrid*>(&integrator)) p.ballistic = hybrid->hybrid_stats().free_particle_steps;
  return p;
}

}  // namespace

int run_command(const RunRequest& request) {
  const bool resuming = !request.resume_path.empty();
  // Everything that can be wrong with the input is found before the output file is touched.
  Scene scene;
  std::unique_ptr<System> system;
  std::unique_ptr<Integrator> integrator;
  RunFile file;
  std::string output_path;
  std::optional<ResumePoint> resume_point;
  const std::string display = resuming ? request.resume_path : request.scene_path;
  std::unique_ptr<WriterProcess> writer;
  auto start_writer = [&] {  // before the System exists (see WriterProcess())
    try {
      writer = std::make_unique<WriterProcess>(WriterOptions{.checksums = request.checksums});
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dem: cannot write the output: %s\n", e.what());
      return false;
    }
    return true;
  };
  // The process's threads: --threads, else the scene's run.threads, else OMP_NUM_THREADS, else all cores. Not
  // part of the run (results do not depend on it): neither stored nor checked at resume.
  auto use_threads = [&](const Scene& s) {
    set_thread_count(request.threads > 0 ? request.threads : s.threads.value_or(default_thread_count()));
  };
  auto log_path_usable = [&] {
    if (request.log_path.empty()) return true;
    auto problem = folder_problem(request.log_path);
    if (!problem && std::filesystem::is_directory(request.log_path)) problem = "it is a folder; give a file name";
    if (problem) std::fprintf(stderr, "dem: --log %s: %s\n", request.log_path.c_str(), problem->c_str());
    return !problem;
  };
  std::size_t samples_in_file = 0;  // of a resumed run, for the report
  try {
    if (resuming) {
      output_path = request.resume_path;
      if (!request.scene_path.empty() || !request.output_path.empty()) {
        std::fprintf(stderr, "dem: --resume continues FILE.h5 in place: give no scene file and no --out\n");
        return 2;
      }
      for (const std::string& o : request.overrides) {
        const std::string key = o.substr(0, o.find('='));
        if (key != "run.periods" && key != "run.time") {
          std::fprintf(stderr,
                       "dem: --resume %s: --set %s refused: a resumed run keeps its scene; only run.periods or "
                       "run.time may be set (to extend the run)\n",
                       output_path.c_str(), key.c_str());
          return 2;
        }
      }
      // Read whole first, in a child: a file damaged by a kill of its writer can crash HDF5,
      // and damaged raw data shows only when its chunk is read (its checksum fails).
      auto refuse = [&](const std::string& problem) {
        const bool locked = problem.find("unable to lock file") != std::string::npos;
        std::fprintf(stderr, "dem: cannot resume %s: %s%s\n", output_path.c_str(), problem.c_str(),
                     locked ? " (is a dem run still writing it?)" : "");
        return 2;
      };
      if (const auto problem = check_run_file_in_child(output_path).problem) return refuse(problem->text());
      if (!log_path_usable()) return 2;
      try {
        file = read_run_file(output_path);
      } catch (const std::exception& e) {
        return refuse(e.what());
      }
      samples_in_file = file.series_length;
      scene = load_scene_text(file.scene_toml, output_path + " (scene attribute)", request.overrides);
      // The state comes from the checkpoint; but an agglomerate selected as the particles
      // nearest the centre in an imported state needs that state again to know its members.
      if (scene.agglomerate_nearest && scene.initial_state_path) {
        import_initial_state(scene, *scene.initial_state_path);
        select_nearest_agglomerate(scene);
      }
      if (!start_writer()) return 1;
      use_threads(scene);
      system = std::make_unique<System>(scene);
      integrator = make_integrator(scene, *system);
      ResumePoint at;
      if (file.checkpoint) {
        try {
          system->load_state(file.checkpoint->system, file.events);
          integrator->load_state(file.checkpoint->integrator);
          at.samples = file.checkpoint->run.count("samples");
          at.events = file.checkpoint->run.count("events");
          at.snapshots = file.checkpoint->run.count("snapshots");
          const std::string& version = file.checkpoint->run.get<std::string>("dem_version");
          if (version != DEM_VERSION) {
            std::fprintf(stderr,
                         "dem: warning: %s was checkpointed by dem %s, this is dem %s: the run continues, but not "
                         "necessarily bit for bit as it would have\n",
                         output_path.c_str(), version.c_str(), DEM_VERSION);
          }
        } catch (const std::exception& e) {
          std::fprintf(stderr, "dem: cannot resume %s: %s\n", output_path.c_str(), e.what());
          return 2;
        }
        const double t = system->time();
        if (file.complete == 1 && request.overrides.empty()) {
          std::printf("dem run: %s is complete (t = %.9g s); nothing to do (extend it with --set run.periods=... or "
                      "--set run.time=...)\n",
                      output_path.c_str(), t);
          return 0;
        }
        // Runs now end at their end time; a file written before that (dem 0.1.0 before the time
        // grid) may hold a checkpoint up to one step past it.
        if (t > scene.end_time_s + integrator->next_step_size()) {
          std::fprintf(stderr, "dem: cannot resume %s: its checkpoint is at t = %.9g s, after the end time %.9g s\n",
                       output_path.c_str(), t, scene.end_time_s);
          return 2;
        }
      }
      if (!request.overrides.empty()) at.scene_toml = scene.resolved_toml;
      resume_point = at;
    } else {
      scene = load_scene_file(request.scene_path, request.overrides);
      output_path = request.output_path.empty() ? default_output_path(request.scene_path) : request.output_path;
      if (const auto problem = run_file_problem(output_path, request.force)) {
        std::fprintf(stderr, "dem: %s %s: %s\n", request.output_path.empty() ? "output (default)" : "--out",
                     output_path.c_str(), problem->c_str());
        return 2;
      }
      if (!log_path_usable()) return 2;
      if (!start_writer()) return 1;
      use_threads(scene);
      system = std::make_unique<System>(scene);
      integrator = make_integrator(scene, *system);
    }
  } catch (const SceneError& e) {
    std::fprintf(stderr, "dem: %s\n", e.what());
    return 2;
  } catch (const NumericalError& e) {
    std::fprintf(stderr, "dem: %s: the initial state is not usable: %s\n", display.c_str(), e.what());
    return 2;
  }

  // The batch log: everything about the input is known good now.
  std::unique_ptr<RunLog> run_log;
  try {
    run_log = std::make_unique<RunLog>(request.batch_log && !isatty(fileno(stdout)), request.log_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem: %s\n", e.what());
    return 1;
  }
  try {
    if (resume_point)
      writer->resume(output_path, sample_columns(system->rotates()), *resume_point);
    else
      writer->create(output_path, metadata_of(scene, *system, *integrator), sample_columns(system->rotates()));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem: cannot write the output: %s\n", e.what());
    return 1;
  }
  StopSignals stop;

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
  const std::size_t bonds_at_start = bonds ? bonds->bond_count() : 0;
  const double end_time = scene.end_time_s;
  const double sample_interval = scene.series_interval_s;
  const double checkpoint_interval = scene.checkpoint_interval_s;
  const double period = scene.vibration ? 1.0 / scene.vibration->frequency_hz : 0.0;
  std::uint64_t snapshots_taken = 0, next_checkpoint = 0;
  RunLoop::Position loop_start;
  const bool from_checkpoint = resuming && file.checkpoint.has_value();
  if (from_checkpoint) {
    const StateRecord& run = file.checkpoint->run;
    loop_start.samples_taken = run.count("samples");
    loop_start.events_handed = run.count("events");
    loop_start.last_sample_time_s = run.real("last_sample_time");
    snapshots_taken = run.count("snapshots");
    next_checkpoint = next_checkpoint_index(system->time(), checkpoint_interval);
  }
  file = RunFile{};  // the event log now lives in the bond network
  const double start_time = system->time();
  const ParticleSteps particle_steps_at_start = particle_steps_of(*integrator);
  double last_checkpoint_time = from_checkpoint ? system->time() : -1.0;
  auto last_checkpoint_wall = std::chrono::steady_clock::now();
  ProgressLine progress(request.progress);

  // One sample: /series row, new events, snapshot when due (the writer flushes after it, so
  // an interrupted run's file holds everything up to here).
  struct FileObserver final : RunObserver {
    std::function<void(const System&, std::span<const graph::BondEvent>)> write;
    void on_sample(const System& s, std::span<const graph::BondEvent> events) override { write(s, events); }
  } file_observer;
  file_observer.write = [&](const System& sys, std::span<const graph::BondEvent> events) {
    if (!events.empty()) writer->append_events(events);
    const Sample sample = measure(sys);
    writer->append_sample(sample_values(sample));
    if (run_log->enabled()) run_log->line(sample, integrator->stats().macro_steps);
    if (scene.snapshot_interval_s &&
        sys.time() >= static_cast<double>(snapshots_taken) * *scene.snapshot_interval_s - 1e-9 * sample_interval) {
      write_snapshot(*writer, sys);
      ++snapshots_taken;
    }
  };
  RunLoop loop(*system, *integrator, sample_interval, end_time, loop_start);
  loop.add_observer(file_observer);
  // A checkpoint, only ever right after a sample: there every integrator has closed its
  // block, and an uninterrupted run has a block boundary at the same place.
  auto take_checkpoint = [&] {
    Checkpoint c;
    c.run.set("samples", loop.position().samples_taken, "1", "/series length at the checkpoint");
    c.run.set("events", std::uint64_t{loop.position().events_handed}, "1", "/events length at the checkpoint");
    c.run.set("snapshots", snapshots_taken, "1", "snapshots written before the checkpoint");
    c.run.set("last_sample_time", loop.position().last_sample_time_s, "s");
    c.run.set("time", system->time(), "s");
    c.run.set("dem_version", std::string(DEM_VERSION));
    system->save_state(c.system);
    integrator->save_state(c.integrator);
    writer->write_checkpoint(c);
    next_checkpoint = next_checkpoint_index(system->time(), checkpoint_interval);
    last_checkpoint_time = system->time();
    last_checkpoint_wall = std::chrono::steady_clock::now();
  };
  // Due on the simulated-time schedule (output.checkpoint_interval), or when the wall time
  // since the last one reaches --checkpoint-every: a kill loses at most about that much work.
  auto checkpoint_due = [&] {
    const bool wall_due = request.checkpoint_every_s > 0.0 &&
                          std::chrono::duration<double>(std::chrono::steady_clock::now() - last_checkpoint_wall).count() >=
                              request.checkpoint_every_s;
    return wall_due ||
           system->time() >= static_cast<double>(next_checkpoint) * checkpoint_interval * (1.0 - 1e-12);
  };

  int status = 0;
  int stopped_by = 0;
  bool stop_announced = false;
  try {
    if (run_log->enabled()) run_log->header();
    if (!from_checkpoint) {
      loop.take_sample();
      take_checkpoint();
    }
    // Advance in chunks of about 2e6 particle-steps (tens of ms) so the progress line moves.
    const std::uint64_t chunk = std::max<std::uint64_t>(1, 2'000'000 / system->particles().size());
    for (;;) {
      if (stop.pending() != 0 && loop.at_sample()) break;  // at a sample: stop here
      const RunLoop::Step step = loop.advance(chunk);
      if (step == RunLoop::Step::finished) break;
      if (step == RunLoop::Step::sampled && (checkpoint_due() || stop.pending() != 0)) take_checkpoint();
      if (stop.pending() != 0 && !stop_announced) {
        progress.finish();
        std::fprintf(stderr, "dem: %s: stopping at the next sample with a checkpoint (send it again to stop at once)\n",
                     signal_name(stop.pending()));
        stop_announced = true;
      }
      progress.update([&] {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
        const double done = (system->time() - start_time) / std::max(end_time - start_time, 1e-300);
        return fmt::format("t = {:.4g} s ({:.1f}%){}  bonds {}  events {}  {:.3g} particle-steps/s  ETA {:.0f} s",
                           system->time(), 100.0 * system->time() / end_time,
                           period > 0 ? fmt::format("  t* = {:.4f}", system->time() / period) : std::string(),
                           bonds ? bonds->bond_count() : 0, bonds ? bonds->event_count() : 0,
                           static_cast<double>(particle_steps_of(*integrator).total() - particle_steps_at_start.total()) /
                               std::max(elapsed, 1e-9),
                           elapsed * (1.0 - done) / std::max(done, 1e-9));
      });
    }
    progress.finish();
    if (stop.pending() != 0 && system->time() < end_time * (1.0 - 1e-12)) {
      // Stopped by a signal at a sample: its checkpoint was just written.
      if (last_checkpoint_time != system->time()) take_checkpoint();
      writer->close();
      stopped_by = stop.pending();
      status = 128 + stopped_by;
    } else {
      if (!loop.at_sample()) loop.take_sample();
      if (last_checkpoint_time != system->time()) take_checkpoint();  // so that the run can be extended
      for (const auto& [name, value] : integrator->report()) writer->set_attribute("integrator_" + name, value);
      writer->finish();
    }
  } catch (const NumericalError& e) {
    progress.finish();
    std::fprintf(stderr, "dem: numerical trouble, run stopped: %s\n", e.what());
    std::fprintf(stderr, "dem: %s holds the run up to t = %.9g s (marked incomplete)\n", output_path.c_str(),
                 loop.position().last_sample_time_s);
    status = 1;
  } catch (const WriterError& e) {
    progress.finish();
    std::fprintf(stderr, "dem: cannot write %s: %s\n", output_path.c_str(), e.what());
    if (e.out_of_space())
      std::fprintf(stderr,
                   "dem: %s is marked incomplete and holds the run up to its last good flush; free some space and "
                   "continue it with: dem run --resume %s\n",
                   output_path.c_str(), output_path.c_str());
    status = 1;
  } catch (const std::exception& e) {
    progress.finish();
    std::fprintf(stderr, "dem: run failed at t = %.9g s: %s\n", system->time(), e.what());
    status = 1;
  }
  if (status == 1 && bonds && loop.position().events_handed < bonds->event_count()) {
    // Events after the last sample of a failed run are still worth keeping.
    try {
      writer->append_events(bonds->events().subspan(loop.position().events_handed));
    } catch (const std::exception&) {
    }
  }
  try {
    writer->close();  // no-op after finish() or close()
  } catch (const std::exception& e) {
    if (status == 0) {
      std::fprintf(stderr, "dem: cannot write %s: %s\n", output_path.c_str(), e.what());
      status = 1;
    }
  }
  writer.reset();
  if (stopped_by != 0) {
    std::fprintf(stderr,
                 "dem: %s: stopped at t = %.9g s with a checkpoint; %s is marked incomplete. Continue with: dem run "
                 "--resume %s\n",
                 signal_name(stopped_by), system->time(), output_path.c_str(), output_path.c_str());
  }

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
  std::printf("dem run: %s -> %s%s\n", resuming ? "(resumed)" : request.scene_path.c_str(), output_path.c_str(),
              status ? " (incomplete)" : "");
  if (resuming) {
    // The samples after the checkpoint were cut from the file and are computed again.
    if (from_checkpoint) {
      const std::uint64_t at = resume_point->samples;
      const std::uint64_t recomputed = samples_in_file > at ? samples_in_file - at : 0;
      std::printf("  resumed from the checkpoint at t = %.9g s (sample %llu; the file held %zu samples, %llu after the "
                  "checkpoint are recomputed)\n",
                  start_time, static_cast<unsigned long long>(at), samples_in_file,
                  static_cast<unsigned long long>(recomputed));
    } else {
      std::printf("  resumed from the start: the file had no checkpoint (its %zu samples are recomputed)\n",
                  samples_in_file);
    }
  }
  std::printf("  particles %zu, agglomerate N0 = %zu, integrator %s, dt = %.4g s\n", system->particles().size(),
              system->cohesive_particles().size(), integrator->kind().c_str(), integrator->next_step_size());
  std::printf("  simulated %.6g s%s in %llu steps, %llu samples\n", system->time(),
              period > 0 ? fmt::format(" ({:.4g} periods)", system->time() / period).c_str() : "",
              static_cast<unsigned long long>(stats.macro_steps), static_cast<unsigned long long>(loop.position().samples_taken));
  if (bonds) {
    std::printf("  bonds: %zu at %s, %zu at end; events: %zu formed (%zu at t = 0), %zu ruptured\n", bonds_at_start,
                resuming ? "resume" : "start", bonds->bond_count(), formed, formed_at_start, n_events - formed);
    std::printf("  largest bonded cluster: %zu of %zu\n", bonds->largest_cluster_size(), bonds->member_count());
  }
  if (integrator->kind() != "fixed") {
    std::string line = "  integrator:";
    for (const auto& [name, value] : integrator->report())
      line += fmt::format(" {} {}{}", name, name == "saved_fraction" ? fmt::format("{:.3f}", value) : fmt::format("{:.0f}", value), ",");
    line.pop_back();
    std::printf("%s\n", line.c_str());
  }
  // Every particle advanced counts, integrated or flown ballistically: the hybrid's saved work
  // shows as speed, comparable with a fixed run's.
  const ParticleSteps particle_steps_now = particle_steps_of(*integrator);
  const std::uint64_t advanced = particle_steps_now.total() - particle_steps_at_start.total();
  const std::uint64_t ballistic = particle_steps_now.ballistic - particle_steps_at_start.ballistic;
  std::printf("  wall time %.3f s, %.3g particle-steps/s (%.1f %% ballistic; %llu particle-steps), %llu neighbour "
              "rebuilds, %llu re-centred\n",
              wall_s, static_cast<double>(advanced) / std::max(wall_s, 1e-9),
              advanced ? 100.0 * static_cast<double>(ballistic) / static_cast<double>(advanced) : 0.0,
              static_cast<unsigned long long>(advanced),
              static_cast<unsigned long long>(system->neighbor_search().build_count()),
              static_cast<unsigned long long>(system->neighbor_search().recentre_count()));
  return status;
}

}  // namespace dem
