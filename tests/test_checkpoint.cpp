// Checkpoints in-process: StateRecord through the HDF5 file and back, the writer's
// alternating slots and its reopening for a resumed run, and System + integrator state
// saved mid-run, restored into freshly built ones and continued: bit for bit the same as
// the uninterrupted run, for every integrator (the end-to-end version through `dem run` is
// tests/test_restart.cpp).
#include <doctest/doctest.h>
#include <hdf5.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "dem/integrators/integrator.hpp"
#include "dem/io/run_writer.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "integrator_kinds.hpp"

namespace fs = std::filesystem;
using namespace dem;

namespace {

std::string temp_file(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("dem_test_checkpoint_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / name;
  fs::remove(file);
  return file.string();
}

std::vector<SeriesColumn> two_columns() { return {{"t", "s", "time"}, {"x", "m", "a value"}}; }

RunMetadata metadata(std::uint64_t n_particles) {
  RunMetadata m;
  m.scene_toml = "description = \"test\"\n";
  m.version = "test";
  m.n_particles = n_particles;
  m.integrator = "fixed";
  return m;
}

template <class T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

bool same_bytes(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Field by field (BondEvent has padding).
bool same_events(std::span<const graph::BondEvent> a, std::span<const graph::BondEvent> b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (!same_bytes(a[k].time_s, b[k].time_s) || a[k].i != b[k].i || a[k].j != b[k].j || a[k].kind != b[k].kind ||
        !same_bytes(a[k].overlap_m, b[k].overlap_m) ||
        !same_bytes(a[k].normal_velocity_m_per_s, b[k].normal_velocity_m_per_s))
      return false;
  }
  return true;
}

hsize_t dataset_length(const std::string& path, const std::string& dataset) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(file >= 0);
  const hid_t ds = H5Dopen2(file, dataset.c_str(), H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t space = H5Dget_space(ds);
  hsize_t n = 0;
  H5Sget_simple_extent_dims(space, &n, nullptr);
  H5Sclose(space);
  H5Dclose(ds);
  H5Fclose(file);
  return n;
}

bool link_exists(const std::string& path, const std::string& name) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(file >= 0);
  const htri_t exists = H5Lexists(file, name.c_str(), H5P_DEFAULT);
  H5Fclose(file);
  return exists > 0;
}

// The paper's bed at 8 x 8 x 8 with the 33-particle agglomerate at its centre: a wall,
// gravity, cohesion, and 80 bond events in its first 4e-5 s.
Scene small_paper_scene(IntegratorKind kind) {
  const std::string source = std::getenv("DEM_SOURCE_DIR") ? std::getenv("DEM_SOURCE_DIR") : DEM_SOURCE_DIR;
  Scene s = load_scene_file(source + "/data/scenes/paper.toml",
                            {"particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4", "domain.y_length=8e-4",
                             "particles.agglomerate.centre_index=[4,4,4]"});
  s.integrator = kind;
  return s;
}

// The same with friction and rolling resistance on every contact (pairs and the wall): the
// particles rotate, and the contacts carry tangential and rolling spring histories.
Scene small_paper_scene_with_friction(IntegratorKind kind) {
  Scene s = small_paper_scene(kind);
  const double k_n = s.linear.stiffness_n_per_m;
  s.tangential = {"linear_coulomb", {{"friction", 0.3}, {"stiffness", 2.0 / 7.0 * k_n}, {"damping", 0.0}}};
  s.rolling = {"sds", {{"stiffness", k_n}, {"damping", 0.0}, {"friction", 0.01}}};
  return s;
}

}  // namespace

TEST_CASE("StateRecord: every value type round-trips bit for bit through the file") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string path = temp_file("record.h5");
  Checkpoint c;
  c.run.set("samples", std::uint64_t{0});  // /series length at the checkpoint
  c.run.set("count", std::uint64_t{12345678901234ull});
  c.run.set("huge", std::numeric_limits<std::uint64_t>::max());
  c.run.set("text", std::string("fixed"));
  c.system.set("time", 1.0 / 3.0, "s");
  c.system.set("negative_zero", -0.0);
  c.system.set("denormal", std::numeric_limits<double>::denorm_min());
  c.system.set("nan", std::numeric_limits<double>::quiet_NaN());
  c.system.set("doubles", std::vector<double>{0.1, -2.5e-300, std::numeric_limits<double>::infinity()}, "m", "d");
  c.system.set("empty", std::vector<double>{}, "m");
  c.system.set("u64", std::vector<std::uint64_t>{1, 2, std::numeric_limits<std::uint64_t>::max()});
  c.system.set("u32", std::vector<std::uint32_t>{7, 0xFFFFFFFFu});
  c.system.set("u8", std::vector<std::uint8_t>{0, 1, 255});
  c.system.set("vec3", std::vector<Vec3>{{1e-3, -2e-3, 3e-3}, {0.0, -0.0, 1.0 / 7.0}}, "m");
  c.integrator.set("kind", std::string("fixed"));
  {
    RunWriter w(path, metadata(2), two_columns());
    w.write_checkpoint(c);
    w.finish();
  }
  const RunFile f = read_run_file(path);
  REQUIRE(f.checkpoint.has_value());
  const Checkpoint& r = *f.checkpoint;
  CHECK(r.run.count("count") == 12345678901234ull);
  CHECK(r.run.count("huge") == std::numeric_limits<std::uint64_t>::max());
  CHECK(r.run.get<std::string>("text") == "fixed");
  for (const char* name : {"time", "negative_zero", "denormal", "nan"}) {
    CAPTURE(name);
    CHECK(same_bytes(r.system.real(name), c.system.real(name)));
  }
  CHECK(same_bytes(r.system.get<std::vector<double>>("doubles"), c.system.get<std::vector<double>>("doubles")));
  CHECK(r.system.get<std::vector<double>>("empty").empty());
  CHECK(same_bytes(r.system.get<std::vector<std::uint64_t>>("u64"), c.system.get<std::vector<std::uint64_t>>("u64")));
  CHECK(same_bytes(r.system.get<std::vector<std::uint32_t>>("u32"), c.system.get<std::vector<std::uint32_t>>("u32")));
  CHECK(same_bytes(r.system.get<std::vector<std::uint8_t>>("u8"), c.system.get<std::vector<std::uint8_t>>("u8")));
  CHECK(same_bytes(r.system.get<std::vector<Vec3>>("vec3"), c.system.get<std::vector<Vec3>>("vec3")));
  CHECK(r.integrator.get<std::string>("kind") == "fixed");
  CHECK(r.system.entries().size() == c.system.entries().size());
  CHECK_THROWS_AS(r.system.count("time"), std::runtime_error);  // wrong type
  CHECK_THROWS_AS(r.system.real("absent"), std::runtime_error);
}

TEST_CASE("RunWriter: checkpoints alternate between two slots; the latest is read; resuming cuts the file back") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string path = temp_file("resume.h5");
  auto checkpoint = [](double t, std::uint64_t samples, std::size_t bonds) {
    Checkpoint c;
    c.run.set("samples", samples);
    c.system.set("time", t, "s");
    c.system.set("bond_i", std::vector<std::uint32_t>(bonds, 3));  // the length changes between checkpoints
    return c;
  };
  const std::vector<Vec3> x(2), v(2);
  const std::vector<std::int32_t> type(2, 0);
  auto event = [](double t) {
    graph::BondEvent e;
    e.time_s = t;
    e.i = 0;
    e.j = 1;
    return e;
  };
  {
    RunWriter w(path, metadata(2), two_columns());
    for (int k = 0; k < 10; ++k) {
      const std::vector<graph::BondEvent> events = {event(k)};
      w.append_events(events);
      const std::vector<double> row = {double(k), 2.0 * k};
      w.append_sample(row);
      if (k % 3 == 0) w.write_snapshot(k, x, v, type);  // snapshots 0..3 at k = 0, 3, 6, 9
      if (k == 2) w.write_checkpoint(checkpoint(2.0, 3, 5));
      if (k == 5) w.write_checkpoint(checkpoint(5.0, 6, 2));
      if (k == 7) w.write_checkpoint(checkpoint(7.0, 8, 0));
    }
  }  // not finished: complete = 0, as after a kill
  const RunFile f = read_run_file(path);
  CHECK(f.complete == 0);
  CHECK(f.series_length == 10);
  REQUIRE(f.checkpoint.has_value());
  CHECK(f.checkpoint->system.real("time") == 7.0);  // the third checkpoint, in slot 0 again
  CHECK(f.checkpoint->system.get<std::vector<std::uint32_t>>("bond_i").empty());
  CHECK(link_exists(path, "/checkpoint/0"));
  CHECK(link_exists(path, "/checkpoint/1"));

  // Resume at the checkpoint of k = 7: 8 samples, 8 events, 3 snapshots (k = 0, 3, 6).
  {
    RunWriter w(path, two_columns(), ResumePoint{8, 8, 3, std::string("description = \"extended\"\n")});
    CHECK(w.sample_count() == 8);
    CHECK(w.event_count() == 8);
    const std::vector<double> row = {100.0, 200.0};
    w.append_sample(row);
    w.write_snapshot(100.0, x, v, type);
    w.write_checkpoint(checkpoint(100.0, 9, 1));
    w.finish();
  }
  CHECK(dataset_length(path, "/series/t") == 9);
  CHECK(dataset_length(path, "/series/x") == 9);
  CHECK(dataset_length(path, "/events/t") == 8);
  CHECK(link_exists(path, "/snapshots/000002"));
  CHECK(link_exists(path, "/snapshots/000003"));  // the new one, not the old k = 9
  CHECK_FALSE(link_exists(path, "/snapshots/000004"));
  const RunFile g = read_run_file(path);
  CHECK(g.complete == 1);
  CHECK(g.scene_toml == "description = \"extended\"\n");
  CHECK(g.checkpoint->system.real("time") == 100.0);
  CHECK(g.checkpoint->system.get<std::vector<std::uint32_t>>("bond_i").size() == 1);
  CHECK(g.events.empty());  // this checkpoint has no event count: no cohesion, no events kept
}

// A slot is rewritten in place. An entry that an older checkpoint in the slot had and this
// one lacks must not be read back with the older value (a component that writes an entry
// only in some states: reference_shift was one, docs/output.md).
TEST_CASE("RunWriter: a checkpoint slot rewritten with fewer entries keeps none of the older ones") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string path = temp_file("stale.h5");
  auto checkpoint = [](double t, bool shifted) {
    Checkpoint c;
    c.run.set("samples", std::uint64_t{0});
    c.system.set("time", t, "s");
    if (shifted) {
      c.system.set("shift", 1.5e-5, "m");
      c.system.set("shifted_count", std::uint64_t{7});
      c.system.set("offsets", std::vector<Vec3>(3, Vec3{1.0, 2.0, 3.0}), "m");
      c.integrator.set("note", std::string("from a shifted state"));
    }
    return c;
  };
  {
    RunWriter w(path, metadata(2), two_columns());
    w.write_checkpoint(checkpoint(1.0, true));   // slot 0
    w.write_checkpoint(checkpoint(2.0, true));   // slot 1
    w.write_checkpoint(checkpoint(3.0, false));  // slot 0 again, without the shift's entries
  }
  const RunFile f = read_run_file(path);
  REQUIRE(f.checkpoint.has_value());
  CHECK(f.checkpoint->system.real("time") == 3.0);
  CHECK_FALSE(f.checkpoint->system.has("shift"));
  CHECK_FALSE(f.checkpoint->system.has("shifted_count"));
  CHECK_FALSE(f.checkpoint->system.has("offsets"));
  CHECK_FALSE(f.checkpoint->integrator.has("note"));
  CHECK(f.checkpoint->system.entries().size() == 1);
  CHECK(f.checkpoint->integrator.entries().empty());
}

TEST_CASE("read_run_file refuses a missing file and a file that is not HDF5") {
  CHECK_THROWS_AS(read_run_file(temp_file("absent.h5")), std::runtime_error);
  const std::string text = temp_file("text.h5");
  { FILE* f = std::fopen(text.c_str(), "w"); std::fputs("not hdf5\n", f); std::fclose(f); }
  CHECK_THROWS_WITH_AS(read_run_file(text), doctest::Contains("not an HDF5 file"), std::runtime_error);
}

template <class K>
void check_restored_state_continues(const Scene& scene, const std::string& label);

TEST_CASE_TEMPLATE("System and integrator state restored mid-run continue bit for bit", K, DEM_INTEGRATOR_KINDS) {
  check_restored_state_continues<K>(small_paper_scene(K::kind), "");
}

TEST_CASE_TEMPLATE("... and so do they with friction and rolling resistance (rotation, contact histories)", K,
                   DEM_INTEGRATOR_KINDS) {
  check_restored_state_continues<K>(small_paper_scene_with_friction(K::kind), "friction_");
}

template <class K>
void check_restored_state_continues(const Scene& scene, const std::string& label) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  // Blocks of 1.25e-6 s as the run loop's samples; save after block 16 (t = 2e-5 s, in the
  // middle of the agglomerate's ruptures), continue to block 32.
  const double block = 1.25e-6;
  System a(scene);
  auto ia = make_integrator(scene, a);
  for (int k = 1; k <= 16; ++k) ia->advance_to(a, k * block, 1'000'000);
  Checkpoint c;
  c.run.set("samples", std::uint64_t{0});
  a.save_state(c.system);
  ia->save_state(c.integrator);
  const std::size_t events_at_save = a.bonds()->event_count();
  const std::vector<graph::BondEvent> log(a.bonds()->events().begin(), a.bonds()->events().end());

  // Through the file, as --resume does.
  const std::string path = temp_file("state_" + label + K::name + ".h5");
  {
    RunWriter w(path, metadata(a.particles().size()), two_columns());
    w.append_events(log);
    w.write_checkpoint(c);
  }
  const RunFile f = read_run_file(path);
  const Checkpoint& r = *f.checkpoint;
  CHECK(same_events(f.events, log));

  System b(scene);
  auto ib = make_integrator(scene, b);
  b.load_state(r.system, f.events);
  ib->load_state(r.integrator);

  // The restored state is the saved one, and so are the neighbour lists built from it.
  CHECK(same_bytes(b.particles().position, a.particles().position));
  CHECK(same_bytes(b.particles().velocity, a.particles().velocity));
  CHECK(same_bytes(b.particles().force, a.particles().force));
  CHECK(b.rotates() == a.rotates());
  CHECK(same_bytes(b.particles().angular_velocity, a.particles().angular_velocity));
  CHECK(same_bytes(b.particles().torque, a.particles().torque));
  CHECK(same_bytes(b.time(), a.time()));
  CHECK(same_bytes(b.wall_work(), a.wall_work()));
  CHECK(b.bonds()->bond_count() == a.bonds()->bond_count());
  CHECK(b.bonds()->largest_cluster_size() == a.bonds()->largest_cluster_size());
  REQUIRE(b.pair_terms().size() == a.pair_terms().size());
  for (std::size_t t = 0; t < a.pair_terms().size(); ++t) {
    const PairList& la = *a.pair_terms()[t]->pair_list();
    const PairList& lb = *b.pair_terms()[t]->pair_list();
    CHECK(la.row_particle == lb.row_particle);
    CHECK(la.row_begin == lb.row_begin);
    CHECK(la.neighbor == lb.neighbor);
  }
  CHECK(ib->next_step_size() == ia->next_step_size());

  for (int k = 17; k <= 32; ++k) {
    ia->advance_to(a, k * block, 1'000'000);
    ib->advance_to(b, k * block, 1'000'000);
  }
  CHECK(a.bonds()->event_count() > events_at_save);  // bonds broke after the checkpoint
  CHECK(same_bytes(b.particles().position, a.particles().position));
  CHECK(same_bytes(b.particles().velocity, a.particles().velocity));
  CHECK(same_bytes(b.particles().force, a.particles().force));
  CHECK(same_bytes(b.particles().angular_velocity, a.particles().angular_velocity));
  CHECK(same_bytes(b.wall_work(), a.wall_work()));
  CHECK(same_bytes(b.mechanical_energy(), a.mechanical_energy()));
  if (a.rotates()) {  // the friction acted: some particle spins
    double fastest_spin = 0.0;
    for (const Vec3& w : a.particles().angular_velocity) fastest_spin = std::max(fastest_spin, norm(w));
    CHECK(fastest_spin > 0.0);
    MESSAGE(label << std::string(K::name) << ": fastest spin " << fastest_spin << " rad/s");
  }
  const auto ea = a.bonds()->events(), eb = b.bonds()->events();
  CHECK(same_events(ea, eb));
  CHECK(ia->stats().macro_steps == ib->stats().macro_steps);
  CHECK(ia->report() == ib->report());
  MESSAGE(label << std::string(K::name) << ": " << ia->stats().macro_steps << " steps, " << ea.size() << " events (" << events_at_save
                  << " at the checkpoint)");
}

TEST_CASE("System::load_state refuses a checkpoint of another scene") {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const Scene scene = small_paper_scene(IntegratorKind::fixed);
  System a(scene);
  Checkpoint c;
  a.save_state(c.system);
  const std::vector<graph::BondEvent> log(a.bonds()->events().begin(), a.bonds()->events().end());
  Scene other = scene;
  other.particles.pop_back();
  System b(other);
  CHECK_THROWS_WITH_AS(b.load_state(c.system, log), doctest::Contains("particles"), std::runtime_error);
  System d(scene);
  CHECK_THROWS_WITH_AS(d.load_state(c.system, {}), doctest::Contains("events"), std::runtime_error);
  auto fixed = make_integrator(scene, d);
  StateRecord multirate;
  multirate.set("kind", std::string("multirate"));
  CHECK_THROWS_WITH_AS(fixed->load_state(multirate), doctest::Contains("kind"), std::runtime_error);
}
