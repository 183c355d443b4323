// check_run_file (lib/dem/io/run_file_check.hpp) on files written by RunWriter in-process:
// what it counts, in this process and through the child's report, WriterOptions::checksums,
// and files that are not run files.
#include <doctest/doctest.h>
#include <hdf5.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "dem/io/run_file_check.hpp"
#include "dem/io/run_writer.hpp"

namespace {

using namespace dem;

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("dem_run_file_check_" + name)).string();
}

// A small run: 3 series, 5 samples, 2 events, one snapshot of 10 particles, one checkpoint.
// Datasets: 3 series + 6 events + 3 snapshot + 2 checkpoint arrays = 14, all with data.
void write_small_run(const std::string& path, const WriterOptions& options) {
  RunMetadata meta;
  meta.scene_toml = "[run]\nperiods = 1\n";
  meta.version = "test";
  meta.n_particles = 10;
  meta.integrator = "fixed";
  RunWriter w(path, meta, {{"t", "s", "time"}, {"a", "1", "a"}, {"b", "1", "b"}}, options);
  for (int k = 0; k < 5; ++k) {
    const std::array<double, 3> row = {1e-3 * k, 1.0 + k, 2.0 - k};
    w.append_sample(row);
  }
  const std::vector<graph::BondEvent> events = {{0.0, 1, 2, graph::BondEventKind::formed, 1e-9, 0.1},
                                                {1e-3, 1, 2, graph::BondEventKind::ruptured, -1e-9, 0.2}};
  w.append_events(events);
  std::vector<Vec3> x(10), v(10);
  for (std::size_t i = 0; i < 10; ++i) x[i] = {1.0 * i, 2.0 * i, 3.0 * i};
  const std::vector<std::int32_t> type(10, 0);
  w.write_snapshot(1e-3, x, v, type);
  Checkpoint c;
  c.run.set("samples", std::uint64_t{5}, "1");
  c.system.set("position", x, "m");
  c.system.set("id", std::vector<std::uint32_t>(10, 7), "1");
  w.write_checkpoint(c);
  w.finish();
}

TEST_CASE("check_run_file: every dataset and attribute counted, checksums on or off") {
  for (const bool checksums : {true, false}) {
    CAPTURE(checksums);
    const std::string path = temp_path(checksums ? "on.h5" : "off.h5");
    write_small_run(path, WriterOptions{.checksums = checksums});
    for (const RunFileCheck& r : {check_run_file(path), check_run_file_in_child(path)}) {
      REQUIRE_FALSE(r.problem.has_value());
      CHECK(r.contents.datasets == 14);
      CHECK(r.contents.with_data == 14);
      CHECK(r.contents.checksummed == (checksums ? 14u : 0u));
      CHECK(r.contents.complete == 1);
      CHECK(r.contents.attributes > 0);
    }
    std::filesystem::remove(path);
  }
}

TEST_CASE("check_run_file: not a run file") {
  const std::string missing = temp_path("missing.h5");
  std::filesystem::remove(missing);
  const RunFileCheck r = check_run_file_in_child(missing);
  REQUIRE(r.problem.has_value());
  CHECK(r.problem->kind == RunFileProblem::Kind::not_a_run_file);
  CHECK(r.problem->text() == "no such file");

  // An HDF5 file with the groups but without the root attributes.
  const std::string foreign = temp_path("foreign.h5");
  const hid_t f = H5Fcreate(foreign.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(f >= 0);
  for (const char* name : {"series", "events"}) H5Gclose(H5Gcreate2(f, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  H5Fclose(f);
  const RunFileCheck g = check_run_file_in_child(foreign);
  REQUIRE(g.problem.has_value());
  CHECK(g.problem->kind == RunFileProblem::Kind::not_a_run_file);
  CHECK(g.problem->text() == "not a dem run file (no root attribute 'scene')");
  std::filesystem::remove(foreign);
}

}  // namespace
