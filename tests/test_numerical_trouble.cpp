// Numerical trouble through the `dem` program (docs/physics.md, "Numerical trouble"): the
// scenes of tests/data/trouble/ must stop with exit status 1 and a message naming the
// particles and the time, and leave a readable HDF5 file marked incomplete (complete = 0,
// every /series dataset of the same length >= 1), read back here through the HDF5 C API.
#include <doctest/doctest.h>

#include "run_dem.hpp"
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using dem::test::run_dem;
using dem::test::shell_quote;

fs::path scene_file(const std::string& name) { return fs::path(dem::test::environment("DEM_SOURCE_DIR")) / "tests" / "data" / "trouble" / name; }

fs::path scratch_file(const std::string& name) {
  const fs::path file = dem::test::scratch_directory("trouble") / name;
  fs::remove(file);
  return file;
}

// The number after "at t = " in the engine's message (NaN if there is none).
double reported_time(const std::string& output) {
  const std::string tag = "at t = ";
  const auto at = output.find(tag);
  if (at == std::string::npos) return NAN;
  return std::strtod(output.c_str() + at + tag.size(), nullptr);
}

// What the file holds: the root attribute `complete`, the length of every /series dataset
// and /series/t.
struct FileSummary {
  bool opened = false;
  int complete = -1;
  std::vector<std::string> series_names;
  std::vector<hsize_t> series_lengths;
  std::vector<double> t;
};

FileSummary read_file(const fs::path& path) {
  FileSummary s;
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) return s;
  s.opened = true;
  const hid_t attr = H5Aopen_by_name(file, "/", "complete", H5P_DEFAULT, H5P_DEFAULT);
  if (attr >= 0) {
    if (H5Aread(attr, H5T_NATIVE_INT, &s.complete) < 0) s.complete = -1;
    H5Aclose(attr);
  }
  const hid_t series = H5Gopen2(file, "/series", H5P_DEFAULT);
  if (series >= 0) {
    H5G_info_t info{};
    if (H5Gget_info(series, &info) >= 0) {
      for (hsize_t i = 0; i < info.nlinks; ++i) {
        const ssize_t size = H5Lget_name_by_idx(series, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
        if (size <= 0) continue;
        std::string name(static_cast<std::size_t>(size), '\0');
        H5Lget_name_by_idx(series, ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size() + 1, H5P_DEFAULT);
        s.series_names.push_back(name);
      }
    }
    for (const std::string& name : s.series_names) {
      const hid_t ds = H5Dopen2(series, name.c_str(), H5P_DEFAULT);
      hsize_t n = 0;
      if (ds >= 0) {
        const hid_t space = H5Dget_space(ds);
        if (H5Sget_simple_extent_ndims(space) == 1) H5Sget_simple_extent_dims(space, &n, nullptr);
        H5Sclose(space);
        if (name == "t" && n > 0) {
          s.t.resize(n);
          if (H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.t.data()) < 0) s.t.clear();
        }
        H5Dclose(ds);
      }
      s.series_lengths.push_back(n);
    }
    H5Gclose(series);
  }
  H5Fclose(file);
  return s;
}

// The checks every trouble scene shares; returns the time the message names.
double check_stopped_with_incomplete_file(const std::string& scene, const fs::path& out,
                                          const std::vector<std::string>& must_mention) {
  const auto r = run_dem("run " + shell_quote(scene_file(scene).string()) + " --quiet --out " + shell_quote(out.string()));
  CAPTURE(r.output);
  CHECK(r.status == 1);
  CHECK(r.output.find("numerical trouble") != std::string::npos);
  for (const std::string& text : must_mention) CHECK_MESSAGE(r.output.find(text) != std::string::npos, text);
  const double t = reported_time(r.output);
  CHECK(std::isfinite(t));
  const FileSummary file = read_file(out);
  REQUIRE(file.opened);
  CHECK(file.complete == 0);
  REQUIRE(file.series_lengths.size() >= 10);  // the ten columns of docs/output.md
  for (std::size_t c = 0; c < file.series_lengths.size(); ++c) {
    CAPTURE(file.series_names[c]);
    CHECK(file.series_lengths[c] == file.series_lengths.front());
  }
  CHECK(file.series_lengths.front() >= 1);
  // The file holds the run up to the last sample before the trouble.
  REQUIRE_FALSE(file.t.empty());
  CHECK(file.t.front() == 0.0);
  CHECK(file.t.back() <= t);
  return t;
}

}  // namespace

TEST_CASE("an overlap beyond the bound stops the run: two particles colliding at 100 m/s") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const double t = check_stopped_with_incomplete_file("overlap_beyond_bound.toml", scratch_file("overlap.h5"),
                                                      {"particles 0 and 1", "overlap"});
  // When: the damped linear contact delta(t) = (v/omega_d) e^(-beta t) sin(omega_d t),
  // entered at v = 100 m/s 2e-10 s after the start (gap 2e-8 m), reaches 0.1 d at t_cross
  // (bisection below); the engine checks at every force evaluation, i.e. at step ends, so
  // it reports the first step end after t_cross: t_cross <= t < t_cross + dt.
  const double m = 1500.0 * std::numbers::pi * 1e-12 / 6.0, m_star = 0.5 * m, k = 1540.9512;
  const double log_e = std::log(0.9);
  const double gamma = 2.0 * std::sqrt(m_star * k) * (-log_e) / std::sqrt(std::numbers::pi * std::numbers::pi + log_e * log_e);
  const double beta = gamma / (2.0 * m_star), omega_d = std::sqrt(k / m_star - beta * beta);
  const double dt = std::numbers::pi / omega_d / 50.0;  // the default step t_c/50
  const auto overlap = [&](double s) { return 100.0 / omega_d * std::exp(-beta * s) * std::sin(omega_d * s); };
  double lo = 0.0, hi = 0.5 * std::numbers::pi / omega_d;  // the overlap rises until about here
  for (int i = 0; i < 100; ++i) (overlap(0.5 * (lo + hi)) < 1e-5 ? lo : hi) = 0.5 * (lo + hi);
  const double t_cross = 2e-10 + lo;
  MESSAGE("reported t = " << t << " s; 0.1 d is crossed at " << t_cross << " s, dt = " << dt << " s");
  CHECK(t >= t_cross);
  CHECK(t < t_cross + dt);
}

TEST_CASE("a non-finite state stops the run: a position that overflows in free flight") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const double t = check_stopped_with_incomplete_file("position_overflow.toml", scratch_file("overflow.h5"),
                                                      {"particle 0", "non-finite", "inf"});
  // The position overflows in the first step (dt = 20 s). The engine finds it at the
  // neighbour rebuild inside that step, before the time advances, so it names the step's
  // start: 0 <= t < dt.
  CHECK(t >= 0.0);
  CHECK(t < 20.0);
}

// A particle at 1e308 m/s next to one at rest (the paper's step). Its speed squared
// overflows, so its kinetic energy and its speed are inf, but no position or velocity
// component is. What the engine does today (reported to the lead, not changed here):
//  - along x: the run finishes with exit status 0 and complete = 1. The speed bound is 100
//    times the scene's reference speed, which includes the initial speeds: 100 x inf = inf,
//    and inf <= inf passes System::check_speeds. Each step moves the particle by 3.2e300 m
//    and the rebuild wraps that into the box, a meaningless finite position; /series holds
//    kinetic_energy = inf.
//  - along z: exit status 1, but through the generic handler, "run failed at t = 0 s:
//    cannot create std::vector larger than max_size()", naming no particle: the neighbour
//    grid sizes its z slab from z_max - z_min = 3.2e300 m, static_cast<int> of about 3e304
//    cells (undefined behaviour) in NeighborSearch::build.
// Both now stop as numerical trouble naming particle 0: the particle crosses more than half
// the neighbour skin in one step, which the rebuild check reports (a contact may have been
// missed), and the z grid is capped so that a far particle cannot make it huge.
TEST_CASE("a particle too fast for the neighbour skin stops the run: 1e308 m/s along x and along z") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  for (const std::string axis : {"x", "z"}) {
    CAPTURE(axis);
    const double t = check_stopped_with_incomplete_file("fast_particle_" + axis + ".toml",
                                                        scratch_file("fast_" + axis + ".h5"), {"particle 0"});
    CHECK(t >= 0.0);
    CHECK(t < 1e-5);
  }
}

// The step floor of the adaptive integrators: a JKR collision whose sub-step would have to
// fall below integrator.min_dt = 1e-8 s to meet tolerance 1e-12 (it needs about 1e-9 s).
TEST_CASE("the step floor stops the run with the pair and the time") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const double t = check_stopped_with_incomplete_file("step_floor.toml", scratch_file("step_floor.h5"),
                                                      {"step floor reached", "particles 0 and 1"});
  // The pair touches after 1e-9 m / 1e-3 m/s = 1e-6 s and the floor is hit while bonded.
  CHECK(t >= 1e-6);
  CHECK(t < 1e-4);
}
