#pragma once
// The subcommands of the `dem` program. Each returns the process exit status:
// 0 success, 1 runtime failure, 2 bad input; `dem run` stopped by SIGINT or SIGTERM (with
// a checkpoint) returns 128 + the signal number: 130, 143.
#include <string>
#include <vector>

namespace dem {

struct RunRequest {
  std::string scene_path;
  std::vector<std::string> overrides;  // --set key=value
  std::string output_path;             // empty: <scene name>.h5 in the current directory
  std::string resume_path;             // --resume FILE.h5: continue that run (scene_path empty)
  bool progress = true;                // a progress line when stderr is a terminal
};
int run_command(const RunRequest& request);

struct BenchRequest {
  std::string scene_path;              // the paper's scene
  std::vector<std::string> overrides;
  double dt_s = 3.17e-8;
  int windows = 5;                     // timed windows per case
  unsigned long long steps_per_window = 600;  // steps per window (every case the same)
  bool large_bed = true;               // also the 64 x 64 x 64 bed
};
int bench_command(const BenchRequest& request);

struct StudyRequest {
  std::string scene_path = "data/scenes/paper.toml";
  std::string gas_scene_path = "data/scenes/granular_gas.toml";
  std::string docs_dir = "docs";
  std::string plot_script = "tools/plot_work_precision.py";
  bool quick = false;  // fixed ladder down to t_c/800 only
};
int study_command(const StudyRequest& request);

struct BreakageStudyRequest {
  std::string scene_path = "data/scenes/paper.toml";
  std::vector<std::string> overrides;  // --set key=value, applied to every run
  std::vector<double> phi = {1, 2, 5, 10, 17, 25, 35, 50};
  double periods = 0.1;                // each run's length, in periods of the wall
  double sample_t_star = 0.002;        // sampling interval, in periods
  double fit_from_t_star = 0.02;       // start of the fit window (the paper's)
  std::string report_dir = "docs";
  std::string plot_script = "tools/plot_breakage.py";  // empty: no plot
  unsigned jobs = 1;                   // runs at once (threads)
};
int breakage_study_command(const BreakageStudyRequest& request);

}  // namespace dem
