// `dem study breakage`: the paper's section 3.3. The paper's scene is run at each energy
// ratio phi; the largest cluster N/N0 (by bonds and by geometric contact), the agglomerate's
// kinetic energy and the bed's height are sampled every `sample_t_star` periods; the
// first-order rate constant k_d is fitted to ln(N/N0) from t* = 0.02 until the agglomerate
// is fully broken (dem/analysis/breakage_rate.hpp), and ln k_d to phi. Every bond event of
// every run goes to the event log. Writes, in the report folder:
//   breakage.md            the fits, per phi and against phi
//   breakage_series.csv    phi, t*, N/N0 by bonds and by contacts, KE / (4 pi d^2 gamma), COM / d
//   breakage_fits.csv      phi, criterion (bonds | contacts), k_d and its standard error, window, R^2
//   breakage_events.csv    phi, t, t*, i, j, kind (formed | ruptured), overlap, normal velocity
//   breakage.png           (tools/plot_breakage.py) the paper's Figs. 2, 6 and 7
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <unistd.h>
#include <utility>
#include <vector>

#include "commands.hpp"
#include "dem/analysis/breakage_rate.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/numerical_error.hpp"
#include "dem/observables.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"

namespace dem {

namespace {

namespace fs = std::filesystem;
using analysis::BreakageFit;

struct SeriesPoint {
  double t_star, bonds, contacts, ke, com;
};

struct PhiRun {
  double phi = 0.0;
  std::vector<SeriesPoint> series;
  std::vector<graph::BondEvent> events;
  BreakageFit by_bonds, by_contacts;
  double period_s = 0.0;
  std::size_t n0 = 0;
  double seconds = 0.0;
};

std::vector<std::string> with_phi(const BreakageStudyRequest& request, double phi) {
  std::vector<std::string> o = request.overrides;
  o.push_back(fmt::format("vibration.phi={}", phi));
  o.push_back(fmt::format("run.periods={}", request.periods));
  return o;
}

// What the study needs of a scene beyond what the loader checks.
Scene study_scene(const BreakageStudyRequest& request, double phi) {
  Scene scene = load_scene_file(request.scene_path, with_phi(request, phi));
  if (!scene.vibration || scene.vibration->frequency_hz <= 0.0)
    throw SceneError(request.scene_path, "vibration", "the breakage study needs a vibrating wall");
  std::size_t cohesive = 0;
  for (const ParticleSpec& p : scene.particles) cohesive += scene.materials[p.material].cohesive ? 1 : 0;
  if (cohesive < 2 || !scene.jkr)
    throw SceneError(request.scene_path, "particles.agglomerate", "the breakage study needs an agglomerate");
  return scene;
}

PhiRun run_phi(const BreakageStudyRequest& request, const Scene& scene, double phi, bool show_progress) {
  const auto start = std::chrono::steady_clock::now();
  System system(scene);
  auto integrator = make_integrator(scene, system);
  PhiRun run;
  run.phi = phi;
  run.period_s = 1.0 / scene.vibration->frequency_hz;
  run.n0 = system.cohesive_particles().size();
  const double dt_sample = request.sample_t_star * run.period_s;
  const auto samples = static_cast<long>(std::floor(scene.end_time_s / dt_sample * (1.0 + 1e-12)));
  for (long k = 0; k <= samples; ++k) {
    const double t = static_cast<double>(k) * dt_sample;
    while (integrator->advance_to(system, t, 1'000'000) > 0) {
    }
    const Sample s = measure(system);
    run.series.push_back({s.t_star, s.cluster_fraction_bonds, s.cluster_fraction_contacts,
                          s.ke_agglomerate_over_surface, s.com_z_over_d});
    if (show_progress)
      std::fprintf(stderr, "\rphi %g: t* = %.3f of %.3f", phi, s.t_star, scene.end_time_s / run.period_s);
  }
  if (show_progress) std::fprintf(stderr, "\r\033[K");
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  run.events.assign(system.bonds()->events().begin(), system.bonds()->events().end());
  analysis::BreakageFitOptions options;
  options.fit_from_t_star = request.fit_from_t_star;
  // Fully broken: the largest cluster holds one particle (1/N0, with round-off room).
  options.broken_fraction = (1.0 + 1e-9) / static_cast<double>(run.n0);
  std::vector<double> t, bonds, contacts;
  for (const SeriesPoint& p : run.series) {
    t.push_back(p.t_star);
    bonds.push_back(p.bonds);
    contacts.push_back(p.contacts);
  }
  run.by_bonds = analysis::fit_breakage_rate(t, bonds, options);
  run.by_contacts = analysis::fit_breakage_rate(t, contacts, options);
  return run;
}

std::string describe(const BreakageFit& f) {
  if (!f.valid) return "no fit (" + f.reason + ")";
  if (f.constant) return "0 (N constant)";
  return fmt::format("{:.4g} ± {:.2g}", f.k_d, f.k_d_stderr);
}

std::string window(const BreakageFit& f) {
  if (!f.valid) return "";
  return fmt::format("{:.3f} .. {:.3f}{}", f.t_star_first, f.t_star_last, f.reached_broken ? " (broken)" : "");
}

std::string against_phi(const std::vector<PhiRun>& runs, bool bonds) {
  std::vector<double> phi;
  std::vector<BreakageFit> fits;
  for (const PhiRun& r : runs) {
    phi.push_back(r.phi);
    fits.push_back(bonds ? r.by_bonds : r.by_contacts);
  }
  try {
    const analysis::LineFit line = analysis::fit_rate_against_phi(phi, fits);
    return fmt::format("ln k_d = {:.4g} + {:.4g} phi (slope ± {:.2g}, R^2 = {:.3f}, {} values of phi): k_0 = {:.4g}",
                       line.intercept, line.slope, line.slope_stderr, line.r_squared, line.points,
                       std::exp(line.intercept));
  } catch (const std::invalid_argument&) {
    return "no fit: fewer than 2 values of phi with a positive k_d";
  }
}

void write_report(const BreakageStudyRequest& request, const std::vector<PhiRun>& runs, const fs::path& dir) {
  std::ofstream md(dir / "breakage.md");
  md << "# Breakage of the agglomerate against the energy ratio phi\n\n"
     << "Written by `dem study breakage";
  for (const std::string& o : request.overrides) md << " --set " << o;
  md << fmt::format(" --periods {} --sample {} --fit-from {}`", request.periods, request.sample_t_star,
                    request.fit_from_t_star)
     << " on `" << request.scene_path << "`. Each run starts from the scene's initial state; N is the largest "
        "cluster of agglomerate particles, by JKR bonds (the bond network) and by geometric contact r <= d (the "
        "paper's criterion), N0 = "
     << (runs.empty() ? 0 : runs.front().n0)
     << ". k_d is the least-squares slope of -ln(N/N0) against t* = t/T from t* = " << request.fit_from_t_star
     << " until the first sample with N = 1 (\"broken\") or the end of the run, with its standard error; the "
        "paper (section 3.3) fits the same model and finds ln k_d linear in phi.\n\n"
     << "| phi | wall s | bond events | N/N0 by bonds at end | k_d by bonds | window t* | R^2 | N/N0 by contacts at "
        "end | k_d by contacts | window t* | R^2 |\n"
     << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const PhiRun& r : runs) {
    const SeriesPoint& last = r.series.back();
    md << fmt::format("| {} | {:.1f} | {} | {:.3f} | {} | {} | {} | {:.3f} | {} | {} | {} |\n", r.phi, r.seconds,
                      r.events.size(), last.bonds, describe(r.by_bonds), window(r.by_bonds),
                      r.by_bonds.valid && !r.by_bonds.constant ? fmt::format("{:.3f}", r.by_bonds.r_squared) : "", last.contacts,
                      describe(r.by_contacts), window(r.by_contacts),
                      r.by_contacts.valid && !r.by_contacts.constant ? fmt::format("{:.3f}", r.by_contacts.r_squared) : "");
  }
  md << "\nAgainst phi, over the runs with a positive k_d:\n\n"
     << "- by bonds: " << against_phi(runs, true) << "\n"
     << "- by contacts: " << against_phi(runs, false) << "\n\n"
     << "Files: `breakage_series.csv` (every sample), `breakage_events.csv` (every bond event of every run), "
        "`breakage.png` (tools/plot_breakage.py: the agglomerate's kinetic energy, ln N/N0 with the fits, k_d "
        "against phi).\n";

  std::ofstream series(dir / "breakage_series.csv");
  series << "phi,t_star,cluster_fraction_bonds,cluster_fraction_contacts,ke_agglomerate_over_surface,com_z_over_d\n";
  for (const PhiRun& r : runs)
    for (const SeriesPoint& p : r.series)
      series << fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", r.phi, p.t_star, p.bonds, p.contacts, p.ke, p.com);

  std::ofstream fits(dir / "breakage_fits.csv");
  fits << "phi,criterion,valid,k_d,k_d_stderr,intercept,r_squared,t_star_first,t_star_last,points,reached_broken,constant\n";
  for (const PhiRun& r : runs)
    for (const auto& [name, f] : {std::pair<const char*, const BreakageFit*>{"bonds", &r.by_bonds}, {"contacts", &r.by_contacts}})
      fits << fmt::format("{},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{},{},{}\n", r.phi, name, f->valid ? 1 : 0,
                          f->k_d, f->k_d_stderr, f->intercept, f->r_squared, f->t_star_first, f->t_star_last, f->points,
                          f->reached_broken ? 1 : 0, f->constant ? 1 : 0);

  std::ofstream events(dir / "breakage_events.csv");
  events << "phi,t_s,t_star,i,j,kind,overlap_m,normal_velocity_m_per_s\n";
  for (const PhiRun& r : runs)
    for (const graph::BondEvent& e : r.events)
      events << fmt::format("{},{:.17g},{:.17g},{},{},{},{:.17g},{:.17g}\n", r.phi, e.time_s, e.time_s / r.period_s, e.i, e.j,
                            e.kind == graph::BondEventKind::formed ? "formed" : "ruptured", e.overlap_m,
                            e.normal_velocity_m_per_s);
}

}  // namespace

int breakage_study_command(const BreakageStudyRequest& request) {
  if (request.phi.empty() || request.periods <= 0.0 || request.sample_t_star <= 0.0 || request.fit_from_t_star < 0.0) {
    std::fprintf(stderr, "dem study breakage: --phi needs at least one value; --periods and --sample must be > 0, "
                         "--fit-from >= 0\n");
    return 2;
  }
  const fs::path dir(request.report_dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    std::fprintf(stderr, "dem study breakage: cannot use %s as the report folder\n", request.report_dir.c_str());
    return 1;
  }
  const unsigned jobs = std::max(1u, std::min<unsigned>(request.jobs, static_cast<unsigned>(request.phi.size())));
  // One progress line is readable; several runs at once print a line each as they end.
  const bool show_progress = jobs == 1 && ::isatty(STDERR_FILENO) != 0;
  std::vector<Scene> scenes;
  try {
    // Every scene is loaded before the first run: a typo in the last one must not cost the
    // others, and the threads need no HDF5 (particles.from_run reads a file; the HDF5
    // library is not built thread-safe).
    for (double phi : request.phi) scenes.push_back(study_scene(request, phi));
  } catch (const SceneError& e) {
    std::fprintf(stderr, "dem: %s\n", e.what());
    return 2;
  }
  // The runs share nothing (no global state): `jobs` threads take the values of phi in turn.
  std::vector<PhiRun> runs(request.phi.size());
  std::vector<std::string> failures(request.phi.size());
  std::atomic<std::size_t> next{0};
  std::mutex print;
  auto worker = [&] {
    for (std::size_t k = next++; k < request.phi.size(); k = next++) {
      try {
        runs[k] = run_phi(request, scenes[k], request.phi[k], show_progress);
      } catch (const std::exception& e) {  // NumericalError, or a SceneError of System
        failures[k] = e.what();
        const std::lock_guard<std::mutex> lock(print);
        std::fprintf(stderr, "dem study breakage: phi %g: %s\n", request.phi[k], e.what());
        continue;
      }
      const PhiRun& r = runs[k];
      const std::lock_guard<std::mutex> lock(print);
      std::printf("phi %g: %zu bond events, N/N0 at end %.3f (bonds) %.3f (contacts); k_d %s (bonds), %s (contacts); %.1f s\n",
                  r.phi, r.events.size(), r.series.back().bonds, r.series.back().contacts, describe(r.by_bonds).c_str(),
                  describe(r.by_contacts).c_str(), r.seconds);
      std::fflush(stdout);
    }
  };
  std::vector<std::thread> threads;
  for (unsigned t = 1; t < jobs; ++t) threads.emplace_back(worker);
  worker();
  for (std::thread& t : threads) t.join();
  for (std::size_t k = 0; k < failures.size(); ++k)
    if (!failures[k].empty()) {
      std::fprintf(stderr, "dem study breakage: no report: the run at phi %g failed\n", request.phi[k]);
      return 1;
    }
  write_report(request, runs, dir);
  std::printf("against phi, by bonds: %s\n", against_phi(runs, true).c_str());
  std::printf("against phi, by contacts: %s\n", against_phi(runs, false).c_str());
  std::printf("wrote %s, breakage_series.csv, breakage_fits.csv, breakage_events.csv\n", (dir / "breakage.md").string().c_str());
  if (!request.plot_script.empty()) {
    const std::string plot = fmt::format("/usr/bin/python3 {} {} {}", request.plot_script, dir.string(),
                                         (dir / "breakage.png").string());
    if (std::system(plot.c_str()) != 0) {
      std::fprintf(stderr, "dem study breakage: the plot failed (%s)\n", plot.c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace dem
