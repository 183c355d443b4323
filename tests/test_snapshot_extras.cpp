// Issue 9: the snapshot's per-particle extras through RunWriter and SnapshotFile, the XDMF
// text and the sidecar's file handling (the readers themselves are tested end to end by
// tests/pv_check_xdmf.py and tests/check_visualisation.py).
#include <doctest/doctest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "dem/io/run_writer.hpp"
#include "dem/io/snapshot_file.hpp"
#include "dem/io/xdmf.hpp"

namespace fs = std::filesystem;
using dem::SnapshotExtras;
using Pair = std::array<std::uint32_t, 2>;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("dem_test_snapshot_extras_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

dem::RunMetadata metadata(std::uint64_t n) {
  dem::RunMetadata m;
  m.scene_toml = "[domain]\nx_length = 1.0\n";
  m.version = "test";
  m.n_particles = n;
  m.n0 = 2;
  m.d_m = 1e-4;
  return m;
}

std::string text_of(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("write_snapshot with extras: SnapshotFile reads back every value, M = 0 included") {
  const fs::path path = scratch("extras.h5");
  const std::vector<dem::Vec3> x = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}}, v = {{0.1, 0.2, 0.3}, {0, 0, 0}, {-1, 2, -3}};
  const std::vector<std::int32_t> type = {0, 1, 1};
  const std::vector<double> diameter = {1e-4, 2e-4, 3e-4};
  const std::vector<double> energy = {1.5e-12, 0.0, std::numeric_limits<double>::quiet_NaN()};
  const std::vector<std::int32_t> bond_count = {0, 1, 1};
  const std::vector<Pair> bonds = {{1, 2}};
  const std::vector<std::int32_t> no_bonds = {0, 0, 0};
  {
    dem::RunWriter w(path.string(), metadata(3), {{"t", "s", "time"}});
    w.write_snapshot(0.5, x, v, type, SnapshotExtras{diameter, energy, bond_count, bonds});
    w.write_snapshot(0.75, x, v, type, SnapshotExtras{diameter, energy, no_bonds, {}});  // M = 0
    w.write_snapshot(1.0, x, v, type);  // the state alone (the layout before issue 9)
    w.finish();
  }
  dem::verify_run_file(path.string());  // bonds (M rows) is exempt from the common length N
  const dem::SnapshotFile file(path.string());
  const dem::SnapshotIndex index = file.index();
  REQUIRE(index.entries.size() == 3);
  CHECK(index.n_particles == 3);
  CHECK(index.entries[0].name == "000000");
  CHECK(index.entries[0].t_s == 0.5);
  CHECK(index.entries[0].full);
  CHECK(index.entries[0].bond_rows == 1);
  CHECK(index.entries[1].full);
  CHECK(index.entries[1].bond_rows == 0);
  CHECK_FALSE(index.entries[2].full);
  CHECK(file.index(2).entries.size() == 2);  // a resumed run's kept snapshots

  const dem::SnapshotData d = file.read(index.entries[0]);
  CHECK(d.t_s == 0.5);
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(d.position_m[k].x == x[k].x);
    CHECK(d.position_m[k].z == x[k].z);
    CHECK(d.velocity_m_per_s[k].y == v[k].y);
  }
  CHECK(d.type == type);
  CHECK(d.diameter_m == diameter);
  CHECK(d.kinetic_energy_j[0] == energy[0]);
  CHECK(std::isnan(d.kinetic_energy_j[2]));
  CHECK(d.bond_count == bond_count);
  CHECK(d.bonds == bonds);
  CHECK(file.read(index.entries[1]).bonds.empty());
  CHECK(file.read(index.entries[2]).diameter_m.empty());
}

TEST_CASE("write_snapshot refuses extras of the wrong length and bonds naming no particle") {
  const fs::path path = scratch("refused.h5");
  dem::RunWriter w(path.string(), metadata(2), {{"t", "s", "time"}});
  const std::vector<dem::Vec3> x(2);
  const std::vector<std::int32_t> type(2, 0), two(2, 0);
  const std::vector<double> d2(2, 1e-4), d1(1, 1e-4);
  CHECK_THROWS_AS(w.write_snapshot(0, x, x, type, SnapshotExtras{d1, d2, two, {}}), std::invalid_argument);
  const std::vector<Pair> outside = {{0, 2}};
  CHECK_THROWS_AS(w.write_snapshot(0, x, x, type, SnapshotExtras{d2, d2, two, outside}), std::invalid_argument);
  w.write_snapshot(0, x, x, type, SnapshotExtras{d2, d2, two, {}});
  w.finish();
  CHECK(dem::SnapshotFile(path.string()).index().entries.size() == 1);  // the refused ones wrote nothing
}

TEST_CASE("SnapshotFile names the file and the problem") {
  auto message = [](const std::string& path) -> std::string {
    try {
      dem::SnapshotFile f(path);
    } catch (const dem::SnapshotFileError& e) {
      return e.what();
    }
    return "";
  };
  const fs::path missing = scratch("missing.h5");
  CHECK(message(missing.string()) == missing.string() + ": no such file");
  const fs::path text = scratch("text.h5");
  std::ofstream(text) << "not HDF5\n";
  CHECK(message(text.string()) == text.string() + ": not an HDF5 file (not a dem run file)");
}

TEST_CASE("xdmf_text: one step per snapshot, datasets named relative, the empty bond grid without a DataItem") {
  dem::SnapshotIndex index;
  index.n_particles = 4;
  index.entries = {{"000000", 0.0, true, 3}, {"000001", 0.125, true, 0}, {"000002", 0.25, false, 0}};
  const std::string text = dem::xdmf_text("run & co.h5", index);
  CHECK(count(text, "<Time ") == 3);
  CHECK(text.find("<Time Value=\"0.125\"/>") != std::string::npos);
  CHECK(count(text, "run &amp; co.h5:/snapshots/000000/position") == 2);  // particles and bonds
  CHECK(text.find("run &amp; co.h5:/snapshots/000000/bonds") != std::string::npos);
  CHECK(text.find("NumberOfElements=\"3\" NodesPerElement=\"2\"") != std::string::npos);
  CHECK(text.find("<Topology TopologyType=\"Polyline\" NumberOfElements=\"0\" NodesPerElement=\"2\"/>") !=
        std::string::npos);
  CHECK(text.find("/snapshots/000001/bonds") == std::string::npos);
  CHECK(count(text, "<Grid Name=\"bonds\"") == 2);  // none for the snapshot that is not full
  CHECK(text.find("/snapshots/000002/diameter") == std::string::npos);
  CHECK(count(text, "Name=\"bond_count\"") == 4);  // on both grids of the two full steps
  CHECK(dem::xdmf_path_for("/a/b/run.h5") == "/a/b/run.xdmf");
  CHECK(dem::xdmf_path_for("run") == "run.xdmf");
}

TEST_CASE("XdmfSidecar: a new run removes a stale sidecar; no snapshots, no sidecar; no temporary left") {
  const fs::path h5 = scratch("side.h5");
  const fs::path xdmf = scratch("side.xdmf");
  std::ofstream(xdmf) << "stale\n";
  dem::XdmfSidecar sidecar(h5.string(), 4);
  CHECK_FALSE(fs::exists(xdmf));
  sidecar.add({"000000", 0.0, true, 1});
  CHECK(count(text_of(xdmf), "<Time ") == 1);
  CHECK(text_of(xdmf).find(">side.h5:/snapshots/000000/position<") != std::string::npos);
  sidecar.add({"000001", 1.0, true, 0});
  CHECK(count(text_of(xdmf), "<Time ") == 2);
  CHECK_FALSE(fs::exists(xdmf.string() + ".tmp"));
  dem::XdmfSidecar resumed(h5.string(), dem::SnapshotIndex{4, {}});  // resumed before any snapshot
  resumed.write();
  CHECK_FALSE(fs::exists(xdmf));
  CHECK_THROWS_AS(dem::write_file_atomically("/nonexistent_dem_dir/x.xdmf", "x"), std::runtime_error);
}
