#pragma once
// The subcommands of the `dem` program. Each returns the process exit status:
// 0 success, 1 runtime failure, 2 bad input; `dem run` stopped by SIGINT or SIGTERM (with
// a checkpoint) returns 128 + the signal number: 130, 143.
#include <cstddef>
#include <string>
#include <vector>

namespace dem {

struct RunRequest {
  std::string scene_path;
  std::vector<std::string> overrides;  // --set key=value
  std::string output_path;             // empty: <scene name>.h5 in the current directory
  std::string resume_path;             // --resume FILE.h5: continue that run (scene_path empty)
  bool force = false;                  // --force: replace an existing output file
  std::string log_path;                // --log FILE: the batch log, also to this file (empty: none)
  double checkpoint_every_s = 60.0;    // --checkpoint-every: wall seconds between checkpoints (0: off)
  bool progress = true;                // a progress line when stderr is a terminal
  bool batch_log = true;               // the batch log on stdout when it is not a terminal
  bool checksums = true;               // WriterOptions::checksums; off only in dem bench --checksum-cost
  int threads = 0;                     // --threads: the process's threads (0: run.threads, else all cores)
};
int run_command(const RunRequest& request);

struct VerifyRequest {
  std::string path;  // the run file
};
// Reads the file whole, every checksum checked: 0 if it reads, 1 if it is damaged, 2 if it is
// not a dem run file (docs/output.md, "Checksums and dem verify").
int verify_command(const VerifyRequest& request);

struct BenchRequest {
  std::string scene_path;              // the paper's scene (dem_main: dem's paper.toml by default)
  std::vector<std::string> overrides;
  double dt_s = 3.17e-8;
  int windows = 5;                     // timed windows per case
  unsigned long long steps_per_window = 600;  // steps per window (every case the same)
  bool large_bed = true;               // also the 64 x 64 x 64 bed
  // Instead: the cost of the file's checksums, `dem run` of the scene with and without them,
  // `windows` runs each (docs/performance.md).
  bool checksum_cost = false;
  // Instead: the pair-force loop over dem::Vec3 against the same loop over Eigen::Vector3d,
  // 20 x `windows` interleaved pairs of timings (docs/performance.md).
  bool vec3_vs_eigen = false;
  // Instead: neighbor.reorder = "cells" against "none" (docs/performance.md, "Particle ordering
  // (issue 11)"): the 64^3 bed (unless --no-large) started from a shuffled particle order, and
  // the paper scene in its own order, at the first --threads count, windows interleaved.
  bool particle_order = false;
  // --threads: one count, the threads of every case (default: all cores); several (1,2), each
  // case at each count, windows interleaved, with the speed ratios to the first count.
  std::vector<int> threads;
  // --grain: the parallel loops' grain (dem::set_parallel_min_items) for every case; 0: the
  // process's default.
  std::size_t grain = 0;
};
int bench_command(const BenchRequest& request);

struct StudyRequest {
  // The paths of dem's data (dem_main fills them: data_paths.hpp).
  std::string scene_path;              // the paper's scene
  std::string gas_scene_path;          // the granular gas
  std::string docs_dir = "work_precision";  // the report; "docs" regenerates the committed one
  std::string plot_script;             // plot_work_precision.py
  bool quick = false;  // fixed ladder down to t_c/800 only
};
int study_command(const StudyRequest& request);

struct BreakageStudyRequest {
  // Scene and script paths: dem_main fills in dem's own (data_paths.hpp) when not given.
  std::string scene_path;                       // the paper's scene
  std::string settling_scene;                   // the settled protocol's preparation
  std::vector<std::string> overrides;           // --set key=value, applied to every run
  std::vector<std::string> settling_overrides;  // --set-settling key=value, applied to the preparation
  std::vector<std::string> protocols = {"lattice", "perturbed", "settled"};
  std::vector<double> phi = {0.01, 0.1, 1, 2, 5, 10, 17, 25, 35, 50};
  unsigned replicas = 8;
  double periods = 1.0;                // each run's length, in periods of the wall ...
  double periods_low_phi = 3.0;        // ... and at phi <= low_phi_limit
  double low_phi_limit = 2.0;
  double sample_t_star = 0.005;        // sampling interval, in periods
  double fit_from_t_star = 0.02;       // start of the fit window (the paper's)
  std::string integrator = "multirate";
  // One more ensemble at one phi with another integrator: fixed against adaptive.
  std::string compare_integrator = "fixed";  // empty: none
  std::string compare_protocol = "settled";
  double compare_phi = 5.0;
  std::size_t bootstrap_samples = 2000;
  std::string out_dir = "breakage_study";   // the runs' files and the kinetics
  std::string docs_dir = "breakage_study/report";  // the report: reproduction.md and figures/
  std::string report_script;                // report_breakage.py; empty: no report
  unsigned jobs = 1;                   // runs at once (threads)
  bool jobs_given = false;             // --jobs on the command line (under MPI the default is 1 per rank)
  std::string command_line;            // as typed, for the report
};
int breakage_study_command(const BreakageStudyRequest& request);

// `dem export RUN.h5 --format F [--every K] [--out FILE]` (docs/visualisation.md).
struct ExportRequest {
  std::string input_path;   // the run file
  std::string format;       // extxyz, lammps-dump or xdmf
  long long every = 1;      // every K-th snapshot, from the first
  std::string output_path;  // empty: RUN.xyz, RUN.lammpstrj or RUN.xdmf beside the run file
};
int export_command(const ExportRequest& request);

}  // namespace dem
