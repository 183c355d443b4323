// Issue 9: the snapshot's per-particle extras through RunWriter and SnapshotFile, the XDMF
// text and the sidecar's file handling; issue 10: a rotating run's angular velocities in the
// snapshots, the sidecar and `dem export`, and its rotational energy in /series (the readers themselves are tested end to end by
// tests/pv_check_xdmf.py and tests/check_visualisation.py).
#include <doctest/doctest.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "dem/integrators/integrator.hpp"
#include "dem/io/run_writer.hpp"
#include "dem/io/snapshot_file.hpp"
#include "dem/io/system_snapshot.hpp"
#include "dem/io/writer_process.hpp"
#include "dem/io/xdmf.hpp"
#include "dem/observables.hpp"
#include "dem/scene/scene_loader.hpp"
#include "run_dem.hpp"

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

// --- rotation: angular_velocity in the snapshots, rotational_kinetic_energy in /series ---

namespace {

// data/scenes/jkr_head_on.toml with friction and rolling resistance added in code (the
// [contact.tangential] and [contact.rolling] keys of the scene file are not read yet), and a
// sideways velocity of +-5 mm/s on every particle, so that each colliding pair slips and
// spins (k_n = 1540 N/m: k_t = 2/7 k_n = 440 N/m, k_r = k_n). The file's scene attribute is
// the file's own resolved text: what `dem export` needs of it (domain, material names) is
// the same.
dem::Scene rotating_scene() {
  dem::Scene s = dem::load_scene_file(std::string(DEM_SOURCE_DIR) + "/data/scenes/jkr_head_on.toml");
  s.tangential = {"linear_coulomb", {{"friction", 0.3}, {"stiffness", 440.0}, {"damping", 0.0}}};
  s.rolling = {"sds", {{"stiffness", 1540.0}, {"damping", 0.0}, {"friction", 0.01}}};
  for (std::size_t k = 0; k < s.particles.size(); ++k) s.particles[k].velocity_m_per_s.y = k % 2 == 0 ? 5e-3 : -5e-3;
  return s;
}

// The system after 4e-5 s (about 1260 steps of 3.17e-8 s): both pairs have touched (the 1e-9
// m gaps close in 2e-6 s) and slipped.
std::unique_ptr<dem::System> advanced(const dem::Scene& scene) {
  auto system = std::make_unique<dem::System>(scene);
  dem::make_integrator(scene, *system)->advance_to(*system, 4e-5, 1'000'000);
  return system;
}

template <class T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

std::string string_attribute(hid_t object, const char* name) {
  const hid_t attr = H5Aopen(object, name, H5P_DEFAULT);
  REQUIRE(attr >= 0);
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, H5T_VARIABLE);
  H5Tset_cset(type, H5T_CSET_UTF8);
  char* text = nullptr;
  REQUIRE(H5Aread(attr, type, &text) >= 0);
  std::string value = text != nullptr ? text : "";
  H5free_memory(text);
  H5Tclose(type);
  H5Aclose(attr);
  return value;
}

struct DatasetLayout {
  bool chunked = false;
  bool fletcher32 = false;
  std::vector<hsize_t> chunk;
};

DatasetLayout layout_of(hid_t file, const std::string& name) {
  const hid_t ds = H5Dopen2(file, name.c_str(), H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t dcpl = H5Dget_create_plist(ds);
  DatasetLayout l;
  l.chunked = H5Pget_layout(dcpl) == H5D_CHUNKED;
  if (l.chunked) {
    l.chunk.resize(2);
    const int rank = H5Pget_chunk(dcpl, 2, l.chunk.data());
    l.chunk.resize(static_cast<std::size_t>(std::max(rank, 0)));
  }
  for (int k = 0; k < H5Pget_nfilters(dcpl); ++k) {
    unsigned flags = 0;
    std::size_t n_values = 0;
    if (H5Pget_filter2(dcpl, static_cast<unsigned>(k), &flags, &n_values, nullptr, 0, nullptr, nullptr) ==
        H5Z_FILTER_FLETCHER32)
      l.fletcher32 = true;
  }
  H5Pclose(dcpl);
  H5Dclose(ds);
  return l;
}

// The data rows of a `dem export` text file: the lines with `fields` numbers or words.
std::vector<std::vector<std::string>> rows_with(const std::string& text, std::size_t fields) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    std::istringstream words(line);
    std::vector<std::string> row;
    for (std::string w; words >> w;) row.push_back(w);
    if (row.size() == fields) rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace

TEST_CASE("a rotating run: angular_velocity in the snapshot (id order, exact), the sidecar, the export; "
          "rotational_kinetic_energy in /series") {
  const dem::Scene scene = rotating_scene();
  const auto system = advanced(scene);
  REQUIRE(system->rotates());
  const dem::ParticleArrays& p = system->particles();
  const std::size_t n = p.size();

  // snapshot_of: the engine's rows put in id order, bit for bit.
  const dem::SnapshotData snap = dem::snapshot_of(*system);
  REQUIRE(snap.angular_velocity_rad_per_s.size() == n);
  double largest_spin = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    CHECK(std::memcmp(&snap.angular_velocity_rad_per_s[p.id[i]], &p.angular_velocity[i], sizeof(dem::Vec3)) == 0);
    largest_spin = std::max(largest_spin, norm(p.angular_velocity[i]));
  }
  MESSAGE("largest spin " << largest_spin << " rad/s after 4e-5 s");
  // The pairs slipped at 2 x 5 mm/s over the lever R = 5e-5 m: spins of order 100 rad/s.
  CHECK(largest_spin > 1.0);

  // /series: the column exists for a rotating system only, last, and holds sum I w^2 / 2,
  // here with I = (2/5) m R^2 from the material (not the engine's stored 1/I): the two
  // differ by the rounding of 1/I and the division, a few ulp, so 1e-13 relative.
  const dem::Sample sample = dem::measure(*system);
  REQUIRE(sample.rotational_kinetic_energy_j.has_value());
  const dem::Material& grain = scene.materials[0];
  double expected = 0.0;
  for (std::size_t i = 0; i < n; ++i)
    expected += 0.5 * 0.4 * grain.mass_kg() * p.radius[i] * p.radius[i] * norm_squared(p.angular_velocity[i]);
  CHECK(*sample.rotational_kinetic_energy_j == doctest::Approx(expected).epsilon(1e-13));
  CHECK(expected > 0.0);
  const std::vector<dem::SeriesColumn> columns = dem::sample_columns(true);
  REQUIRE(columns.size() == dem::sample_columns(false).size() + 1);
  CHECK(columns.back().name == "rotational_kinetic_energy");
  CHECK(columns.back().units == "J");
  const std::vector<double> values = dem::sample_values(sample);
  REQUIRE(values.size() == columns.size());
  CHECK(values.back() == *sample.rotational_kinetic_energy_j);

  // Through the writer process (the pipe, the writer, the sidecar), as `dem run` writes it.
  // DEM_ROTATING_RUN names where to leave the file for the Python checks (tests/CMakeLists.txt).
  const char* keep = std::getenv("DEM_ROTATING_RUN");
  const fs::path path = keep != nullptr ? fs::path(keep) : scratch("rotating.h5");
  if (keep != nullptr) fs::create_directories(path.parent_path());
  {
    dem::RunMetadata meta = metadata(n);
    meta.scene_toml = scene.resolved_toml;
    dem::WriterProcess writer;
    writer.create(path.string(), meta, columns);
    writer.append_sample(values);
    writer.write_snapshot(snap.t_s, snap.position_m, snap.velocity_m_per_s, snap.type, dem::extras_of(snap));
    writer.finish();
  }
  dem::verify_run_file(path.string());
  {
    const dem::SnapshotFile file(path.string());
    const dem::SnapshotIndex index = file.index();
    REQUIRE(index.entries.size() == 1);
    CHECK(index.entries[0].angular_velocity);
    const dem::SnapshotData back = file.read(index.entries[0]);
    CHECK(same_bytes(back.angular_velocity_rad_per_s, snap.angular_velocity_rad_per_s));
    CHECK(same_bytes(back.velocity_m_per_s, snap.velocity_m_per_s));
  }
  {
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    REQUIRE(file >= 0);
    const hid_t ds = H5Dopen2(file, "/snapshots/000000/angular_velocity", H5P_DEFAULT);
    REQUIRE(ds >= 0);
    CHECK(string_attribute(ds, "units") == "rad/s");
    CHECK(string_attribute(ds, "description") == "particle angular velocities (x, y, z) in id order");
    H5Dclose(ds);
    const DatasetLayout omega = layout_of(file, "/snapshots/000000/angular_velocity");
    const DatasetLayout velocity = layout_of(file, "/snapshots/000000/velocity");
    CHECK(omega.chunked);
    CHECK(omega.fletcher32);
    CHECK(omega.chunk == velocity.chunk);  // the same chunking as the other N x 3 datasets
    const hid_t series = H5Dopen2(file, "/series/rotational_kinetic_energy", H5P_DEFAULT);
    REQUIRE(series >= 0);
    CHECK(string_attribute(series, "units") == "J");
    double stored = 0.0;
    REQUIRE(H5Dread(series, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &stored) >= 0);
    CHECK(stored == *sample.rotational_kinetic_energy_j);
    H5Dclose(series);
    H5Fclose(file);
  }
  const std::string sidecar = text_of(dem::xdmf_path_for(path.string()));
  CHECK(count(sidecar, "<Attribute Name=\"angular_velocity\" AttributeType=\"Vector\"") == 2);  // particles, bonds
  CHECK(count(sidecar, "/snapshots/000000/angular_velocity</DataItem>") == 2);

  // dem export: the extxyz column angular_velocity:R:3 and LAMMPS' omegax omegay omegaz,
  // the last three values of each particle row, read back exactly (shortest round trip).
  const fs::path xyz = scratch("rotating.xyz"), dump = scratch("rotating.lammpstrj");
  const dem::test::DemResult e1 =
      dem::test::run_dem("export " + path.string() + " --format extxyz --out " + xyz.string());
  REQUIRE_MESSAGE(e1.status == 0, e1.output);
  const std::string xyz_text = text_of(xyz);
  CHECK(xyz_text.find(":bond_count:I:1:angular_velocity:R:3:type:I:1") != std::string::npos);
  // species, pos 3, velocity 3, diameter, radius, kinetic_energy, bond_count, omega 3, type, material, id
  const auto xyz_rows = rows_with(xyz_text, 17);
  REQUIRE(xyz_rows.size() == n);
  const dem::test::DemResult e2 =
      dem::test::run_dem("export " + path.string() + " --format lammps-dump --out " + dump.string());
  REQUIRE_MESSAGE(e2.status == 0, e2.output);
  const std::string dump_text = text_of(dump);
  CHECK(dump_text.find("ITEM: ATOMS id type x y z vx vy vz radius diameter kinetic_energy bond_count "
                       "omegax omegay omegaz\n") != std::string::npos);
  const auto dump_rows = rows_with(dump_text, 15);
  REQUIRE(dump_rows.size() == n);
  for (std::size_t k = 0; k < n; ++k) {
    const dem::Vec3& w = snap.angular_velocity_rad_per_s[k];
    CHECK(std::stod(xyz_rows[k][11]) == w.x);
    CHECK(std::stod(xyz_rows[k][12]) == w.y);
    CHECK(std::stod(xyz_rows[k][13]) == w.z);
    CHECK(std::stoull(xyz_rows[k][16]) == k);
    CHECK(std::stoull(dump_rows[k][0]) == k + 1);
    CHECK(std::stod(dump_rows[k][12]) == w.x);
    CHECK(std::stod(dump_rows[k][13]) == w.y);
    CHECK(std::stod(dump_rows[k][14]) == w.z);
  }
}

TEST_CASE("a frictionless run: no angular_velocity anywhere, /series columns as before rotation existed") {
  dem::Scene scene = rotating_scene();
  scene.tangential = {};
  scene.rolling = {};
  const auto system = advanced(scene);
  REQUIRE_FALSE(system->rotates());
  const dem::SnapshotData snap = dem::snapshot_of(*system);
  CHECK(snap.angular_velocity_rad_per_s.empty());
  const dem::Sample sample = dem::measure(*system);
  CHECK_FALSE(sample.rotational_kinetic_energy_j.has_value());
  // The 14 columns of files written before rotation existed, in their order.
  const std::vector<std::string> before = {"t",
                                           "t_star",
                                           "com_z_over_d",
                                           "wall_z",
                                           "cluster_fraction_bonds",
                                           "cluster_fraction_contacts",
                                           "ke_agglomerate_over_surface",
                                           "bond_count",
                                           "kinetic_energy",
                                           "granular_temperature",
                                           "contacts",
                                           "mechanical_energy",
                                           "wall_work",
                                           "dissipated_energy"};
  std::vector<std::string> names;
  for (const dem::SeriesColumn& c : dem::sample_columns(false)) names.push_back(c.name);
  CHECK(names == before);
  CHECK(dem::sample_values(sample).size() == before.size());

  const fs::path path = scratch("smooth.h5");
  {
    dem::RunMetadata meta = metadata(snap.position_m.size());
    meta.scene_toml = scene.resolved_toml;
    dem::WriterProcess writer;
    writer.create(path.string(), meta, dem::sample_columns(false));
    writer.append_sample(dem::sample_values(sample));
    writer.write_snapshot(snap.t_s, snap.position_m, snap.velocity_m_per_s, snap.type, dem::extras_of(snap));
    writer.finish();
  }
  const dem::SnapshotFile file(path.string());
  const dem::SnapshotIndex index = file.index();
  REQUIRE(index.entries.size() == 1);
  CHECK_FALSE(index.entries[0].angular_velocity);
  CHECK(file.read(index.entries[0]).angular_velocity_rad_per_s.empty());
  const hid_t h5 = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(h5 >= 0);
  CHECK(H5Lexists(h5, "/snapshots/000000/angular_velocity", H5P_DEFAULT) == 0);
  CHECK(H5Lexists(h5, "/series/rotational_kinetic_energy", H5P_DEFAULT) == 0);
  H5Fclose(h5);
  CHECK(text_of(dem::xdmf_path_for(path.string())).find("angular_velocity") == std::string::npos);
}
