// `dem study breakage`: the paper's question as an ensemble study. For every initial-state
// protocol (docs/scene.md, "Initial-state protocols"), every phi and every replica (replicas
// differ only by the seed of the protocol's perturbation) the paper's scene is run with the
// study's integrator, plus one comparison ensemble with another integrator at one phi. Each
// run's samples and bond events go, through the run layer (dem/integrators/run_loop.hpp), to
// an observer that writes OUT/runs/ID/ (series.csv, events.csv, agglomerate.csv, run.csv);
// a run whose folder exists is complete and is skipped, so an interrupted study run again
// resumes where it stopped. The `settled` protocol's beds are prepared first, one `dem run
// data/scenes/settling.toml` child process per seed (OUT/prepared/). Then the kinetics over
// the replicas (breakage_kinetics.cpp) and the report (tools/report_breakage.py: figures and
// docs/reproduction.md). docs/breakage.md describes the files.
#include "breakage_study.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <map>
#include <mutex>
#include <numbers>
#include <optional>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/run_loop.hpp"
#include "dem/numerical_error.hpp"
#include "dem/observables.hpp"
#include "dem/parallel/threads.hpp"
#include "dem/periodic_box.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "mpi_ranks.hpp"
#include "output_file_check.hpp"
#include "progress_line.hpp"

extern char** environ;

namespace dem {

namespace fs = std::filesystem;
using breakage::RunSpec;

namespace {

// Position perturbation of the `perturbed` protocol: 1e-12 m is 1e-8 d, 4e-4 of the JKR
// equilibrium overlap (2.48e-9 m) and far below the bed's gravitational overlaps (about 1e-10 m).
constexpr double kPerturbation_m = 1e-12;

std::string number(double x) { return fmt::format("{}", x); }

bool known_protocol(const std::string& p) { return p == "lattice" || p == "perturbed" || p == "settled"; }

fs::path prepared_file(const fs::path& out, std::uint64_t seed) {
  return out / "prepared" / fmt::format("settled_{}.h5", seed);
}

// The scene overrides of one run: its protocol, phi, length and integrator.
std::vector<std::string> run_overrides(const BreakageStudyRequest& request, const RunSpec& run, const fs::path& out) {
  std::vector<std::string> o = request.overrides;
  if (run.protocol == "perturbed") {
    o.push_back(fmt::format("particles.lattice.jitter={}", kPerturbation_m));
    o.push_back(fmt::format("particles.lattice.seed={}", run.seed));
  } else if (run.protocol == "settled") {
    o.push_back(fmt::format("particles.from_run=\"{}\"", prepared_file(out, run.seed).string()));
    o.push_back("particles.from_run_velocity=\"zero\"");
    o.push_back("particles.agglomerate.select=\"nearest\"");
    o.push_back("vibration.start=\"rest\"");
  }
  o.push_back(fmt::format("vibration.phi={}", run.phi));
  o.push_back(fmt::format("run.periods={}", run.periods));
  o.push_back(fmt::format("integrator.kind=\"{}\"", run.integrator));
  return o;
}

// What the study needs of a scene beyond what the loader checks.
void check_study_scene(const Scene& scene, const std::string& path) {
  if (!scene.vibration || scene.vibration->frequency_hz <= 0.0)
    throw SceneError(path, "vibration", "the breakage study needs a vibrating wall");
  std::size_t cohesive = 0;
  for (const ParticleSpec& p : scene.particles) cohesive += scene.materials[p.material].cohesive ? 1 : 0;
  if (cohesive < 2 || !scene.jkr)
    throw SceneError(path, "particles.agglomerate", "the breakage study needs an agglomerate");
}

// Runs `argv` as a child process with stdout and stderr to `log`; returns its exit status.
int run_child(const std::vector<std::string>& argv, const fs::path& log) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return 127;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return 127;
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// Runs work(k) for k = 0 .. count-1 on `jobs` threads (each k once, in increasing order of
// start); the work items share nothing.
template <class Work>
void on_threads(std::size_t count, unsigned jobs, Work&& work) {
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t k = next++; k < count; k = next++) work(k);
  };
  std::vector<std::thread> threads;
  for (unsigned t = 1; t < std::min<std::size_t>(jobs, count); ++t) threads.emplace_back(worker);
  worker();
  for (std::thread& t : threads) t.join();
}

// The observer of one run: the series, the agglomerate's particles and the bond events, in
// memory until the run ends (a few MB at most).
class RunRecorder final : public RunObserver {
 public:
  explicit RunRecorder(const Scene& scene) : period_s_(1.0 / scene.vibration->frequency_hz) {
    const Material* m = scene.cohesive_material();
    particle_mass_kg_ = m->mass_kg();
    surface_j_ = std::numbers::pi * m->diameter_m * m->diameter_m * m->surface_energy_j_per_m2;
    x_length_ = scene.x_length_m;
    y_length_ = scene.y_length_m;
  }
  void on_sample(const System& system, std::span<const graph::BondEvent> new_events) override {
    const Sample s = measure(system);
    series_ += fmt::format("{:.9g},{:.17g},{:.17g},{:.17g},{},{:.9g},{:.9g}\n", s.t_star, s.t_s,
                           s.cluster_fraction_bonds, s.cluster_fraction_contacts, s.bond_count,
                           s.ke_agglomerate_over_surface, s.com_z_over_d);
    for (const graph::BondEvent& e : new_events)
      events_ += fmt::format("{:.17g},{:.9g},{},{},{},{:.9g},{:.9g}\n", e.time_s, e.time_s / period_s_, e.i, e.j,
                             e.kind == graph::BondEventKind::formed ? "formed" : "ruptured", e.overlap_m,
                             e.normal_velocity_m_per_s);
    event_count_ += new_events.size();
    // The agglomerate's particles, x and y unwrapped to the periodic image nearest the first
    // one, so that the agglomerate is in one piece however it drifts.
    const ParticleArrays& p = system.particles();
    const auto& members = system.cohesive_particles();
    const Vec3 anchor = p.position[members.front()];
    for (std::uint32_t k : members) {
      const Vec3 x = anchor + minimum_image(p.position[k] - anchor, x_length_, y_length_);
      const Vec3 v = p.velocity[k];
      const double ke = 0.5 * particle_mass_kg_ * norm_squared(v) / surface_j_;
      agglomerate_ += fmt::format("{:.9g},{},{:.9g},{:.9g},{:.9g},{:.6g},{:.6g},{:.6g},{:.6g}\n", s.t_star, p.id[k],
                                  x.x, x.y, x.z, v.x, v.y, v.z, ke);
    }
    last_ = s;
  }
  void write(const fs::path& dir) const {
    std::ofstream(dir / "series.csv") << "t_star,t_s,cluster_fraction_bonds,cluster_fraction_contacts,bond_count,"
                                         "ke_agglomerate_over_surface,com_z_over_d\n"
                                      << series_;
    std::ofstream(dir / "events.csv") << "t_s,t_star,i,j,kind,overlap_m,normal_velocity_m_per_s\n" << events_;
    std::ofstream(dir / "agglomerate.csv")
        << "t_star,id,x_m,y_m,z_m,vx_m_per_s,vy_m_per_s,vz_m_per_s,ke_over_surface\n"
        << agglomerate_;
  }
  const Sample& last() const { return last_; }
  std::size_t event_count() const { return event_count_; }

 private:
  double period_s_, particle_mass_kg_ = 0.0, surface_j_ = 0.0, x_length_ = 0.0, y_length_ = 0.0;
  std::string series_, events_, agglomerate_;
  std::size_t event_count_ = 0;
  Sample last_;
};

// The settings a completed run was made with: a run folder is reused only when they match.
std::string settings_of(const BreakageStudyRequest& request, const RunSpec& run, const fs::path& out) {
  std::string s = fmt::format("sample_t_star={}", request.sample_t_star);
  for (const std::string& o : run_overrides(request, run, out)) s += ";" + o;
  return s;
}

struct RunOutcome {
  double wall_s = 0.0;
  std::size_t events = 0;
  double final_bonds = 0.0, final_contacts = 0.0;
  std::size_t n0 = 0;
};

// One run, start to end, its folder written whole (a temporary folder renamed at the end).
RunOutcome run_one(const BreakageStudyRequest& request, const RunSpec& run, const Scene& scene, const fs::path& out) {
  const auto start = std::chrono::steady_clock::now();
  System system(scene);
  auto integrator = make_integrator(scene, system);
  RunRecorder recorder(scene);
  RunLoop loop(system, *integrator, request.sample_t_star / scene.vibration->frequency_hz, scene.end_time_s);
  loop.add_observer(recorder);
  loop.run_to_end();
  RunOutcome o;
  o.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  o.events = recorder.event_count();
  o.final_bonds = recorder.last().cluster_fraction_bonds;
  o.final_contacts = recorder.last().cluster_fraction_contacts;
  o.n0 = system.cohesive_particles().size();
  const fs::path dir = out / "runs" / run.id();
  const fs::path tmp = out / "runs" / ("." + run.id() + ".partial");
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  recorder.write(tmp);
  std::ofstream(tmp / "run.csv") << "key,value\n"
                                 << "protocol," << run.protocol << "\nintegrator," << run.integrator << "\nphi,"
                                 << number(run.phi) << "\nreplica," << run.replica << "\nseed," << run.seed
                                 << "\nperiods," << number(run.periods) << "\nn0," << o.n0 << "\nwall_s,"
                                 << fmt::format("{:.3f}", o.wall_s) << "\nevents," << o.events << "\nsteps,"
                                 << integrator->stats().macro_steps << "\n";
  std::ofstream(tmp / "settings.txt") << settings_of(request, run, out) << "\n";
  fs::rename(tmp, dir);
  return o;
}

std::vector<RunSpec> plan(const BreakageStudyRequest& request) {
  std::vector<RunSpec> runs;
  auto add = [&](const std::string& protocol, const std::string& integrator, double phi) {
    // The lattice has no perturbation: its replicas would be identical, so it has one.
    const unsigned replicas = protocol == "lattice" ? 1u : request.replicas;
    for (unsigned r = 0; r < replicas; ++r) {
      RunSpec s;
      s.protocol = protocol;
      s.integrator = integrator;
      s.phi = phi;
      s.replica = r;
      s.seed = protocol == "lattice" ? 0 : r + 1;
      s.periods = phi <= request.low_phi_limit ? request.periods_low_phi : request.periods;
      runs.push_back(s);
    }
  };
  for (const std::string& p : request.protocols)
    for (double phi : request.phi) add(p, request.integrator, phi);
  if (!request.compare_integrator.empty() && request.compare_integrator != request.integrator)
    add(request.compare_protocol, request.compare_integrator, request.compare_phi);
  return runs;
}

// A CSV field's text inside double quotes: each quote doubled (RFC 4180).
std::string csv_quoted(const std::string& text) {
  std::string s;
  for (char c : text) s += c == '"' ? std::string("\"\"") : std::string(1, c);
  return s;
}

std::string joined(const std::vector<std::string>& v, const char* sep) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

// A stop before the runs (bad input, a folder that cannot be used): the exit status and the
// line that says why.
struct Verdict {
  int status = 0;
  std::string message;
};

// Under MPI, where a message comes from: " (rank R of K on HOST)"; nothing in one process.
std::string where(const MpiRanks& ranks) { return ranks.joined() ? " (" + ranks.label() + ")" : std::string(); }

// The verdicts of every rank made one, the largest status. Rank 0 prints its message; another
// rank prints its own only when rank 0 found nothing (a file missing on that rank's host), so
// that what every rank found is said once.
int agreed(const MpiRanks& ranks, const Verdict& verdict) {
  const int root_status = ranks.joined() ? std::stoi(ranks.from_root(std::to_string(verdict.status))) : verdict.status;
  const int status = ranks.worst(verdict.status);
  if (verdict.status != 0 && (ranks.root() || root_status == 0))
    std::fprintf(stderr, "%s%s\n", verdict.message.c_str(), ranks.root() ? "" : where(ranks).c_str());
  return status;
}

// The items of `count` this rank takes, in a fixed order: k = rank, rank + K, rank + 2K, ...
std::vector<std::size_t> share_of(std::size_t count, const MpiRanks& ranks) {
  std::vector<std::size_t> mine;
  for (std::size_t k = static_cast<std::size_t>(ranks.rank()); k < count; k += static_cast<std::size_t>(ranks.size()))
    mine.push_back(k);
  return mine;
}

// Under MPI with K > 1 ranks, the study's folder is where every rank reads and writes its runs
// (a shared filesystem across hosts): rank 0 writes a token there, every rank reads it back.
// The probe file is removed once every rank has read it.
Verdict shared_folder_verdict(const MpiRanks& ranks, const fs::path& out) {
  const fs::path probe = out / ".ranks_probe";
  std::string token;
  if (ranks.root()) {
    token = fmt::format("{} {} {}", ranks.host(), getpid(), std::chrono::system_clock::now().time_since_epoch().count());
    std::ofstream(probe) << token;
  }
  token = ranks.from_root(token);
  std::ifstream in(probe);
  std::string seen;
  std::getline(in, seen);
  if (seen == token) return {};
  return {1, fmt::format("dem study breakage: --out-dir {} is not the same folder on every rank (rank 0 wrote {} and "
                         "this rank does not find it there): under MPI the study's folder must be on a filesystem "
                         "every host sees (docs/breakage.md, \"Under MPI\")",
                         out.string(), probe.string())};
}

// Everything the options, the folders and the scenes can be found wrong in before any work:
// every run's scene and the preparation's, the settled runs without their prepared state
// (which does not exist yet).
Verdict input_verdict(const BreakageStudyRequest& request, const std::vector<RunSpec>& runs) {
  auto refuse = [](const std::string& why) { return Verdict{2, "dem study breakage: " + why}; };
  if (request.phi.empty()) return refuse("--phi needs at least one value");
  if (!(request.periods > 0.0) || !(request.periods_low_phi > 0.0) || !(request.sample_t_star > 0.0) ||
      !(request.fit_from_t_star >= 0.0))
    return refuse("--periods, --periods-low-phi and --sample must be > 0, --fit-from >= 0");
  if (request.replicas < 1) return refuse("--replicas must be at least 1");
  if (request.protocols.empty()) return refuse("--protocol needs at least one of lattice, perturbed, settled");
  for (const std::string& p : request.protocols)
    if (!known_protocol(p)) return refuse(fmt::format("unknown protocol '{}': expected lattice, perturbed or settled", p));
  for (const std::string& k : {request.integrator, request.compare_integrator})
    if (!k.empty() && k != "fixed" && k != "multirate" && k != "hybrid")
      return refuse(fmt::format("unknown integrator '{}': expected fixed, multirate or hybrid", k));
  if (!request.compare_integrator.empty() && !known_protocol(request.compare_protocol))
    return refuse(fmt::format("unknown --compare-protocol '{}'", request.compare_protocol));

  const fs::path out(request.out_dir);
  if (const auto problem = output_folder_problem(request.out_dir))
    return refuse(fmt::format("--out-dir {}: {}", request.out_dir, *problem));
  if (!request.report_script.empty()) {
    for (const std::string& file : {std::string("/usr/bin/python3"), request.report_script})
      if (!fs::is_regular_file(file)) return refuse(fmt::format("{}: no such file (the report needs it)", file));
    if (const auto problem = output_folder_problem(request.docs_dir))
      return refuse(fmt::format("--docs {}: {}", request.docs_dir, *problem));
  }
  try {
    std::vector<std::string> checked;
    for (const RunSpec& r : runs) {
      std::vector<std::string> o;
      for (const std::string& x : run_overrides(request, r, out))
        if (x.rfind("particles.from_run", 0) != 0) o.push_back(x);
      std::string key;
      for (const std::string& x : o) key += x + ";";
      if (std::find(checked.begin(), checked.end(), key) != checked.end()) continue;
      checked.push_back(key);
      check_study_scene(load_scene_file(request.scene_path, o), request.scene_path);
    }
    if (std::any_of(runs.begin(), runs.end(), [](const RunSpec& r) { return r.protocol == "settled"; }))
      (void)load_scene_file(request.settling_scene, request.settling_overrides);
  } catch (const SceneError& e) {
    return {2, fmt::format("dem: {}", e.what())};
  }
  return {};
}

// The index of the runs, the kinetics, the study's own record, then the report: rank 0's
// work once every run is done. `jobs`: the runs that ran at once, over all ranks.
int write_study_files(const BreakageStudyRequest& request, const std::vector<RunSpec>& runs, std::size_t todo,
                      unsigned jobs, std::chrono::steady_clock::time_point study_start, const MpiRanks& ranks) {
  const fs::path out(request.out_dir);
  {
    std::ofstream index(out / "runs.csv");
    index << "run_id,protocol,integrator,phi,replica,seed,n0,periods,wall_s,events,final_bonds,final_contacts\n";
    for (const RunSpec& r : runs) {
      const breakage::Table info = breakage::read_table((out / "runs" / r.id() / "run.csv").string());
      std::map<std::string, std::string> kv;
      for (const auto& row : info.rows)
        if (row.size() >= 2) kv[row[0]] = row[1];
      const breakage::Table series = breakage::read_table((out / "runs" / r.id() / "series.csv").string());
      const auto bonds = series.numbers("cluster_fraction_bonds");
      const auto contacts = series.numbers("cluster_fraction_contacts");
      index << fmt::format("{},{},{},{},{},{},{},{},{},{},{:.9g},{:.9g}\n", r.id(), r.protocol, r.integrator,
                           number(r.phi), r.replica, r.seed, kv["n0"], number(r.periods), kv["wall_s"], kv["events"],
                           bonds.back(), contacts.back());
    }
  }
  breakage::KineticsOptions kinetics;
  kinetics.fit_from_t_star = request.fit_from_t_star;
  kinetics.bootstrap_samples = request.bootstrap_samples;
  if (!breakage::write_kinetics(out.string(), runs, kinetics)) return 1;
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - study_start).count();
  {
    // What the report needs to know of the study; the material constants of the first run.
    const Scene scene = load_scene_file(request.scene_path, request.overrides);
    const Material* m = scene.cohesive_material();
    std::vector<std::string> phis;
    for (double p : request.phi) phis.push_back(number(p));
    double run_seconds = 0.0;
    const breakage::Table index = breakage::read_table((out / "runs.csv").string());
    for (double s : index.numbers("wall_s")) run_seconds += s;
    const std::time_t now = std::time(nullptr);
    char date[32];
    std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
    std::ofstream info(out / "study.csv");
    info << "key,value\n"
         << "command,\"" << csv_quoted(request.command_line) << "\"\n"
         << fmt::format("wall_seconds,{:.1f}\n", wall_s) << fmt::format("run_seconds_sum,{:.1f}\n", run_seconds)
         << "runs," << runs.size() << "\nruns_this_time," << todo << "\njobs," << jobs << "\nprotocols,"
         << joined(request.protocols, ";") << "\nintegrator," << request.integrator << "\ncompare_integrator,"
         << request.compare_integrator << "\ncompare_phi,"
         << (request.compare_integrator.empty() ? "" : number(request.compare_phi)) << "\ncompare_protocol,"
         << (request.compare_integrator.empty() ? "" : request.compare_protocol) << "\nreplicas," << request.replicas
         << "\nphi_list," << joined(phis, ";") << "\nsample_t_star," << number(request.sample_t_star)
         << "\nfit_from_t_star," << number(request.fit_from_t_star) << "\nlow_phi_limit,"
         << number(request.low_phi_limit) << "\nperiods_long," << number(request.periods_low_phi)
         << "\nperiods_short," << number(request.periods) << "\nperturbation_m," << number(kPerturbation_m)
         << "\nsettling_scene," << request.settling_scene << "\nbootstrap_samples," << request.bootstrap_samples << "\nn0,"
         << index.numbers("n0").front() << "\nd_m," << number(m->diameter_m) << "\nsurface_energy_j_per_m2,"
         << number(m->surface_energy_j_per_m2) << "\nparticle_mass_kg," << fmt::format("{:.9g}", m->mass_kg())
         << "\nperiod_s," << number(1.0 / scene.vibration->frequency_hz) << "\ndate," << date << "\n";
  }
  {
    // Every invocation, appended: the study's total cost survives being run in several goes.
    const bool fresh = !fs::exists(out / "invocations.csv");
    std::ofstream log(out / "invocations.csv", std::ios::app);
    if (fresh) log << "date_utc,wall_seconds,runs_computed,runs_in_plan,jobs,command\n";
    const std::time_t now = std::time(nullptr);
    char stamp[32];
    std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
    log << stamp << "," << fmt::format("{:.1f}", wall_s) << "," << todo << "," << runs.size() << "," << jobs
        << ",\"" << csv_quoted(request.command_line) << "\"\n";
  }
  std::printf("study: %zu runs (%zu this time) in %.0f s%s; wrote %s (runs.csv, kinetics.csv, replica_fits.csv, "
              "mean_series.csv, phi_fits.csv, study.csv)\n",
              runs.size(), todo, wall_s, ranks.joined() ? fmt::format(" on {} ranks", ranks.size()).c_str() : "",
              out.c_str());
  if (!request.report_script.empty()) {
    std::fflush(stdout);
    const int status = run_child({"/usr/bin/python3", request.report_script, out.string(), request.docs_dir},
                                 out / "report.log");
    std::ifstream log(out / "report.log");
    std::printf("%s", std::string(std::istreambuf_iterator<char>(log), {}).c_str());
    if (status != 0) {
      std::fprintf(stderr, "dem study breakage: the report failed (%s, exit %d)\n", request.report_script.c_str(),
                   status);
      return 1;
    }
  }
  return 0;
}

// The study on this rank (one process: all of it). Every rank takes every step below in the
// same order; the steps between phases that need one answer for all ranks are collectives.
int run_study(const BreakageStudyRequest& request, const MpiRanks& ranks) {
  const auto study_start = std::chrono::steady_clock::now();
  const fs::path out(request.out_dir);
  const std::vector<RunSpec> runs = plan(request);
  // Runs at once on this rank, and each run's threads: under MPI one run at a time with all of
  // the rank's cores unless --jobs is given (docs/breakage.md, "Under MPI"); in one process,
  // --jobs runs (default: one per core). Each run gets OMP_NUM_THREADS threads when it is set,
  // else its share of the cores, so that runs at once do not oversubscribe them (with two runs
  // of two threads each on two cores the study took 1.7 times as long).
  const unsigned jobs = ranks.joined() && !request.jobs_given ? 1u : request.jobs;
  const int threads_per_run = requested_thread_count() > 0
                                  ? requested_thread_count()
                                  : std::max(1, ranks.cores() / static_cast<int>(jobs));
  const unsigned jobs_of_all_ranks = jobs * static_cast<unsigned>(ranks.size());

  // 0. Bad input is found before any work.
  if (const int status = agreed(ranks, input_verdict(request, runs)); status != 0) return status;

  // The input is good: now the study's folder, made by rank 0 and seen by every rank.
  Verdict folder;
  if (ranks.root()) {
    std::error_code ec;
    fs::create_directories(out / "runs", ec);
    if (ec || !fs::is_directory(out / "runs"))
      folder = {1, fmt::format("dem study breakage: cannot use {} as the study's folder", out.string())};
  }
  if (const int status = agreed(ranks, folder); status != 0) return status;
  if (ranks.size() > 1) {
    const int status = agreed(ranks, shared_folder_verdict(ranks, out));
    if (ranks.root()) fs::remove(out / ".ranks_probe");
    if (status != 0) return status;
  }

  // 1. The settled protocol's beds, one child `dem run` per seed not yet prepared (rank 0
  // says which; the ranks take them in turn).
  std::vector<std::uint64_t> to_prepare;
  {
    std::string listed;
    if (ranks.root()) {
      std::vector<std::uint64_t> seeds;
      for (const RunSpec& r : runs)
        if (r.protocol == "settled" && std::find(seeds.begin(), seeds.end(), r.seed) == seeds.end())
          seeds.push_back(r.seed);
      for (std::uint64_t s : seeds)
        if (!fs::exists(prepared_file(out, s))) listed += fmt::format("{} ", s);
    }
    std::istringstream in(ranks.from_root(listed));
    for (std::uint64_t s = 0; in >> s;) to_prepare.push_back(s);
  }
  if (!to_prepare.empty()) {
    std::error_code ec;
    fs::create_directories(out / "prepared", ec);
    if (ranks.root())
      std::printf("preparing %zu settled beds (%s, %d at once)\n", to_prepare.size(), request.settling_scene.c_str(),
                  static_cast<int>(std::min<std::size_t>(jobs_of_all_ranks, to_prepare.size())));
    std::fflush(stdout);
    const std::vector<std::size_t> mine = share_of(to_prepare.size(), ranks);
    std::vector<int> status(mine.size(), 0);
    on_threads(mine.size(), jobs, [&](std::size_t n) {
      const std::uint64_t seed = to_prepare[mine[n]];
      const fs::path target = prepared_file(out, seed);
      const fs::path partial = target.string() + ".partial.h5";
      std::vector<std::string> argv = {fs::read_symlink("/proc/self/exe").string(), "run", request.settling_scene,
                                       "--quiet", "--force", "--out", partial.string(), "--threads",
                                       std::to_string(threads_per_run), "--set",
                                       fmt::format("particles.lattice.seed={}", seed)};
      for (const std::string& o : request.settling_overrides) {
        argv.push_back("--set");
        argv.push_back(o);
      }
      fs::remove(partial);
      status[n] = run_child(argv, target.string() + ".log");
      if (status[n] == 0) fs::rename(partial, target);
    });
    int failed = 0;
    for (std::size_t n = 0; n < mine.size(); ++n)
      if (status[n] != 0) {
        const std::uint64_t seed = to_prepare[mine[n]];
        std::fprintf(stderr, "dem study breakage: the preparation of seed %llu failed (exit %d)%s: see %s.log\n",
                     static_cast<unsigned long long>(seed), status[n], where(ranks).c_str(),
                     prepared_file(out, seed).c_str());
        failed = std::max(failed, status[n] == 2 ? 2 : 1);
        if (!ranks.joined()) break;  // one process: the first failure, as before
      }
    if (const int worst = ranks.worst(failed); worst != 0) return worst;
  }

  // 2. Which runs are done (rank 0 reads the folder): a run whose folder exists is done; one
  // made with other settings is refused. Then every scene of this rank's runs, in this thread
  // (particles.from_run reads HDF5, which is not built thread-safe), before the first run: a
  // bad key is exit 2 before any work.
  Verdict resume;
  std::string done_flags(runs.size(), '0');
  if (ranks.root())
    for (std::size_t k = 0; k < runs.size(); ++k) {
      const fs::path dir = out / "runs" / runs[k].id();
      if (!fs::exists(dir / "run.csv")) continue;
      std::ifstream in(dir / "settings.txt");
      std::string settings;
      std::getline(in, settings);
      if (settings != settings_of(request, runs[k], out)) {
        resume = {2, fmt::format("dem study breakage: {} was made with other settings ({}); use another --out-dir or "
                                 "remove it",
                                 dir.string(), settings)};
        break;
      }
      done_flags[k] = '1';
    }
  if (const int status = agreed(ranks, resume); status != 0) return status;
  done_flags = ranks.from_root(done_flags);
  std::vector<std::size_t> order;  // the runs to run, in the plan's order
  for (std::size_t k = 0; k < runs.size(); ++k)
    if (done_flags[k] == '0') order.push_back(k);
  const std::size_t todo = order.size();
  std::vector<std::size_t> mine;  // this rank's: every K-th of them
  for (std::size_t n : share_of(order.size(), ranks)) mine.push_back(order[n]);
  std::vector<Scene> scenes(runs.size());
  Verdict loading;
  try {
    for (std::size_t k : mine) {
      scenes[k] = load_scene_file(request.scene_path, run_overrides(request, runs[k], out));
      check_study_scene(scenes[k], request.scene_path);
    }
  } catch (const SceneError& e) {
    loading = {2, fmt::format("dem: {}", e.what())};
  } catch (const std::exception& e) {
    loading = {2, fmt::format("dem study breakage: {}", e.what())};
  }
  if (const int status = agreed(ranks, loading); status != 0) return status;
  if (ranks.root()) {
    if (ranks.joined())
      std::printf("%zu runs: %zu done before, %zu to run on %d ranks (on each: %u at once, %d thread%s per run)\n",
                  runs.size(), runs.size() - todo, todo, ranks.size(), jobs, threads_per_run,
                  threads_per_run == 1 ? "" : "s");
    else
      std::printf("%zu runs: %zu done before, %zu to run, %u at once, %d thread%s per run\n", runs.size(),
                  runs.size() - todo, todo, jobs, threads_per_run, threads_per_run == 1 ? "" : "s");
  }
  std::fflush(stdout);

  // 3. This rank's runs; they share nothing (no global state).
  std::vector<std::string> failures(runs.size());
  std::mutex print;
  std::size_t finished = 0;
  ProgressLine progress(true);
  on_threads(mine.size(), jobs, [&](std::size_t n) {
    const std::size_t k = mine[n];
    const RunSpec& run = runs[k];
    set_thread_count(threads_per_run);  // this run thread's own OpenMP threads (the count is per thread)
    if (ranks.joined()) {
      const std::lock_guard<std::mutex> lock(print);
      std::printf("%s: starts %s\n", ranks.label().c_str(), run.id().c_str());
      std::fflush(stdout);
    }
    RunOutcome o;
    try {
      o = run_one(request, run, scenes[k], out);
    } catch (const std::exception& e) {  // NumericalError, a SceneError of System, a full disk
      failures[k] = e.what();
      const std::lock_guard<std::mutex> lock(print);
      progress.finish();
      std::fprintf(stderr, "dem study breakage: %s%s: %s\n", run.id().c_str(), where(ranks).c_str(), e.what());
      return;
    }
    scenes[k] = Scene{};  // its memory back
    const std::lock_guard<std::mutex> lock(print);
    ++finished;
    progress.finish();
    std::printf("[%zu/%zu%s] %s: %zu bond events, N/N0 at end %.3f (bonds) %.3f (contacts), %.1f s\n", finished,
                mine.size(), ranks.joined() ? (" on " + ranks.label()).c_str() : "", run.id().c_str(), o.events,
                o.final_bonds, o.final_contacts, o.wall_s);
    std::fflush(stdout);
    progress.update([&] {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - study_start).count();
      return fmt::format("{} of {} runs, {:.0f} s, ETA {:.0f} s", finished, mine.size(), elapsed,
                         elapsed / static_cast<double>(finished) * static_cast<double>(mine.size() - finished));
    });
  });
  progress.finish();

  // Every rank's failures, on rank 0: one line each, "run index TAB rank label TAB message".
  std::string failed_here;
  for (std::size_t k = 0; k < runs.size(); ++k)
    if (!failures[k].empty()) {
      std::string message = failures[k];
      std::replace(message.begin(), message.end(), '\n', ' ');
      std::replace(message.begin(), message.end(), '\t', ' ');
      failed_here += fmt::format("{}\t{}\t{}\n", k, ranks.label(), message);
    }
  int status = 0;
  for (const std::string& text : ranks.gathered(failed_here)) {
    std::istringstream lines(text);
    for (std::string line; std::getline(lines, line);) {
      status = 1;
      const std::size_t tab1 = line.find('\t'), tab2 = line.find('\t', tab1 + 1);
      const RunSpec& run = runs[std::stoul(line.substr(0, tab1))];
      if (!ranks.joined()) {
        std::fprintf(stderr, "dem study breakage: no report: %s failed (the other runs are kept; run the study again)\n",
                     run.id().c_str());
        break;  // one process: the first failure, as before
      }
      std::fprintf(stderr,
                   "dem study breakage: no report: %s (protocol %s, integrator %s, phi %s, replica %u, seed %llu) "
                   "failed on %s: %s (the other runs are kept; run the study again)\n",
                   run.id().c_str(), run.protocol.c_str(), run.integrator.c_str(), number(run.phi).c_str(),
                   run.replica, static_cast<unsigned long long>(run.seed), line.substr(tab1 + 1, tab2 - tab1 - 1).c_str(),
                   line.substr(tab2 + 1).c_str());
    }
    if (status != 0 && !ranks.joined()) break;
  }
  if ((status = ranks.worst(status)) != 0) return status;

  // 4. The study's files, on rank 0 once every rank is done; the others wait for its status.
  if (ranks.root()) status = write_study_files(request, runs, todo, jobs_of_all_ranks, study_start, ranks);
  return std::stoi(ranks.from_root(std::to_string(status)));
}

}  // namespace

std::string RunSpec::id() const {
  return fmt::format("{}-{}-phi{}-r{}", protocol, integrator, number(phi), replica);
}

int breakage_study_command(const BreakageStudyRequest& request) {
  std::optional<MpiRanks> ranks;
  try {
    ranks.emplace();
  } catch (const MpiUnavailable& e) {
    std::fprintf(stderr, "dem study breakage: %s\n", e.what());
    return 2;
  }
  try {
    return run_study(request, *ranks);
  } catch (const std::exception& e) {
    // Not an outcome of a run (those are caught and reported above): the folder, the disk.
    std::fprintf(stderr, "dem study breakage: %s%s\n", e.what(), where(*ranks).c_str());
    if (ranks->size() > 1) ranks->abort(1);  // the other ranks would wait for this one for ever
    return 1;
  }
}

}  // namespace dem
