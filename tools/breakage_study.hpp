#pragma once
// `dem study breakage`, shared between its two halves: the runs (breakage_study.cpp: the
// ensemble of protocol x integrator x phi x replica, each run's files under OUT/runs/) and
// the kinetics (breakage_kinetics.cpp: the fits over the replicas, read back from those
// files). The layout of OUT is documented in docs/breakage.md.
#include <cstdint>
#include <string>
#include <vector>

namespace dem::breakage {

// One run of the study.
struct RunSpec {
  std::string protocol;    // lattice | perturbed | settled (docs/scene.md, "Initial-state protocols")
  std::string integrator;  // fixed | multirate | hybrid
  double phi = 0.0;
  unsigned replica = 0;    // 0-based
  std::uint64_t seed = 0;  // the protocol's perturbation seed: replica + 1 (lattice: none)
  double periods = 0.0;
  std::string id() const;  // e.g. "perturbed-multirate-phi5-r3": its folder under OUT/runs/
};

// A CSV file with a header row, as written by the study: columns by name.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::size_t column(const std::string& name) const;  // throws std::runtime_error if absent
  std::vector<double> numbers(const std::string& name) const;
};
Table read_table(const std::string& path);  // throws std::runtime_error naming the file

// The kinetics of every (protocol, integrator, phi) group of completed runs: writes
// kinetics.csv, replica_fits.csv, mean_series.csv and phi_fits.csv in out_dir and prints a
// line per group. Returns false (with a message on stderr) when a run's files cannot be read.
struct KineticsOptions {
  double fit_from_t_star = 0.02;
  std::size_t bootstrap_samples = 2000;
};
bool write_kinetics(const std::string& out_dir, const std::vector<RunSpec>& runs, const KineticsOptions& options);

}  // namespace dem::breakage
