// The `dem` program: dem run | verify | export | bench | study. See docs/ and `dem --help`.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <optional>
#include <string>
#include <thread>
#include <cstdio>

#include "commands.hpp"
#include "data_paths.hpp"
#include "dem/parallel/omp_wait_policy.hpp"
#include "dem/parallel/parallel_for.hpp"

#ifndef DEM_VERSION
#define DEM_VERSION "unknown"
#endif

int main(int argc, char** argv) {
  dem::use_default_omp_wait_policy(argv);  // dem/parallel/omp_wait_policy.hpp
  CLI::App app{"dem: discrete element simulation of a cohesive agglomerate in a vibrated granular bed"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "dem " DEM_VERSION, "Print the version and exit");

  dem::RunRequest run;
  bool quiet = false;
  CLI::App* run_cmd = app.add_subcommand("run", "Run a scene and write an HDF5 file (layout: docs/output.md)");
  run_cmd->add_option("scene", run.scene_path, "Scene file (TOML; keys: docs/scene.md)");
  run_cmd->add_option("--resume", run.resume_path,
                      "Continue the run in FILE.h5 from its latest checkpoint (no scene file; --set only "
                      "run.periods or run.time, to extend it)")
      ->type_name("FILE.h5");
  run_cmd->add_option("--set", run.overrides, "Override a scene key: --set dotted.key=value (repeatable)")
      ->type_name("KEY=VALUE");
  run_cmd->add_option("--out", run.output_path, "Output file (default: <scene name>.h5 in the current directory)");
  run_cmd->add_flag("--force", run.force, "Replace the output file if it exists");
  run_cmd->add_option("--log", run.log_path, "Also write the batch log (one line per sample) to FILE")
      ->type_name("FILE");
  run_cmd->add_option("--checkpoint-every", run.checkpoint_every_s,
                      "Also checkpoint at the first sample after this many wall-clock seconds (0: off)")
      ->capture_default_str()->check(CLI::NonNegativeNumber)->type_name("SECONDS");
  run_cmd->add_flag("--quiet", quiet, "No progress line and no batch log on stdout");
  run_cmd->add_option("--threads", run.threads,
                      "Threads of this process (default: the scene's run.threads, else OMP_NUM_THREADS, else all cores); results do not "
                      "depend on it, bit for bit")
      ->check(CLI::Range(1, dem::kMaxThreadCount))->type_name("N");

  // CLI::PositiveNumber's message names a range up to 1.8e308; this one says what is meant.
  const CLI::Validator positive(
      [](std::string& text) {
        double value = 0.0;
        return CLI::detail::lexical_cast(text, value) && value > 0.0 ? std::string() : "must be a number > 0, not " + text;
      },
      "> 0");
  dem::VerifyRequest verify;
  CLI::App* verify_cmd = app.add_subcommand(
      "verify", "Read a run file back whole, every checksum checked: exit 0 if it reads, 1 if damaged, 2 if not a "
                "dem run file (docs/output.md)");
  verify_cmd->add_option("file", verify.path, "The run file")->type_name("RUN.h5")->required();

  dem::BenchRequest bench;
  bool small_only = false;
  CLI::App* bench_cmd = app.add_subcommand("bench", "Speed of the fixed-step engine on the paper's scene");
  CLI::Option* bench_scene = bench_cmd->add_option("scene", bench.scene_path, "Scene file (default: dem's paper.toml)");
  bench_cmd->add_option("--set", bench.overrides, "Override a scene key (repeatable)")->type_name("KEY=VALUE");
  bench_cmd->add_option("--dt", bench.dt_s, "Time step (s)")->capture_default_str()->check(positive);
  bench_cmd->add_option("--windows", bench.windows, "Timed windows per case")->capture_default_str()->check(CLI::Range(1, 1000000));
  bench_cmd->add_option("--steps", bench.steps_per_window, "Steps per window")
      ->capture_default_str()->check(CLI::Range(1ull, 1000000000ull));
  bench_cmd->add_flag("--no-large", small_only, "Skip the 64 x 64 x 64 bed");
  bench_cmd->add_option("--threads", bench.threads,
                        "Threads (default: OMP_NUM_THREADS, else all cores); a list (1,2): the paper scene and the 64^3 bed at each count, "
                        "windows interleaved, with the speed ratios to the first")
      ->delimiter(',')->check(CLI::Range(1, dem::kMaxThreadCount))->type_name("N[,N...]");
  bench_cmd->add_option("--grain", bench.grain,
                        "Items (particles, listed pairs) below which a loop runs on one thread (default: dem's)")
      ->check(CLI::PositiveNumber);
  CLI::Option* checksum_cost = bench_cmd->add_flag("--checksum-cost", bench.checksum_cost,
                      "Instead: `dem run` of the scene with its full output, with and without checksums, --windows "
                      "runs each, interleaved");
  bench_cmd->add_flag("--vec3-vs-eigen", bench.vec3_vs_eigen,
                      "Instead: the pair-force loop over dem::Vec3 against the same loop over Eigen::Vector3d, "
                      "20 x --windows interleaved pairs of timings")
      ->excludes(checksum_cost);
  bench_cmd->add_flag("--particle-order", bench.particle_order,
                      "Instead: neighbor.reorder = \"cells\" against \"none\" on the 64^3 bed started from a "
                      "shuffled particle order (and the paper scene), windows interleaved")
      ->excludes(checksum_cost);

  dem::StudyRequest study;
  CLI::App* study_cmd = app.add_subcommand("study", "Studies: work-precision (docs/work_precision.md), breakage (docs/breakage.md)");
  CLI::App* wp_cmd = study_cmd->add_subcommand("work-precision", "Error against wall time for every integrator");
  study_cmd->require_subcommand(1);
  CLI::Option* wp_scene = wp_cmd->add_option("--scene", study.scene_path, "The paper's scene (default: dem's paper.toml)");
  CLI::Option* wp_gas = wp_cmd->add_option("--gas-scene", study.gas_scene_path,
                                           "The granular gas (default: dem's granular_gas.toml)");
  wp_cmd->add_option("--docs", study.docs_dir, "Where to write the report (docs: the committed one)")
      ->capture_default_str();
  wp_cmd->add_flag("--quick", study.quick, "Fixed ladder down to t_c/800 only");
  dem::BreakageStudyRequest breakage;
  breakage.jobs = std::max(1u, std::thread::hardware_concurrency());  // all local cores
  CLI::App* breakage_cmd = study_cmd->add_subcommand(
      "breakage", "Sweep phi, fit the first-order breakage rate k_d and ln k_d against phi (docs/breakage.md)");
  CLI::Option* breakage_scene =
      breakage_cmd->add_option("--scene", breakage.scene_path, "The scene (default: dem's paper.toml)");
  CLI::Option* settling_scene = breakage_cmd->add_option("--settling-scene", breakage.settling_scene,
                                                         "The settled protocol's preparation (default: dem's settling.toml)");
  breakage_cmd->add_option("--protocol", breakage.protocols, "Initial-state protocols: lattice, perturbed, settled")
      ->delimiter(',')->capture_default_str();
  breakage_cmd->add_option("--phi", breakage.phi, "Energy ratios to run")->delimiter(',')->capture_default_str();
  breakage_cmd->add_option("--replicas", breakage.replicas, "Replicas per protocol and phi (seeds 1..R)")
      ->capture_default_str()->check(CLI::Range(1u, 100000u));
  breakage_cmd->add_option("--periods", breakage.periods, "Length of each run, in periods")->capture_default_str();
  breakage_cmd->add_option("--periods-low-phi", breakage.periods_low_phi, "Length of the runs at phi <= --low-phi")
      ->capture_default_str();
  breakage_cmd->add_option("--low-phi", breakage.low_phi_limit, "See --periods-low-phi")->capture_default_str();
  breakage_cmd->add_option("--sample", breakage.sample_t_star, "Sampling interval, in periods")->capture_default_str();
  breakage_cmd->add_option("--fit-from", breakage.fit_from_t_star, "Start of the fit window, t*")->capture_default_str();
  breakage_cmd->add_option("--integrator", breakage.integrator, "The study's integrator")->capture_default_str();
  breakage_cmd->add_option("--compare-integrator", breakage.compare_integrator,
                           "A second ensemble with this integrator (empty: none)")->capture_default_str();
  breakage_cmd->add_option("--compare-protocol", breakage.compare_protocol, "... with this protocol")->capture_default_str();
  breakage_cmd->add_option("--compare-phi", breakage.compare_phi, "... at this phi")->capture_default_str();
  breakage_cmd->add_option("--bootstrap", breakage.bootstrap_samples, "Bootstrap resamples of the confidence intervals")
      ->capture_default_str();
  breakage_cmd->add_option("--set", breakage.overrides, "Override a scene key in every run (repeatable)")
      ->type_name("KEY=VALUE");
  breakage_cmd->add_option("--set-settling", breakage.settling_overrides, "Override a key of the preparation")
      ->type_name("KEY=VALUE");
  breakage_cmd->add_option("--out-dir", breakage.out_dir, "The study's files (runs, kinetics)")->capture_default_str();
  CLI::Option* breakage_docs = breakage_cmd->add_option(
      "--docs", breakage.docs_dir, "Where the report goes, reproduction.md and figures/ (default: <out-dir>/report)");
  CLI::Option* report_script = breakage_cmd->add_option(
      "--report", breakage.report_script, "Report script (default: dem's report_breakage.py; empty: no report)");
  CLI::Option* breakage_jobs =
      breakage_cmd
          ->add_option("--jobs,-j", breakage.jobs,
                       "Runs at once, each on OMP_NUM_THREADS threads if set, else cores / jobs (at least 1) "
                       "(under mpirun: on each rank, default 1)")
          ->capture_default_str()
          ->check(CLI::Range(1u, 1024u));

  dem::ExportRequest export_request;
  CLI::App* export_cmd = app.add_subcommand(
      "export", "A run's snapshots for OVITO, VMD, ase, LAMMPS (extxyz, lammps-dump) or ParaView (xdmf) "
                "(docs/visualisation.md)");
  export_cmd->add_option("run", export_request.input_path, "The run file (HDF5, with snapshots)")->required();
  export_cmd->add_option("--format", export_request.format, "extxyz, lammps-dump or xdmf")->required();
  export_cmd->add_option("--every", export_request.every, "Every K-th snapshot, from the first")->capture_default_str();
  export_cmd->add_option("--out", export_request.output_path,
                         "Output file (default: RUN.xyz, RUN.lammpstrj or RUN.xdmf beside the run file)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Bad command lines are bad input: exit status 2 (help is success).
    const int status = app.exit(e);
    return status == 0 ? 0 : 2;
  }
  // Defaults from dem's own data (data_paths.hpp), for the options not given; a path given
  // on the command line is the user's, relative to the current folder.
  std::optional<dem::DataPaths> data;
  std::string looked_in;
  bool data_missing = false;
  auto from_data = [&](CLI::Option* option, std::string& target, const std::string& file, bool is_scene) {
    if (option->count() > 0) return;
    if (!data) data = dem::find_data_paths(&looked_in);
    if (!data) {
      std::fprintf(stderr, "dem: cannot find dem's data for the default of %s (%s; looked in %s): give %s\n",
                   option->get_name().c_str(), file.c_str(), looked_in.c_str(), option->get_name().c_str());
      data_missing = true;
      return;
    }
    target = is_scene ? data->scene(file) : data->tool(file);
  };
  if (*run_cmd) {
    if (run.scene_path.empty() == run.resume_path.empty()) {
      std::fprintf(stderr, "dem run: give a scene file or --resume FILE.h5 (not both)\n");
      return 2;
    }
    run.progress = !quiet;
    run.batch_log = !quiet;
    return dem::run_command(run);
  }
  if (*verify_cmd) return dem::verify_command(verify);
  if (*breakage_cmd) {
    for (int k = 0; k < argc; ++k) breakage.command_line += (k ? " " : "") + std::string(argv[k]);
    from_data(breakage_scene, breakage.scene_path, "paper.toml", true);
    from_data(settling_scene, breakage.settling_scene, "settling.toml", true);
    from_data(report_script, breakage.report_script, "report_breakage.py", false);
    if (data_missing) return 2;
    if (breakage_docs->count() == 0) breakage.docs_dir = breakage.out_dir + "/report";
    breakage.jobs_given = breakage_jobs->count() > 0;
    return dem::breakage_study_command(breakage);
  }
  if (*export_cmd) return dem::export_command(export_request);
  if (*study_cmd) {
    from_data(wp_scene, study.scene_path, "paper.toml", true);
    from_data(wp_gas, study.gas_scene_path, "granular_gas.toml", true);
    if (!data) data = dem::find_data_paths(&looked_in);
    if (!data) {
      std::fprintf(stderr, "dem: cannot find dem's plot script plot_work_precision.py (looked in %s)\n", looked_in.c_str());
      return 2;
    }
    study.plot_script = data->tool("plot_work_precision.py");
    if (data_missing) return 2;
    return dem::study_command(study);
  }
  from_data(bench_scene, bench.scene_path, "paper.toml", true);
  if (data_missing) return 2;
  bench.large_bed = !small_only;
  return dem::bench_command(bench);
}
