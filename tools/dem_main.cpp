// The `dem` program: dem run | dem verify | dem bench | dem study. See docs/ and `dem --help`.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <string>
#include <thread>
#include <cstdio>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"dem: discrete element simulation of a cohesive agglomerate in a vibrated granular bed"};
  app.require_subcommand(1);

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
  run_cmd->add_flag("--quiet", quiet, "No progress line");

  dem::VerifyRequest verify;
  CLI::App* verify_cmd = app.add_subcommand(
      "verify", "Read a run file back whole, every checksum checked: exit 0 if it reads, 1 if damaged, 2 if not a "
                "dem run file (docs/output.md)");
  verify_cmd->add_option("file", verify.path, "The run file")->type_name("RUN.h5")->required();

  dem::BenchRequest bench;
  bool small_only = false;
  CLI::App* bench_cmd = app.add_subcommand("bench", "Speed of the fixed-step engine on the paper's scene");
  bench_cmd->add_option("scene", bench.scene_path, "Scene file")->capture_default_str();
  bench.scene_path = "data/scenes/paper.toml";
  bench_cmd->add_option("--set", bench.overrides, "Override a scene key (repeatable)")->type_name("KEY=VALUE");
  bench_cmd->add_option("--dt", bench.dt_s, "Time step (s)")->capture_default_str();
  bench_cmd->add_option("--windows", bench.windows, "Timed windows per case")->capture_default_str();
  bench_cmd->add_option("--steps", bench.steps_per_window, "Steps per window")->capture_default_str();
  bench_cmd->add_flag("--no-large", small_only, "Skip the 64 x 64 x 64 bed");
  bench_cmd->add_flag("--checksum-cost", bench.checksum_cost,
                      "Instead: `dem run` of the scene with its full output, with and without checksums, --windows "
                      "runs each, interleaved");

  dem::StudyRequest study;
  CLI::App* study_cmd = app.add_subcommand("study", "Studies: work-precision (docs/work_precision.md), breakage (docs/breakage.md)");
  CLI::App* wp_cmd = study_cmd->add_subcommand("work-precision", "Error against wall time for every integrator");
  study_cmd->require_subcommand(1);
  wp_cmd->add_option("--scene", study.scene_path, "The paper's scene")->capture_default_str();
  wp_cmd->add_option("--docs", study.docs_dir, "Where to write the report")->capture_default_str();
  wp_cmd->add_flag("--quick", study.quick, "Fixed ladder down to t_c/800 only");
  dem::BreakageStudyRequest breakage;
  breakage.jobs = std::max(1u, std::thread::hardware_concurrency());  // all local cores
  CLI::App* breakage_cmd = study_cmd->add_subcommand(
      "breakage", "Sweep phi, fit the first-order breakage rate k_d and ln k_d against phi (docs/breakage.md)");
  breakage_cmd->add_option("--scene", breakage.scene_path, "The scene (the paper's)")->capture_default_str();
  breakage_cmd->add_option("--settling-scene", breakage.settling_scene, "The settled protocol's preparation")
      ->capture_default_str();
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
  breakage_cmd->add_option("--docs", breakage.docs_dir, "Where the report goes (reproduction.md, figures/)")
      ->capture_default_str();
  breakage_cmd->add_option("--report", breakage.report_script, "Report script (empty: no report)")->capture_default_str();
  breakage_cmd->add_option("--jobs,-j", breakage.jobs, "Runs at once, one thread each")->capture_default_str()->check(CLI::Range(1u, 1024u));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Bad command lines are bad input: exit status 2 (help is success).
    const int status = app.exit(e);
    return status == 0 ? 0 : 2;
  }
  if (*run_cmd) {
    if (run.scene_path.empty() == run.resume_path.empty()) {
      std::fprintf(stderr, "dem run: give a scene file or --resume FILE.h5 (not both)\n");
      return 2;
    }
    run.progress = !quiet;
    return dem::run_command(run);
  }
  if (*verify_cmd) return dem::verify_command(verify);
  if (*breakage_cmd) {
    for (int k = 0; k < argc; ++k) breakage.command_line += (k ? " " : "") + std::string(argv[k]);
    return dem::breakage_study_command(breakage);
  }
  if (*study_cmd) return dem::study_command(study);
  bench.large_bed = !small_only;
  return dem::bench_command(bench);
}
