// `dem study work-precision`: what accuracy costs in time, for each integrator.
//
// (a) The ARKODE problem set (tools/reference_problems.hpp): 20 head-on undamped JKR
//     collisions from 0.5 to 1000 times the sticking velocity (rebound velocity), the
//     prescribed dimer pulled apart (rupture time) and the five-particle chain dropped on
//     the vibrating wall (final velocities), each against the ARKODE reference.
// (b) The paper's bed at phi = 17 over its first 0.05 periods: bond-event count, first-
//     rupture time, dissipated energy and bed COM at the end, against the finest fixed run.
// Ladders: fixed dt = t_c/25 ... t_c/3200; multirate and hybrid at tolerance 1e-2 ... 1e-7
// (macro step t_c/50), and multirate at macro steps t_c/50, t_c/60, t_c/100 ... t_c/800 (tolerance 1e-8),
// with the observed order of the first-rupture time in the macro step; and multirate at
// t_c/55, t_c/57, t_c/58, t_c/60, t_c/70 at the default tolerance 1e-6. A bed run shorter than
// kRepeatBelowSeconds is timed kShortRunTimings times (the median is its time): the short adaptive
// runs are what the long fixed ones are divided by, and one timing of a 1 s run on a shared
// machine is off by 10 % or more (fixed t_c/50: 0.79 and 0.92 s in two studies ten minutes apart).
// (c) A granular gas over the vibrating wall (data/scenes/granular_gas.toml): COM and
//     granular temperature against a fixed run at t_c/400, for fixed, multirate and hybrid.
// Writes docs/work_precision.md, docs/work_precision.csv and (through
// tools/plot_work_precision.py) docs/work_precision.png.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "commands.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/parallel/threads.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "mpi_ranks.hpp"
#include "output_file_check.hpp"
#include "reference_problems.hpp"

namespace dem {

namespace {

constexpr double kContactTime = 1.5868e-6;  // t_c of the paper's linear contact (docs/physics.md)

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
  // The macro-step ladder at one tolerance (its convergence order in (b)); the finest
  // settings of all, the last, are the reference of part (b).
  // (t_c/60: a step between the first two, to find the cheapest run as accurate as the
  // finest fixed one.)
  for (int k : {50, 60, 100, 200, 400, 800}) {
    if (quick && k > 400) break;
    s.push_back({"multirate", fmt::format("t_c/{} tol 1e-8", k), kContactTime / k, 1e-8});
  }
  // Macro steps near the finest fixed run's accuracy at the default tolerance (1e-6): the
  // first-rupture error does not depend on the tolerance (the bed's linear contacts set it),
  // the cost does (the JKR sub-steps), so these find what a user would run.
  // (t_c/57, t_c/58: where the second-order fit puts the finest fixed run's accuracy.)
  for (int k : {55, 57, 58, 60, 70})
    s.push_back({"multirate", fmt::format("t_c/{} tol 1e-6", k), kContactTime / k, 1e-6});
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
  // Worst |overlap at the event - the event's criterion| / L over the events after t = 0:
  // touch at -touch_tolerance, rupture at the rupture overlap; L = the JKR range.
  double event_state_error = 0.0;
  double first_rupture_s = 0.0;
  double dissipated_j = 0.0;
  double com_over_d = 0.0;
  double seconds = 0.0;
};

constexpr double kRepeatBelowSeconds = 10.0;
constexpr std::size_t kShortRunTimings = 3;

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
  std::uint32_t cohesive = 0;
  while (!scene.materials[cohesive].cohesive) ++cohesive;  // the paper scene has one cohesive material
  const HertzJkr law(*pair_model(scene, cohesive, cohesive).jkr);
  const double range = law.zero_load_overlap() - law.rupture_overlap();
  for (const auto& e : system.bonds()->events()) {
    if (e.time_s <= 0.0) continue;
    ++r.events;
    const double criterion = e.kind == graph::BondEventKind::formed ? -law.touch_tolerance() : law.rupture_overlap();
    r.event_state_error = std::max(r.event_state_error, std::abs(e.overlap_m - criterion) / range);
  }
  r.first_rupture_s = first_rupture({system.bonds()->events().begin(), system.bonds()->events().end()});
  r.dissipated_j = system.wall_work() - (system.mechanical_energy() - system.initial_mechanical_energy());
  double z = 0.0;
  for (const Vec3& x : system.particles().position) z += x.z;
  r.com_over_d = z / static_cast<double>(system.particles().size()) / system.reference_diameter();
  return r;
}

// (b), paired timing. The machine's speed changes within minutes (docs/performance.md,
// "Scaling"), and the finest fixed run takes about 50 times as long as the multirate run it
// is compared with, so their two timings, minutes apart, may sample different speeds. Here the
// fixed run is timed once more in kPairedPieces pieces of equal step counts, with the multirate run
// once before the first piece and once after each: both sample the same minutes. The fixed
// run's time is the sum of its pieces; the multirate run's, the median of its runs.
struct PairedTiming {
  double fixed_seconds = 0.0;
  std::vector<double> adaptive_seconds;  // sorted
  std::size_t pieces = 0;
  double median() const { return adaptive_seconds[adaptive_seconds.size() / 2]; }
};

constexpr std::size_t kPairedPieces = 8;

PairedTiming paired_timing(const BedResult& fixed, const BedResult& adaptive, const std::string& scene_path) {
  PairedTiming t;
  auto since = [](std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  auto time_adaptive = [&] {
    const BedResult again = run_bed(adaptive.setting, scene_path);
    // Deterministic: a run that differs from the ladder's is a fault, not noise.
    if (again.events != adaptive.events || again.first_rupture_s != adaptive.first_rupture_s)
      throw std::runtime_error(fmt::format("paired timing: multirate {} gave other results than in the ladder "
                                           "(first rupture {:.12e} s, then {:.12e} s)",
                                           adaptive.setting.label, adaptive.first_rupture_s, again.first_rupture_s));
    t.adaptive_seconds.push_back(again.seconds);
  };
  Scene scene = load_scene_file(scene_path, {"vibration.phi=17", "run.periods=0.05"});
  apply(fixed.setting, scene);
  // The finest fixed run of the ladder has its step set (t_c/3200; t_c/800 with --quick).
  const auto steps = static_cast<std::uint64_t>(std::ceil(scene.end_time_s / fixed.setting.dt_s));
  const std::uint64_t per_piece = steps / kPairedPieces + 1;
  time_adaptive();
  auto start = std::chrono::steady_clock::now();
  System system(scene);
  auto integrator = make_integrator(scene, system);
  t.fixed_seconds += since(start);
  for (;;) {
    start = std::chrono::steady_clock::now();
    const std::uint64_t taken = integrator->advance_to(system, scene.end_time_s, per_piece);
    t.fixed_seconds += since(start);
    if (taken == 0) break;
    ++t.pieces;
    time_adaptive();
  }
  // The pieces end in split closing kicks, so the bits may differ from the ladder's run; its
  // events must not (every run of the ladder has the same count).
  std::size_t events = 0;
  for (const auto& e : system.bonds()->events()) events += e.time_s > 0.0;
  if (events != fixed.events)
    throw std::runtime_error(fmt::format("paired timing: fixed {} in pieces gave {} bond events, the ladder's run {}",
                                         fixed.setting.label, events, fixed.events));
  std::sort(t.adaptive_seconds.begin(), t.adaptive_seconds.end());
  return t;
}

// (c) ---------------------------------------------------------------------------------
struct GasResult {
  Setting setting;
  std::vector<double> com_over_d, temperature;  // at each sample
  double com_error_d = 0.0;                     // max over the samples of |COM - reference|
  double temperature_error = 0.0;               // max over the samples of |T_g / reference - 1|
  double seconds = 0.0;
  double saved_fraction = 0.0;
};

GasResult run_gas(const Setting& setting, const std::string& scene_path) {
  Scene scene = load_scene_file(scene_path);
  apply(setting, scene);
  const auto start = std::chrono::steady_clock::now();
  System system(scene);
  auto integrator = make_integrator(scene, system);
  GasResult r;
  r.setting = setting;
  const auto n_samples = static_cast<int>(std::lround(scene.end_time_s / scene.series_interval_s));
  for (int k = 0; k <= n_samples; ++k) {
    const double t = k * scene.series_interval_s;
    while (integrator->advance_to(system, t, 1'000'000) > 0) {
    }
    const ParticleArrays& p = system.particles();
    double z = 0.0;
    Vec3 mean{};
    for (std::size_t i = 0; i < p.size(); ++i) {
      z += p.position[i].z;
      mean += p.velocity[i];
    }
    mean *= 1.0 / static_cast<double>(p.size());
    double fluctuation = 0.0;
    for (const Vec3& v : p.velocity) fluctuation += norm_squared(v - mean);
    r.com_over_d.push_back(z / static_cast<double>(p.size()) / system.reference_diameter());
    r.temperature.push_back(fluctuation / (3.0 * static_cast<double>(p.size())));
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (const auto& [name, value] : integrator->report())
    if (name == "saved_fraction") r.saved_fraction = value;
  return r;
}

std::string sci(double x) { return std::isfinite(x) ? fmt::format("{:.2e}", x) : std::string("n/a"); }

}  // namespace

int study_command(const StudyRequest& request) {
  // Its runs are timed one after another in one process: K ranks would each run all of it and
  // write the same report (the breakage study is the one spread over ranks, docs/breakage.md).
  if (const int ranks = launched_rank_count(); ranks > 1) {
    std::fprintf(stderr, "dem study work-precision: started as one of %d ranks (mpirun); this study times its runs in "
                 "one process: run it without mpirun\n", ranks);
    return 2;
  }
  // Every input before any work: the scenes as the study loads them, the plot script and its
  // interpreter, the report's folder.
  try {
    (void)load_scene_file(request.scene_path, {"vibration.phi=17", "run.periods=0.05"});
    (void)load_scene_file(request.gas_scene_path);
  } catch (const SceneError& e) {
    std::fprintf(stderr, "dem: %s\n", e.what());
    return 2;
  }
  for (const std::string& file : {std::string("/usr/bin/python3"), request.plot_script})
    if (!std::filesystem::is_regular_file(file)) {
      std::fprintf(stderr, "dem study work-precision: %s: no such file (the plot needs it)\n", file.c_str());
      return 2;
    }
  if (const auto problem = output_folder_problem(request.docs_dir)) {
    std::fprintf(stderr, "dem study work-precision: --docs %s: %s\n", request.docs_dir.c_str(), problem->c_str());
    return 2;
  }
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
    BedResult& r = bed.back();
    if (r.seconds < kRepeatBelowSeconds) {
      std::vector<double> timings{r.seconds};
      while (timings.size() < kShortRunTimings) {
        const BedResult again = run_bed(s, request.scene_path);
        // The runs are deterministic: a repeat that differs is a fault, not noise.
        if (again.events != r.events || again.first_rupture_s != r.first_rupture_s ||
            again.com_over_d != r.com_over_d) {
          std::fprintf(stderr, "dem study work-precision: (b) %s %s gave other results when repeated "
                               "(first rupture %.12e s, then %.12e s)\n",
                       s.integrator.c_str(), s.label.c_str(), r.first_rupture_s, again.first_rupture_s);
          return 1;
        }
        timings.push_back(again.seconds);
      }
      std::sort(timings.begin(), timings.end());
      r.seconds = timings[timings.size() / 2];
    }
    std::printf("  (b) %-10s %-18s events %zu  first rupture %.9e s  dissipated %.6e J  COM %.9f d  %.2f s\n",
                s.integrator.c_str(), s.label.c_str(), r.events, r.first_rupture_s, r.dissipated_j, r.com_over_d,
                r.seconds);
    std::fflush(stdout);
  }
  // (c) The granular gas over the vibrating wall, against a fixed run at t_c/400.
  std::vector<GasResult> gas;
  for (const Setting& s : std::vector<Setting>{{"fixed", "t_c/400 (reference)", kContactTime / 400, 0.0},
                                               {"fixed", "t_c/50", 0.0, 0.0},
                                               {"fixed", "t_c/100", kContactTime / 100, 0.0},
                                               {"multirate", "tol 1e-6", 0.0, 1e-6},
                                               {"hybrid", "tol 1e-6", 0.0, 1e-6}}) {
    gas.push_back(run_gas(s, request.gas_scene_path));
    GasResult& r = gas.back();
    const GasResult& reference = gas.front();
    for (std::size_t k = 0; k < r.com_over_d.size(); ++k) {
      r.com_error_d = std::max(r.com_error_d, std::abs(r.com_over_d[k] - reference.com_over_d[k]));
      r.temperature_error = std::max(r.temperature_error, relative(r.temperature[k], reference.temperature[k]));
    }
    std::printf("  (c) %-10s %-20s COM error %s d  T_g error %s  %.2f s  saved %.3f\n", s.integrator.c_str(),
                s.label.c_str(), sci(r.com_error_d).c_str(), sci(r.temperature_error).c_str(), r.seconds,
                r.saved_fraction);
    std::fflush(stdout);
  }

  // The reference of (b): the finest multirate run (macro step and tolerance both smallest).
  const BedResult* finest = nullptr;
  for (const BedResult& r : bed)
    if (r.setting.integrator == "multirate" && r.setting.dt_s > 0.0 &&
        (!finest || r.setting.dt_s < finest->setting.dt_s))
      finest = &r;
  auto rupture_error = [&](const BedResult& r) { return std::abs(r.first_rupture_s - finest->first_rupture_s); };
  const BedResult* finest_fixed = nullptr;
  for (const BedResult& r : bed)
    if (r.setting.integrator == "fixed" && (!finest_fixed || r.setting.dt_s < finest_fixed->setting.dt_s)) finest_fixed = &r;
  // Speed at the finest fixed accuracy: the cheapest multirate run at least as accurate in the
  // first-rupture time as the finest fixed run, against that fixed run, also paired in time.
  const BedResult* cheapest = nullptr;
  for (const BedResult& r : bed)
    if (r.setting.integrator == "multirate" && &r != finest && rupture_error(r) <= rupture_error(*finest_fixed) &&
        (!cheapest || r.seconds < cheapest->seconds))
      cheapest = &r;
  PairedTiming paired;
  if (cheapest) {
    paired = paired_timing(*finest_fixed, *cheapest, request.scene_path);
    std::printf("  (b) paired: fixed %s in %zu pieces %.2f s; multirate %s between them, median of %zu runs %.2f s "
                "(%.2f-%.2f); ratio %.1f\n",
                finest_fixed->setting.label.c_str(), paired.pieces, paired.fixed_seconds, cheapest->setting.label.c_str(),
                paired.adaptive_seconds.size(), paired.median(), paired.adaptive_seconds.front(),
                paired.adaptive_seconds.back(), paired.fixed_seconds / paired.median());
    std::fflush(stdout);
  }

  // Speed at equal accuracy, (b) first-rupture time: for each adaptive run, the cheapest
  // fixed run at least as accurate, and the ratio of their wall times.
  struct Equal {
    const BedResult* adaptive;
    const BedResult* fixed;  // nullptr: no fixed run of the ladder is that accurate
  };
  std::vector<Equal> equal;
  for (const BedResult& a : bed) {
    if (a.setting.integrator == "fixed" || &a == finest) continue;
    const BedResult* match = nullptr;
    for (const BedResult& f : bed)
      if (f.setting.integrator == "fixed" && rupture_error(f) <= rupture_error(a) && (!match || f.seconds < match->seconds))
        match = &f;
    equal.push_back({&a, match});
  }
  // Convergence: least-squares slope of log(error) against log(wall time), per integrator.
  auto slope = [](const std::vector<std::pair<double, double>>& points) {
    double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (const auto& [t, e] : points) {
      if (!(t > 0.0 && e > 0.0)) continue;
      const double x = std::log(t), y = std::log(e);
      n += 1; sx += x; sy += y; sxx += x * x; sxy += x * y;
    }
    return n >= 2 ? (n * sxy - sx * sy) / (n * sxx - sx * sx) : std::numeric_limits<double>::quiet_NaN();
  };

  // Outputs.
  namespace fs = std::filesystem;
  fs::create_directories(request.docs_dir);
  const fs::path csv_path = fs::path(request.docs_dir) / "work_precision.csv";
  {
    std::ofstream csv(csv_path);
    csv << "part,integrator,setting,seconds,rebound_error,stick_mismatches,dimer_time_error_s,chain_error,"
           "event_count_error,first_rupture_error_s,event_state_error,dissipated_relative_error,com_error_d\n";
    for (const ProblemResult& r : problem_results)
      csv << fmt::format("a,{},{},{:.6g},{:.6g},{},{:.6g},{:.6g},,,,,\n", r.setting.integrator, r.setting.label, r.seconds,
                         r.rebound_error, r.stick_mismatches, r.dimer_time_error, r.chain_error);
    for (const BedResult& r : bed)
      csv << fmt::format("b,{},{},{:.6g},,,,,{},{:.6g},{:.6g},{:.6g},{:.6g}\n", r.setting.integrator, r.setting.label,
                         r.seconds, std::abs(static_cast<double>(r.events) - static_cast<double>(finest->events)),
                         rupture_error(r), r.event_state_error,
                         relative(r.dissipated_j, finest->dissipated_j), std::abs(r.com_over_d - finest->com_over_d));
  }
  const fs::path md_path = fs::path(request.docs_dir) / "work_precision.md";
  {
    std::ofstream md(md_path);
    md << "# Work and precision\n\n"
          "What accuracy costs in time, for each integrator. Produced by\n\n"
          "    build/tools/dem study work-precision --docs docs" << (request.quick ? " --quick" : "") << "\n\n"
          "on this machine (2-core shared VM: wall times are indicative, ratios within this one run are what "
          "count), "
       << fmt::format("{} thread{}", thread_count(), thread_count() == 1 ? "" : "s")
       << " (`OMP_NUM_THREADS`). The plot, `work_precision.png`, shows each integrator's error against its wall time; the raw "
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
       << "Against the finest run of the ladder (multirate " << finest->setting.label << ": " << finest->events << " bond events after t = 0, "
       << fmt::format("first rupture at {:.9e} s, {:.6e} J dissipated, COM {:.9f} d", finest->first_rupture_s,
                      finest->dissipated_j, finest->com_over_d)
       << "). Many-body trajectories are chaotic, so these are early-time observables. "
       << fmt::format("Wall s: a run shorter than {:.0f} s is timed {} times, and the median is given (the "
                      "repeats' results are checked to be the same).\n\n",
                      kRepeatBelowSeconds, kShortRunTimings)
       << "Event state: the worst |overlap recorded at a bond event - the event's criterion| / L over the events "
          "after t = 0 (touch at overlap 0, rupture at the rupture overlap -9.857e-10 m; L = 3.47e-9 m, the JKR "
          "range): how far past its criterion the event log says each bond event happened.\n\n"
          "| integrator | setting | wall s | event count error | first-rupture error (s) | event state error (of L) | dissipated energy error (rel.) | COM error (d) |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
    for (const BedResult& r : bed)
      md << fmt::format("| {} | {} | {:.2f} | {} | {} | {} | {} | {} |\n", r.setting.integrator, r.setting.label, r.seconds,
                        std::abs(static_cast<double>(r.events) - static_cast<double>(finest->events)),
                        sci(rupture_error(r)), sci(r.event_state_error),
                        sci(relative(r.dissipated_j, finest->dissipated_j)),
                        sci(std::abs(r.com_over_d - finest->com_over_d)));
    md << "\n### Speed at equal first-rupture accuracy\n\n"
          "For each adaptive run, the cheapest fixed run of the ladder at least as accurate in the first-rupture "
          "time, and the ratio of their wall times (this run).\n\n"
          "| adaptive run | its error (s) | wall s | cheapest fixed run as accurate | its wall s | speed ratio |\n"
          "| --- | --- | --- | --- | --- | --- |\n";
    for (const Equal& e : equal) {
      if (e.fixed)
        md << fmt::format("| {} {} | {} | {:.2f} | {} | {:.2f} | {:.1f} |\n", e.adaptive->setting.integrator,
                          e.adaptive->setting.label, sci(rupture_error(*e.adaptive)), e.adaptive->seconds,
                          e.fixed->setting.label, e.fixed->seconds, e.fixed->seconds / e.adaptive->seconds);
      else
        md << fmt::format("| {} {} | {} | {:.2f} | none in the ladder (finest fixed: {}) | | > {:.1f} |\n",
                          e.adaptive->setting.integrator, e.adaptive->setting.label, sci(rupture_error(*e.adaptive)),
                          e.adaptive->seconds, sci(rupture_error(*finest_fixed)),
                          finest_fixed->seconds / e.adaptive->seconds);
    }
    {
      // The macro-step ladder (multirate, tolerance 1e-8): first-rupture error against the
      // finest run, and the observed order, pairwise log2(e(H) / e(H/2)) and the least-squares
      // slope of log e against log H with its standard error.
      std::vector<const BedResult*> macro;
      for (const BedResult& r : bed)
        if (r.setting.integrator == "multirate" && r.setting.dt_s > 0.0 && r.setting.tolerance == 1e-8 && &r != finest)
          macro.push_back(&r);
      std::sort(macro.begin(), macro.end(), [](auto* a, auto* b) { return a->setting.dt_s > b->setting.dt_s; });
      md << "\n### Convergence of the first-rupture time in the macro step\n\n"
            "Multirate at tolerance 1e-8, macro step H = t_c/50 ... t_c/400, against the finest run (t_c/800). "
            "Order: log(e1 / e2) / log(H1 / H2) between consecutive rows; the fit: the least-squares slope of log(error) "
            "against log(H), +- its standard error. (Against a reference only 2 x finer the error at t_c/400 reads "
            "low by a quarter for a second-order scheme: the last pairwise order reads high by about 0.4.)\n\n"
            "| macro step | first rupture (s) | error (s) | order (to the next row) |\n| --- | --- | --- | --- |\n";
      double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
      for (std::size_t k = 0; k < macro.size(); ++k) {
        const double e = rupture_error(*macro[k]);
        const std::string order =
            k + 1 < macro.size() && e > 0.0 && rupture_error(*macro[k + 1]) > 0.0
                ? fmt::format("{:.2f}", std::log(e / rupture_error(*macro[k + 1])) /
                                            std::log(macro[k]->setting.dt_s / macro[k + 1]->setting.dt_s))
                : std::string("");
        md << fmt::format("| {} | {:.12e} | {} | {} |\n", macro[k]->setting.label.substr(0, macro[k]->setting.label.find(' ')),
                          macro[k]->first_rupture_s, sci(e), order);
        if (e > 0.0) {
          const double x = std::log(macro[k]->setting.dt_s), y = std::log(e);
          n += 1; sx += x; sy += y; sxx += x * x; sxy += x * y;
        }
      }
      if (n >= 3) {
        const double fitted = (n * sxy - sx * sy) / (n * sxx - sx * sx);
        const double intercept = (sy - fitted * sx) / n;
        double residual = 0.0;
        for (const BedResult* r : macro)
          if (rupture_error(*r) > 0.0) {
            const double d = std::log(rupture_error(*r)) - (intercept + fitted * std::log(r->setting.dt_s));
            residual += d * d;
          }
        const double standard_error = std::sqrt(residual / (n - 2) / (sxx - sx * sx / n));
        md << fmt::format("\nFitted order: {:.2f} +- {:.2f} ({} macro steps).\n", fitted, standard_error,
                          static_cast<int>(n));
      }
      md << "\n### Speed at the finest fixed accuracy\n\n";
      if (cheapest) {
        md << fmt::format("The cheapest multirate run whose first-rupture error is at most the finest fixed run's "
                          "(fixed {}: {}, {:.2f} s): multirate {}, {}, {:.2f} s; speed ratio {:.1f}.\n",
                          finest_fixed->setting.label, sci(rupture_error(*finest_fixed)), finest_fixed->seconds,
                          cheapest->setting.label, sci(rupture_error(*cheapest)), cheapest->seconds,
                          finest_fixed->seconds / cheapest->seconds);
        md << fmt::format("\nPaired in time (the two timings above are minutes apart, and this machine's speed "
                          "changes within minutes): the fixed {} run once more in {} pieces of equal step counts, "
                          "{:.2f} s in all, and the multirate {} run once before the first piece and once after each, "
                          "{} runs: median {:.2f} s (range {:.2f} to {:.2f} s); **speed ratio {:.1f}** (at the range's "
                          "ends {:.1f} to {:.1f}).\n",
                          finest_fixed->setting.label, paired.pieces, paired.fixed_seconds, cheapest->setting.label,
                          paired.adaptive_seconds.size(), paired.median(), paired.adaptive_seconds.front(),
                          paired.adaptive_seconds.back(), paired.fixed_seconds / paired.median(),
                          paired.fixed_seconds / paired.adaptive_seconds.back(),
                          paired.fixed_seconds / paired.adaptive_seconds.front());
      } else
        md << fmt::format("No multirate run of the ladder is as accurate as the finest fixed run (fixed {}: {}).\n",
                          finest_fixed->setting.label, sci(rupture_error(*finest_fixed)));
    }
    md << "\n### Speed at equal event-state accuracy\n\n"
          "The same comparison for the event state (the overlap the event log records against the criterion).\n\n"
          "| adaptive run | its error (of L) | wall s | cheapest fixed run as accurate | its wall s | speed ratio |\n"
          "| --- | --- | --- | --- | --- | --- |\n";
    for (const BedResult& a : bed) {
      if (a.setting.integrator == "fixed") continue;
      const BedResult* match = nullptr;
      for (const BedResult& f : bed)
        if (f.setting.integrator == "fixed" && f.event_state_error <= a.event_state_error && (!match || f.seconds < match->seconds))
          match = &f;
      if (match)
        md << fmt::format("| {} {} | {} | {:.2f} | {} | {:.2f} | {:.1f} |\n", a.setting.integrator, a.setting.label,
                          sci(a.event_state_error), a.seconds, match->setting.label, match->seconds, match->seconds / a.seconds);
      else
        md << fmt::format("| {} {} | {} | {:.2f} | none in the ladder (finest fixed: {} of L) | | > {:.1f} |\n",
                          a.setting.integrator, a.setting.label, sci(a.event_state_error), a.seconds,
                          sci(finest_fixed->event_state_error), finest_fixed->seconds / a.seconds);
    }
    md << "\n### What accuracy costs in time\n\n"
          "Along each ladder: the error at its two ends, the wall time at its two ends, and, where the time spans "
          "more than a factor 2, the least-squares slope of log(error) against log(time) (-1: halving the error "
          "doubles the time). Each adaptive setting controls one error: the tolerance the JKR sub-steps (problem "
          "set (a)), the macro step the bed's linear contacts (bed (b)).\n\n"
          "| ladder | error | first -> last | wall s, first -> last | slope |\n| --- | --- | --- | --- | --- |\n";
    auto is_macro = [](const Setting& st) {
      return st.integrator == "multirate" && st.dt_s > 0.0 && st.tolerance == 1e-8;
    };
    auto is_default_multirate = [](const Setting& st) {
      return st.integrator == "multirate" && st.dt_s == 0.0 && st.tolerance == 1e-6;
    };
    auto summary_row = [&](const std::string& ladder, const std::string& error,
                           const std::vector<std::pair<double, double>>& points) {
      if (points.size() < 2) return;
      const double t0 = points.front().first, t1 = points.back().first;
      const std::string slope_text = t1 > 2.0 * t0 ? fmt::format("{:.2f}", slope(points)) : std::string("(time flat)");
      md << fmt::format("| {} | {} | {} -> {} | {:.3g} -> {:.3g} | {} |\n", ladder, error, sci(points.front().second),
                        sci(points.back().second), t0, t1, slope_text);
    };
    for (const char* kind : {"fixed", "multirate", "hybrid"}) {
      std::vector<std::pair<double, double>> rebound, chain_points;
      for (const ProblemResult& r : problem_results)
        if (r.setting.integrator == kind && (std::string(kind) == "fixed" || r.setting.dt_s == 0.0)) {
          rebound.emplace_back(r.seconds, r.rebound_error);
          chain_points.emplace_back(r.seconds, r.chain_error);
        }
      const std::string name = std::string(kind) == "fixed" ? "fixed, t_c/25 ... t_c/3200"
                                                            : std::string(kind) + ", tolerance 1e-2 ... 1e-7";
      summary_row(name, "(a) rebound", rebound);
      summary_row(name, "(a) chain", chain_points);
    }
    {
      std::vector<std::pair<double, double>> fixed_rupture, macro_rupture, fixed_state;
      for (const BedResult& r : bed) {
        if (r.setting.integrator == "fixed") {
          fixed_rupture.emplace_back(r.seconds, rupture_error(r));
          fixed_state.emplace_back(r.seconds, r.event_state_error);
        }
        if ((is_macro(r.setting) || is_default_multirate(r.setting)) && &r != finest)
          macro_rupture.emplace_back(r.seconds, rupture_error(r));
      }
      summary_row("fixed, t_c/25 ... t_c/3200", "(b) first rupture", fixed_rupture);
      summary_row("fixed, t_c/25 ... t_c/3200", "(b) event state", fixed_state);
      summary_row("multirate, macro step t_c/50 ... t_c/400", "(b) first rupture", macro_rupture);
    }
    md << "\n## (c) A granular gas over the vibrating wall\n\n"
          "`data/scenes/granular_gas.toml` (4096 particles, solid fraction 0.065, 0.5 m/s, wall at A = 11.25 d, "
          "f = 100 Hz), 0.2 periods, sampled every 1e-4 s, against a fixed run at t_c/400. Errors: the largest "
          "over the samples. The trajectories are chaotic: beyond the step's own error every run differs from the "
          "reference by the same amount, so runs whose errors match are equally accurate.\n\n"
          "| integrator | setting | wall s | COM error (d) | T_g error (rel.) | share of particle-steps taken ballistically |\n"
          "| --- | --- | --- | --- | --- | --- |\n";
    for (const GasResult& r : gas)
      md << fmt::format("| {} | {} | {:.2f} | {} | {} | {:.3f} |\n", r.setting.integrator, r.setting.label, r.seconds,
                        sci(r.com_error_d), sci(r.temperature_error), r.saved_fraction);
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
