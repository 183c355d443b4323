// The kinetics half of `dem study breakage` (breakage_study.hpp): the completed runs' series
// read back from OUT/runs/ID/series.csv, grouped by (protocol, integrator, phi), fitted over
// the replicas (dem/analysis/breakage_ensemble.hpp) by both cluster criteria, and ln k_d
// against phi per (protocol, integrator, criterion) over the pooled k_d > 0. Writes
// kinetics.csv, replica_fits.csv, mean_series.csv and phi_fits.csv (docs/breakage.md).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "breakage_study.hpp"
#include "dem/analysis/breakage_ensemble.hpp"

namespace dem::breakage {

namespace fs = std::filesystem;

std::size_t Table::column(const std::string& name) const {
  for (std::size_t k = 0; k < header.size(); ++k)
    if (header[k] == name) return k;
  throw std::runtime_error("no column " + name);
}

std::vector<double> Table::numbers(const std::string& name) const {
  const std::size_t c = column(name);
  std::vector<double> v;
  v.reserve(rows.size());
  for (const auto& row : rows) v.push_back(c < row.size() ? std::stod(row[c]) : NAN);
  return v;
}

// Comma-separated, a field in double quotes may hold commas (no escaped quotes inside).
Table read_table(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  auto split = [](const std::string& line) {
    std::vector<std::string> fields(1);
    bool quoted = false;
    for (char c : line) {
      if (c == '"') quoted = !quoted;
      else if (c == ',' && !quoted) fields.emplace_back();
      else fields.back() += c;
    }
    return fields;
  };
  Table t;
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(path + ": empty file");
  t.header = split(line);
  while (std::getline(in, line))
    if (!line.empty()) t.rows.push_back(split(line));
  return t;
}

namespace {

// Every digit: the files are checked against numpy recomputed from the run files.
std::string g(double x) { return std::isfinite(x) ? fmt::format("{:.17g}", x) : std::string("nan"); }

struct Group {
  std::string protocol, integrator;
  double phi = 0.0;
  std::vector<unsigned> replicas;
  std::vector<std::vector<double>> t_star, bonds, contacts;
  std::size_t n0 = 0;
};

}  // namespace

bool write_kinetics(const std::string& out_dir, const std::vector<RunSpec>& runs, const KineticsOptions& options) {
  const fs::path out(out_dir);
  std::map<std::tuple<std::string, std::string, double>, Group> groups;
  try {
    for (const RunSpec& r : runs) {
      const fs::path dir = out / "runs" / r.id();
      const Table s = read_table((dir / "series.csv").string());
      const Table info = read_table((dir / "run.csv").string());
      Group& grp = groups[{r.protocol, r.integrator, r.phi}];
      grp.protocol = r.protocol;
      grp.integrator = r.integrator;
      grp.phi = r.phi;
      grp.replicas.push_back(r.replica);
      grp.t_star.push_back(s.numbers("t_star"));
      grp.bonds.push_back(s.numbers("cluster_fraction_bonds"));
      grp.contacts.push_back(s.numbers("cluster_fraction_contacts"));
      for (const auto& row : info.rows)
        if (row.size() >= 2 && row[0] == "n0") grp.n0 = std::stoul(row[1]);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem study breakage: cannot read a run back: %s\n", e.what());
    return false;
  }

  std::ofstream kinetics(out / "kinetics.csv"), replica_fits(out / "replica_fits.csv"), mean(out / "mean_series.csv"),
      phi_fits(out / "phi_fits.csv");
  kinetics << "protocol,integrator,phi,criterion,replicas,valid_fits,pooled_k_d,pooled_low,pooled_high,"
              "pooled_r_squared,pooled_t_first,pooled_t_last,pooled_points,mean_k_d,mean_low,mean_high,"
              "median_r_squared,first_order_wins,comparisons,pooled_first_order_wins,pooled_aic_first_order,"
              "pooled_aic_step,pooled_step_t_star,final_mean,final_low,final_high,broken_replicas\n";
  replica_fits << "protocol,integrator,phi,replica,criterion,valid,constant,k_d,k_d_stderr,r_squared,t_star_first,"
                  "t_star_last,points,reached_broken,first_order_wins,aic_first_order,aic_step\n";
  mean << "protocol,integrator,phi,criterion,t_star,mean,low,high\n";
  phi_fits << "protocol,integrator,criterion,points,slope,slope_stderr,intercept,intercept_stderr,r_squared\n";

  // Pooled k_d per (protocol, integrator, criterion), for ln k_d against phi.
  std::map<std::tuple<std::string, std::string, std::string>, std::pair<std::vector<double>, std::vector<analysis::BreakageFit>>>
      by_phi;
  for (auto& [key, grp] : groups) {
    for (const char* criterion : {"bonds", "contacts"}) {
      analysis::EnsembleOptions eo;
      eo.fit.fit_from_t_star = options.fit_from_t_star;
      // Fully broken: the largest cluster holds one particle (1/N0, with round-off room).
      eo.fit.broken_fraction = (1.0 + 1e-9) / static_cast<double>(grp.n0);
      eo.bootstrap_samples = options.bootstrap_samples;
      const bool bonds = std::string(criterion) == "bonds";
      analysis::EnsembleFit f;
      try {
        f = analysis::fit_ensemble(grp.t_star, bonds ? grp.bonds : grp.contacts, eo);
      } catch (const std::invalid_argument& e) {
        std::fprintf(stderr, "dem study breakage: %s %s phi %g (%s): %s\n", grp.protocol.c_str(),
                     grp.integrator.c_str(), grp.phi, criterion, e.what());
        return false;
      }
      std::vector<double> r2;
      for (const auto& fit : f.per_replica)
        if (fit.valid && !fit.constant) r2.push_back(fit.r_squared);
      std::sort(r2.begin(), r2.end());
      const double median_r2 =
          r2.empty() ? NAN : (r2.size() % 2 ? r2[r2.size() / 2] : 0.5 * (r2[r2.size() / 2 - 1] + r2[r2.size() / 2]));
      const auto& pc = f.pooled_comparison;
      kinetics << fmt::format(
          "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", grp.protocol,
          grp.integrator, g(grp.phi), criterion, f.replicas, f.valid_fits, g(f.pooled_k_d.estimate), g(f.pooled_k_d.low),
          g(f.pooled_k_d.high), g(f.pooled.valid && !f.pooled.constant ? f.pooled.r_squared : NAN),
          g(f.pooled.valid ? f.pooled.t_star_first : NAN), g(f.pooled.valid ? f.pooled.t_star_last : NAN),
          f.pooled.points, g(f.mean_k_d.estimate), g(f.mean_k_d.low), g(f.mean_k_d.high), g(median_r2),
          f.first_order_wins, f.comparisons, pc.valid ? (pc.first_order_wins ? 1 : 0) : -1,
          g(pc.valid ? pc.aic_first_order : NAN), g(pc.valid ? pc.aic_step : NAN), g(pc.valid ? pc.step_t_star : NAN),
          g(f.final_mean.estimate), g(f.final_mean.low), g(f.final_mean.high), f.broken_replicas);
      for (std::size_t r = 0; r < f.per_replica.size(); ++r) {
        const auto& fit = f.per_replica[r];
        const auto& c = f.per_replica_comparison[r];
        replica_fits << fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", grp.protocol,
                                    grp.integrator, g(grp.phi), grp.replicas[r], criterion, fit.valid ? 1 : 0,
                                    fit.constant ? 1 : 0, g(fit.k_d), g(fit.k_d_stderr),
                                    g(fit.valid && !fit.constant ? fit.r_squared : NAN), g(fit.t_star_first),
                                    g(fit.t_star_last), fit.points, fit.reached_broken ? 1 : 0,
                                    c.valid ? (c.first_order_wins ? 1 : 0) : -1, g(c.valid ? c.aic_first_order : NAN),
                                    g(c.valid ? c.aic_step : NAN));
      }
      for (std::size_t i = 0; i < f.t_star.size(); ++i)
        mean << fmt::format("{},{},{},{},{},{},{},{}\n", grp.protocol, grp.integrator, g(grp.phi), criterion,
                            g(f.t_star[i]), g(f.mean[i]), g(f.band_low[i]), g(f.band_high[i]));
      auto& slot = by_phi[{grp.protocol, grp.integrator, criterion}];
      slot.first.push_back(grp.phi);
      slot.second.push_back(f.pooled);
      std::printf("  %s %s phi %g (%s): %zu replicas, pooled k_d %s [%s, %s] per period, first order wins %zu of %zu, "
                  "final N/N0 %.3f\n",
                  grp.protocol.c_str(), grp.integrator.c_str(), grp.phi, criterion, f.replicas,
                  g(f.pooled_k_d.estimate).c_str(), g(f.pooled_k_d.low).c_str(), g(f.pooled_k_d.high).c_str(),
                  f.first_order_wins, f.comparisons, f.final_mean.estimate);
    }
  }
  for (const auto& [key, slot] : by_phi) {
    try {
      const analysis::LineFit line = analysis::fit_rate_against_phi(slot.first, slot.second);
      phi_fits << fmt::format("{},{},{},{},{},{},{},{},{}\n", std::get<0>(key), std::get<1>(key), std::get<2>(key),
                              line.points, g(line.slope), g(line.slope_stderr), g(line.intercept),
                              g(line.intercept_stderr), g(line.r_squared));
    } catch (const std::invalid_argument&) {
      // Fewer than 2 values of phi with a positive pooled k_d: no line (the report says so).
    }
  }
  return true;
}

}  // namespace dem::breakage
