// `dem study work-precision`: what accuracy costs in time, for each integrator.
//
// (a) The ARKODE problem set (tools/reference_problems.hpp): 20 head-on undamped JKR
//     collisions from 0.5 to 1000 times the sticking velocity (rebound velocity), the
//     prescribed dimer pulled apart (rupture time) and the five-particle chain dropped on
//     the vibrating wall (final velocities), each against the ARKODE reference.
// (b) The paper's bed at phi = 17 over its first 0.05 periods: bond-event count, first-
//     rupture time, dissipated energy and bed COM at the end, against the finest fixed run.
// Ladders: fixed dt = t_c/25 ... t_c/3200; multirate and hybrid at tolerance 1e-2 ... 1e-7
// (macro step t_c/50), and multirate at macro steps t_c/100 and t_c/200 (tolerance 1e-6).
// Writes docs/work_precision.md, docs/work_precision.csv and (through
// tools/plot_work_precision.py) docs/work_precision.png.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "commands.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "reference_problems.hpp"

namespace dem {

namespace {

constexpr double kContactTime = 1.5868e-6;  // t_c of the paper's linear contact (DESIGN.md)

struct Setting {
  std::string integrator;  // fixed | multirate | hybrid
  std::string label;       // e.g. "t_c/50" or "tol 1e-6"
  double dt_s = 0.0;       // 0: default
  double tolerance = 0.0;  // 0: not applicable
};

std::vector<Setting> ladder(bool quick) {
  std::vector<Setting> s;
  for (int k : {25, 50, 100, 200, 400, 800, 1600, 3200}) {
    if (quick && k > 800) break;
    s.push_back({"fixed", fmt::format("t_c/{}", k), kContactTime / k, 0.0});
  }
  for (const char* kind : {"multirate", "hybrid"})
    for (double tol : {1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7}) s.push_back({kind, fmt::format("tol {:.0e}", tol), 0.0, tol});
  for (int k : {100, 200}) s.push_back({"multirate", fmt::format("t_c/{} tol 1e-6", k), kContactTime / k, 1e-6});
  return s;
}

void apply(const Setting& setting, Scene& scene) {
  scene.integrator = setting.integrator == "fixed"       ? IntegratorKind::fixed
                     : setting.integrator == "multirate" ? IntegratorKind::multirate
                                                         : IntegratorKind::hybrid;
  if (setting.dt_s > 0.0) scene.dt_s = setting.dt_s;
  if (setting.tolerance > 0.0) scene.tolerance = setting.tolerance;
}

double relative(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

double first_rupture(const std::vector<graph::BondEvent>& events) {
  double t = std::numeric_limits<double>::quiet_NaN();
  for (const auto& e : events)
    if (e.kind == graph::BondEventKind::ruptured && !(t <= e.time_s)) t = e.time_s;
  return t;
}

// (a) ---------------------------------------------------------------------------------
struct ProblemResult {
  Setting setting;
  double rebound_error = 0.0;      // max over the 20 speeds of |v_out - v_ref| / |v_in|
  int stick_mismatches = 0;        // speeds where stick / separate differs from the reference
  double dimer_time_error = 0.0;   // |t_rupture - t_ref| (s)
  double chain_error = 0.0;        // max |v - v_ref| / max |v_ref| at the end
  double seconds = 0.0;
};

struct ProblemReference {
  std::vector<problems::Outcome> head_on;
  problems::Outcome dimer, chain;
};

double rebound_speed(const problems::Outcome& o) { return o.velocity[1].x - o.velocity[0].x; }
bool bonded_at_end(const problems::Outcome& o) {
  int balance = 0;
  for (const auto& e : o.bond_events) balance += e.kind == graph::BondEventKind::formed ? 1 : -1;
  return balance > 0;
}

ProblemResult run_problems(const Setting& setting, const ProblemReference& ref) {
  ProblemResult r;
  r.setting = setting;
  const auto speeds = problems::head_on_speeds();
  for (std::size_t k = 0; k < speeds.size(); ++k) {
    Scene scene = problems::head_on_jkr(speeds[k], JkrDamping::none);
    apply(setting, scene);
    const problems::Outcome o = problems::run_engine(scene, scene.end_time_s);
    r.seconds += o.wall_seconds;
    if (bonded_at_end(o) != bonded_at_end(ref.head_on[k])) ++r.stick_mismatches;
    r.rebound_error = std::max(r.rebound_error, std::abs(rebound_speed(o) - rebound_speed(ref.head_on[k])) / speeds[k]);
  }
  Scene dimer = problems::pulled_dimer(1e-3);
  apply(setting, dimer);
  const problems::Outcome d = problems::run_engine(dimer, dimer.end_time_s);
  r.seconds += d.wall_seconds;
  r.dimer_time_error = std::abs(first_rupture(d.bond_events) - first_rupture(ref.dimer.bond_events));
  Scene chain = problems::chain_on_wall();
  apply(setting, chain);
  const problems::Outcome c = problems::run_engine(chain, problems::kChainEndTime);
  r.seconds += c.wall_seconds;
  double scale = 0.0, diff = 0.0;
  for (std::size_t i = 0; i < c.velocity.size(); ++i) {
    scale = std::max(scale, norm(ref.chain.velocity[i]));
    diff = std::max(diff, norm(c.velocity[i] - ref.chain.velocity[i]));
  }
  r.chain_error = diff / scale;
  return r;
}

// (b) ---------------------------------------------------------------------------------
struct BedResult {
  Setting setting;
  std::size_t events = 0;  // after t = 0
  double first_rupture_s = 0.0;
  double dissipated_j = 0.0;
  double com_over_d = 0.0;
  double seconds = 0.0;
};

BedResult run_bed(const Setting& setting, const std::string& scene_path) {
  Scene scene = load_scene_file(scene_path, {"vibration.phi=17", "run.periods=0.05"});
  apply(setting, scene);
  const auto start = std::chrono::steady_clock::now();
  System system(scene);
  auto integrator = make_integrator(scene, system);
  while (integrator->advance_to(system, scene.end_time_s, 1'000'000) > 0) {
  }
  BedResult r;
  r.setting = setting;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (const auto& e : system.bonds()->events()) r.events += e.time_s > 0.0;
  r.first_rupture_s = first_rupture({system.bonds()->events().begin(), system.bonds()->events().end()});
  r.dissipated_j = system.wall_work() - (system.mechanical_energy() - system.initial_mechanical_energy());
  double z = 0.0;
  for (const Vec3& x : system.particles().position) z += x.z;
  r.com_over_d = z / static_cast<double>(system.particles().size()) / system.reference_diameter();
  return r;
}

std::string sci(double x) { return std::isfinite(x) ? fmt::format("{:.2e}", x) : std::string("n/a"); }

}  // namespace

int study_command(const StudyRequest& request) {
  const auto settings = ladder(request.quick);
  std::printf("dem study work-precision: %zu settings%s\n", settings.size(), request.quick ? " (quick)" : "");

  // (a) The ARKODE problem set.
  ProblemReference ref;
  double reference_seconds = 0.0;
  for (const double v : problems::head_on_speeds()) {
    const Scene s = problems::head_on_jkr(v, JkrDamping::none);
    ref.head_on.push_back(problems::run_reference(s, s.end_time_s));
    reference_seconds += ref.head_on.back().wall_seconds;
  }
  {
    const Scene s = problems::pulled_dimer(1e-3);
    ref.dimer = problems::run_reference(s, s.end_time_s);
    ref.chain = problems::run_reference(problems::chain_on_wall(), problems::kChainEndTime);
    reference_seconds += ref.dimer.wall_seconds + ref.chain.wall_seconds;
  }
  std::printf("ARKODE references: %.2f s\n", reference_seconds);
  std::vector<ProblemResult> problem_results;
  for (const Setting& s : settings) {
    problem_results.push_back(run_problems(s, ref));
    const ProblemResult& r = problem_results.back();
    std::printf("  (a) %-10s %-18s rebound %s  sticks-mismatch %d  dimer %s s  chain %s  %.3f s\n",
                s.integrator.c_str(), s.label.c_str(), sci(r.rebound_error).c_str(), r.stick_mismatches,
                sci(r.dimer_time_error).c_str(), sci(r.chain_error).c_str(), r.seconds);
    std::fflush(stdout);
  }

  // (b) The paper's bed; the reference is the finest fixed step of the ladder.
  std::vector<BedResult> bed;
  for (const Setting& s : settings) {
    bed.push_back(run_bed(s, request.scene_path));
    const BedResult& r = bed.back();
    std::printf("  (b) %-10s %-18s events %zu  first rupture %.9e s  dissipated %.6e J  COM %.9f d  %.2f s\n",
                s.integrator.c_str(), s.label.c_str(), r.events, r.first_rupture_s, r.dissipated_j, r.com_over_d,
                r.seconds);
    std::fflush(stdout);
  }
  const BedResult* finest = nullptr;
  for (const BedResult& r : bed)
    if (r.setting.integrator == "fixed" && (!finest || r.setting.dt_s < finest->setting.dt_s)) finest = &r;

  // Outputs.
  namespace fs = std::filesystem;
  fs::create_directories(request.docs_dir);
  const fs::path csv_path = fs::path(request.docs_dir) / "work_precision.csv";
  {
    std::ofstream csv(csv_path);
    csv << "part,integrator,setting,seconds,rebound_error,stick_mismatches,dimer_time_error_s,chain_error,"
           "event_count_error,first_rupture_error_s,dissipated_relative_error,com_error_d\n";
    for (const ProblemResult& r : problem_results)
      csv << fmt::format("a,{},{},{:.6g},{:.6g},{},{:.6g},{:.6g},,,,\n", r.setting.integrator, r.setting.label, r.seconds,
                         r.rebound_error, r.stick_mismatches, r.dimer_time_error, r.chain_error);
    for (const BedResult& r : bed)
      csv << fmt::format("b,{},{},{:.6g},,,,,{},{:.6g},{:.6g},{:.6g}\n", r.setting.integrator, r.setting.label, r.seconds,
                         std::abs(static_cast<double>(r.events) - static_cast<double>(finest->events)),
                         std::abs(r.first_rupture_s - finest->first_rupture_s),
                         relative(r.dissipated_j, finest->dissipated_j), std::abs(r.com_over_d - finest->com_over_d));
  }
  const fs::path md_path = fs::path(request.docs_dir) / "work_precision.md";
  {
    std::ofstream md(md_path);
    md << "# Work and precision\n\n"
          "What accuracy costs in time, for each integrator. Produced by\n\n"
          "    build/tools/dem study work-precision" << (request.quick ? " --quick" : "") << "\n\n"
          "on this machine (2-core shared VM: wall times are indicative, ratios within this one run are what "
          "count). The plot, `work_precision.png`, shows each integrator's error against its wall time; the raw "
          "figures are in `work_precision.csv`.\n\n";
    md << "## (a) The ARKODE problem set\n\n"
          "Against ARKODE (ERKStep, order 8, rtol 1e-10, every contact event a located root; "
       << fmt::format("{:.2f}", reference_seconds)
       << " s for all references). Rebound: max over the 20 head-on undamped JKR collisions "
          "(0.5 to 1000 x the sticking velocity 5.331e-4 m/s) of |v_out - v_ref| / v_in; stick: number of speeds "
          "where stick-or-separate differs; dimer: |rupture time - reference| of the prescribed dimer pulled at 1 mm/s; "
          "chain: max |v - v_ref| / max |v_ref| of the five-particle chain after 2 ms on the vibrating wall.\n\n"
          "| integrator | setting | wall s | rebound error | stick mismatches | dimer rupture error (s) | chain error |\n"
          "| --- | --- | --- | --- | --- | --- | --- |\n";
    for (const ProblemResult& r : problem_results)
      md << fmt::format("| {} | {} | {:.3f} | {} | {} | {} | {} |\n", r.setting.integrator, r.setting.label, r.seconds,
                        sci(r.rebound_error), r.stick_mismatches, sci(r.dimer_time_error), sci(r.chain_error));
    md << "\n## (b) The paper's bed at phi = 17, first 0.05 periods\n\n"
       << "Against the finest fixed step (" << finest->setting.label << ": " << finest->events << " bond events after t = 0, "
       << fmt::format("first rupture at {:.9e} s, {:.6e} J dissipated, COM {:.9f} d", finest->first_rupture_s,
                      finest->dissipated_j, finest->com_over_d)
       << "). Many-body trajectories are chaotic, so these are early-time observables.\n\n"
          "| integrator | setting | wall s | event count error | first-rupture error (s) | dissipated energy error (rel.) | COM error (d) |\n"
          "| --- | --- | --- | --- | --- | --- | --- |\n";
    for (const BedResult& r : bed)
      md << fmt::format("| {} | {} | {:.2f} | {} | {} | {} | {} |\n", r.setting.integrator, r.setting.label, r.seconds,
                        std::abs(static_cast<double>(r.events) - static_cast<double>(finest->events)),
                        sci(std::abs(r.first_rupture_s - finest->first_rupture_s)),
                        sci(relative(r.dissipated_j, finest->dissipated_j)),
                        sci(std::abs(r.com_over_d - finest->com_over_d)));
    md << "\n";
  }
  std::printf("wrote %s and %s\n", md_path.string().c_str(), csv_path.string().c_str());
  const std::string plot = fmt::format("/usr/bin/python3 {} {} {}", request.plot_script, csv_path.string(),
                                       (fs::path(request.docs_dir) / "work_precision.png").string());
  if (std::system(plot.c_str()) != 0) {
    std::fprintf(stderr, "dem study: the plot failed (%s)\n", plot.c_str());
    return 1;
  }
  return 0;
}

}  // namespace dem
