// RunWriter: everything is checked by reading the file back through the HDF5 C API.
// The main test leaves its file at $TMPDIR/dem_test_run_writer.h5 (TMPDIR defaults to
// /tmp) so that tools/summarize_run.py and h5dump can be tried on it.
#include <doctest/doctest.h>
#include <hdf5.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "dem/io/run_writer.hpp"

namespace {

using dem::RunMetadata;
using dem::RunWriter;
using dem::SeriesColumn;
using dem::Vec3;
using dem::graph::BondEvent;
using dem::graph::BondEventKind;

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / name).string();
}

// Read-only view of a file through the C API.
class Reader {
 public:
  explicit Reader(const std::string& path)
      : id_(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT)) {
    REQUIRE_MESSAGE(id_ >= 0, "cannot open " << path);
  }
  ~Reader() {
    if (id_ >= 0) H5Fclose(id_);
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  bool exists(const std::string& path) const {
    // Checks every component so that a missing parent is "false", not an error.
    std::string partial;
    std::size_t start = 1;
    while (start <= path.size()) {
      const std::size_t end = std::min(path.find('/', start), path.size());
      partial += '/';  // (not "/" + substr: GCC 12 -Wrestrict false positive at -O3)
      partial.append(path, start, end - start);
      if (H5Lexists(id_, partial.c_str(), H5P_DEFAULT) <= 0) return false;
      start = end + 1;
    }
    return true;
  }

  std::vector<hsize_t> dims(const std::string& path) const {
    const hid_t ds = H5Dopen2(id_, path.c_str(), H5P_DEFAULT);
    REQUIRE_MESSAGE(ds >= 0, "no dataset " << path);
    const hid_t space = H5Dget_space(ds);
    const int rank = H5Sget_simple_extent_ndims(space);
    std::vector<hsize_t> d(static_cast<std::size_t>(rank));
    H5Sget_simple_extent_dims(space, d.data(), nullptr);
    H5Sclose(space);
    H5Dclose(ds);
    return d;
  }

  template <class T>
  std::vector<T> read(const std::string& path, hid_t mem_type) const {
    std::size_t n = 1;
    for (const hsize_t d : dims(path)) n *= d;
    std::vector<T> out(n);
    const hid_t ds = H5Dopen2(id_, path.c_str(), H5P_DEFAULT);
    REQUIRE(ds >= 0);
    if (n > 0) REQUIRE(H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) >= 0);
    H5Dclose(ds);
    return out;
  }
  std::vector<double> doubles(const std::string& path) const {
    return read<double>(path, H5T_NATIVE_DOUBLE);
  }

  // Attribute `name` of the object at `object` ("/" for the root).
  template <class T>
  T attribute(const std::string& object, const std::string& name, hid_t mem_type) const {
    const hid_t attr = H5Aopen_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE_MESSAGE(attr >= 0, "no attribute " << object << "@" << name);
    T value{};
    REQUIRE(H5Aread(attr, mem_type, &value) >= 0);
    H5Aclose(attr);
    return value;
  }
  double attr_double(const std::string& object, const std::string& name) const {
    return attribute<double>(object, name, H5T_NATIVE_DOUBLE);
  }
  std::uint64_t attr_u64(const std::string& object, const std::string& name) const {
    return attribute<std::uint64_t>(object, name, H5T_NATIVE_UINT64);
  }
  int attr_int(const std::string& object, const std::string& name) const {
    return attribute<int>(object, name, H5T_NATIVE_INT);
  }
  int complete() const { return attr_int("/", "complete"); }

  // A string attribute, checked to be a variable-length UTF-8 string.
  std::string attr_string(const std::string& object, const std::string& name) const {
    const hid_t attr = H5Aopen_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE_MESSAGE(attr >= 0, "no attribute " << object << "@" << name);
    const hid_t file_type = H5Aget_type(attr);
    CHECK(H5Tget_class(file_type) == H5T_STRING);
    CHECK(H5Tis_variable_str(file_type) > 0);
    CHECK(H5Tget_cset(file_type) == H5T_CSET_UTF8);
    H5Tclose(file_type);
    const hid_t mem_type = H5Tcopy(H5T_C_S1);
    H5Tset_size(mem_type, H5T_VARIABLE);
    H5Tset_cset(mem_type, H5T_CSET_UTF8);
    char* data = nullptr;
    REQUIRE(H5Aread(attr, mem_type, &data) >= 0);
    std::string value = data != nullptr ? data : "";
    H5free_memory(data);
    H5Tclose(mem_type);
    H5Aclose(attr);
    return value;
  }

  hid_t id() const { return id_; }

 private:
  hid_t id_;
};

RunMetadata test_metadata(std::uint64_t n_particles) {
  RunMetadata m;
  m.scene_toml = "[run]\nperiods = 0.3\n\n[vibration]\nphi = 17.0\nfrequency = 50.0\n";
  m.version = "0.1.0-test";
  m.n_particles = n_particles;
  m.n0 = 3;
  m.d_m = 1.0e-3;
  m.phi = 17.0;
  m.amplitude_m = 2.5e-4;
  m.frequency_hz = 50.0;
  m.integrator = "fixed";
  m.dt_s = 3.17e-8;
  return m;
}

std::vector<SeriesColumn> test_columns() {
  return {{"t", "s", "sample time"},
          {"com_z_over_d", "1", "mean z of all particles / d"},
          {"wall_z", "m", "wall position"}};
}

std::array<double, 3> sample_values(std::size_t k) {
  const double x = static_cast<double>(k);
  return {x * 1.0e-3, 1.5 + std::sin(x), 1.0e-4 * std::cos(x) + 1.0e-19 * x};
}

BondEvent event_value(std::size_t k) {
  BondEvent e;
  e.time_s = k < 10 ? 0.0 : static_cast<double>(k) * 3.7e-4;
  e.i = static_cast<std::uint32_t>(k % 4);  // ids of the 5-particle test scene, i < j
  e.j = 4;
  e.kind = k % 3 == 0 ? BondEventKind::ruptured : BondEventKind::formed;
  e.overlap_m = -1.0e-9 * static_cast<double>(k) + 1.0e-12;
  e.normal_velocity_m_per_s = 0.01 * static_cast<double>(k) - 1.0;
  return e;
}

// Every /series dataset has the same length; returns it.
std::size_t series_length(const Reader& r, const std::vector<SeriesColumn>& columns) {
  REQUIRE(!columns.empty());
  const std::vector<hsize_t> first = r.dims("/series/" + columns.front().name);
  REQUIRE(first.size() == 1);
  for (const SeriesColumn& c : columns) {
    const std::vector<hsize_t> d = r.dims("/series/" + c.name);
    REQUIRE(d.size() == 1);
    CHECK_MESSAGE(d[0] == first[0], "/series/" << c.name << " has length " << d[0]);
  }
  return static_cast<std::size_t>(first[0]);
}

// HDF5 identifiers open in this process (files, groups, datasets, ...): 0 once every
// writer and reader is closed.
ssize_t open_hdf5_objects() {
  return H5Fget_obj_count(static_cast<hid_t>(H5F_OBJ_ALL), H5F_OBJ_ALL);
}

const std::array<const char*, 6> kEventDatasets = {"t", "i", "j", "kind", "overlap",
                                                   "normal_velocity"};

std::size_t events_length(const Reader& r) {
  const std::size_t n = static_cast<std::size_t>(r.dims("/events/t").at(0));
  for (const char* name : kEventDatasets) {
    const std::vector<hsize_t> d = r.dims(std::string("/events/") + name);
    REQUIRE(d.size() == 1);
    CHECK(d[0] == n);
  }
  return n;
}

}  // namespace

TEST_CASE("RunWriter: series, events, snapshots and attributes read back exactly") {
  const std::string path = temp_path("dem_test_run_writer.h5");
  constexpr std::size_t kSamples = 1000;
  constexpr std::size_t kEvents = 250;
  constexpr std::uint64_t kParticles = 5;
  const RunMetadata meta = test_metadata(kParticles);
  const std::vector<SeriesColumn> columns = test_columns();

  std::vector<Vec3> pos0, vel0, pos1, vel1;
  const std::vector<std::int32_t> type = {0, 0, 0, 1, 1};
  for (std::uint64_t p = 0; p < kParticles; ++p) {
    const double x = static_cast<double>(p);
    pos0.push_back({x * 1e-3, -x * 2e-3, 0.5e-3 + x});
    vel0.push_back({0.1 * x, 0.0, -0.3 * x});
    pos1.push_back({x * 1.1e-3, x * 2e-3, 0.25e-3 - x});
    vel1.push_back({-0.1 * x, 1.0 / 3.0, 0.7 * x});
  }

  {
    RunWriter w(path, meta, columns);
    std::size_t next_event = 0;
    for (std::size_t k = 0; k < kSamples; ++k) {
      // Events in batches of varying size between samples: 10 at t = 0 before the first
      // sample, then batches until all 250 are appended.
      const std::size_t batch = k == 0 ? 10 : (k % 7 == 0 ? k % 13 : 0);
      std::vector<BondEvent> events;
      for (std::size_t b = 0; b < batch && next_event < kEvents; ++b) {
        events.push_back(event_value(next_event++));
      }
      w.append_events(events);
      const std::array<double, 3> v = sample_values(k);
      w.append_sample(v);
      if (k == 100) w.write_snapshot(0.1, pos0, vel0, type);
      if (k == 900) w.write_snapshot(0.9, pos1, vel1, type);
    }
    std::vector<BondEvent> rest;
    while (next_event < kEvents) rest.push_back(event_value(next_event++));
    w.append_events(rest);
    w.set_attribute("gamma", 0.05);
    w.flush();
    CHECK(w.sample_count() == kSamples);
    CHECK(w.event_count() == kEvents);

    {
      // Before finish(): the file is complete up to the flush and marked incomplete.
      Reader r(path);
      CHECK(r.complete() == 0);
      CHECK(series_length(r, columns) == kSamples);
      CHECK(events_length(r) == kEvents);
    }
    w.finish();
    CHECK(w.sample_count() == kSamples);
    CHECK(w.event_count() == kEvents);
    CHECK(open_hdf5_objects() == 0);  // finish() closed the file
  }

  Reader r(path);
  SUBCASE("root attributes") {
    CHECK(r.complete() == 1);
    CHECK(r.attr_string("/", "scene") == meta.scene_toml);
    CHECK(r.attr_string("/", "version") == meta.version);
    CHECK(r.attr_string("/", "integrator") == "fixed");
    CHECK(r.attr_u64("/", "n_particles") == kParticles);
    CHECK(r.attr_u64("/", "n0") == 3);
    CHECK(r.attr_double("/", "d") == 1.0e-3);
    CHECK(r.attr_double("/", "phi") == 17.0);
    CHECK(r.attr_double("/", "amplitude") == 2.5e-4);
    CHECK(r.attr_double("/", "frequency") == 50.0);
    CHECK(r.attr_double("/", "dt") == 3.17e-8);
    CHECK(r.attr_double("/", "gamma") == 0.05);
  }
  SUBCASE("series") {
    REQUIRE(series_length(r, columns) == kSamples);
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const std::string ds = "/series/" + columns[c].name;
      CHECK(r.attr_string(ds, "units") == columns[c].units);
      CHECK(r.attr_string(ds, "description") == columns[c].description);
      const std::vector<double> values = r.doubles(ds);
      std::size_t mismatches = 0;
      for (std::size_t k = 0; k < kSamples; ++k) {
        if (values[k] != sample_values(k)[c]) ++mismatches;
      }
      CHECK_MESSAGE(mismatches == 0, ds);
    }
  }
  SUBCASE("events") {
    REQUIRE(events_length(r) == kEvents);
    const std::vector<double> t = r.doubles("/events/t");
    const auto i = r.read<std::uint32_t>("/events/i", H5T_NATIVE_UINT32);
    const auto j = r.read<std::uint32_t>("/events/j", H5T_NATIVE_UINT32);
    const auto kind = r.read<std::uint8_t>("/events/kind", H5T_NATIVE_UINT8);
    const std::vector<double> overlap = r.doubles("/events/overlap");
    const std::vector<double> vn = r.doubles("/events/normal_velocity");
    std::size_t mismatches = 0;
    std::size_t at_zero = 0;
    for (std::size_t k = 0; k < kEvents; ++k) {
      const BondEvent e = event_value(k);
      if (t[k] != e.time_s || i[k] != e.i || j[k] != e.j ||
          kind[k] != static_cast<std::uint8_t>(e.kind) || overlap[k] != e.overlap_m ||
          vn[k] != e.normal_velocity_m_per_s) {
        ++mismatches;
      }
      if (t[k] == 0.0) ++at_zero;
    }
    CHECK(mismatches == 0);
    CHECK(at_zero == 10);
    CHECK(r.attr_string("/events/t", "units") == "s");
    CHECK(r.attr_string("/events/i", "units") == "1");
    CHECK(r.attr_string("/events/kind", "units") == "1");
    CHECK(r.attr_string("/events/overlap", "units") == "m");
    CHECK(r.attr_string("/events/normal_velocity", "units") == "m/s");
    for (const char* name : kEventDatasets) {
      CHECK(!r.attr_string(std::string("/events/") + name, "description").empty());
    }
    // Stored types: uint32 ids and a uint8 kind.
    const std::array<std::pair<const char*, std::size_t>, 3> types = {
        {{"/events/i", 4}, {"/events/j", 4}, {"/events/kind", 1}}};
    for (const auto& [name, size] : types) {
      const hid_t ds = H5Dopen2(r.id(), name, H5P_DEFAULT);
      const hid_t ty = H5Dget_type(ds);
      CHECK(H5Tget_class(ty) == H5T_INTEGER);
      CHECK(H5Tget_size(ty) == size);
      CHECK(H5Tget_sign(ty) == H5T_SGN_NONE);
      H5Tclose(ty);
      H5Dclose(ds);
    }
  }
  SUBCASE("snapshots") {
    CHECK(r.exists("/snapshots/000000"));
    CHECK(r.exists("/snapshots/000001"));
    CHECK(!r.exists("/snapshots/000002"));
    CHECK(r.attr_double("/snapshots/000000", "t") == 0.1);
    CHECK(r.attr_double("/snapshots/000001", "t") == 0.9);
    const std::array<const std::vector<Vec3>*, 4> expected = {&pos0, &vel0, &pos1, &vel1};
    const std::array<const char*, 4> names = {"/snapshots/000000/position",
                                              "/snapshots/000000/velocity",
                                              "/snapshots/000001/position",
                                              "/snapshots/000001/velocity"};
    for (std::size_t s = 0; s < names.size(); ++s) {
      CHECK(r.dims(names[s]) == std::vector<hsize_t>{kParticles, 3});
      const std::vector<double> v = r.doubles(names[s]);
      for (std::size_t p = 0; p < kParticles; ++p) {
        const Vec3& e = (*expected[s])[p];
        CHECK(v[3 * p] == e.x);
        CHECK(v[3 * p + 1] == e.y);
        CHECK(v[3 * p + 2] == e.z);
      }
    }
    CHECK(r.attr_string("/snapshots/000000/position", "units") == "m");
    CHECK(r.attr_string("/snapshots/000001/velocity", "units") == "m/s");
    for (const char* snap : {"/snapshots/000000/type", "/snapshots/000001/type"}) {
      CHECK(r.dims(snap) == std::vector<hsize_t>{kParticles});
      CHECK(r.read<std::int32_t>(snap, H5T_NATIVE_INT32) == type);
    }
  }
}

TEST_CASE("RunWriter: a 200 kB scene attribute round-trips") {
  const std::string path = temp_path("dem_test_run_writer_large_scene.h5");
  RunMetadata meta = test_metadata(0);
  std::string scene;
  for (int k = 0; scene.size() < 200 * 1024; ++k) {
    scene += "[[particles]] # γ-test " + std::to_string(k) + "\nposition = [" +
             std::to_string(k) + ".0, 0.5, 1e-3]\n";
  }
  meta.scene_toml = scene;
  {
    RunWriter w(path, meta, test_columns());
    w.finish();
  }
  Reader r(path);
  CHECK(r.attr_string("/", "scene").size() == scene.size());
  CHECK(r.attr_string("/", "scene") == scene);
  CHECK(r.complete() == 1);
}

TEST_CASE("RunWriter: empty run has /events with zero-length datasets and no /snapshots") {
  const std::string path = temp_path("dem_test_run_writer_empty.h5");
  {
    RunWriter w(path, test_metadata(0), test_columns());
    w.finish();
  }
  {
    Reader r(path);
    CHECK(series_length(r, test_columns()) == 0);
    CHECK(events_length(r) == 0);
    CHECK(r.exists("/events"));
    CHECK(!r.exists("/snapshots"));
    CHECK(r.complete() == 1);
  }
  std::filesystem::remove(path);
}

TEST_CASE("RunWriter: destructor without finish() writes what was appended, complete = 0") {
  const std::string path = temp_path("dem_test_run_writer_unfinished.h5");
  {
    RunWriter w(path, test_metadata(0), test_columns());
    for (std::size_t k = 0; k < 10; ++k) w.append_sample(sample_values(k));
    std::vector<BondEvent> events;
    for (std::size_t k = 0; k < 5; ++k) events.push_back(event_value(k));
    w.append_events(events);
  }
  CHECK(open_hdf5_objects() == 0);  // the destructor closed the file
  {
    Reader r(path);
    CHECK(r.complete() == 0);
    CHECK(series_length(r, test_columns()) == 10);
    CHECK(events_length(r) == 5);
  }
  std::filesystem::remove(path);
}

TEST_CASE("RunWriter: a run killed with SIGKILL leaves a readable file") {
  const std::string path = temp_path("dem_test_run_writer_killed.h5");
  std::filesystem::remove(path);
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    try {
      RunWriter w(path, test_metadata(0), test_columns());
      for (std::size_t k = 0; k < 100; ++k) w.append_sample(sample_values(k));
      w.flush();
      for (std::size_t k = 100; k < 150; ++k) {
        if (k == 120) {
          std::vector<BondEvent> events;
          for (std::size_t e = 0; e < 20; ++e) events.push_back(event_value(e));
          w.append_events(events);
        }
        w.append_sample(sample_values(k));
      }
      std::vector<BondEvent> late;
      for (std::size_t e = 20; e < 50; ++e) late.push_back(event_value(e));
      w.append_events(late);  // no sample or flush follows: these are lost
      kill(getpid(), SIGKILL);
    } catch (...) {
    }
    _exit(3);
  }
  int status = 0;
  REQUIRE(waitpid(child, &status, 0) == child);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGKILL);

  {
    Reader r(path);
    const std::size_t n = series_length(r, test_columns());
    CHECK(n >= 100);
    // append_sample flushes every sample (docs/output.md), so nothing appended before the
    // kill is lost except the events that no sample or flush followed.
    CHECK(n == 150);
    CHECK(events_length(r) == 20);
    CHECK(r.complete() == 0);
    const std::vector<double> t = r.doubles("/series/t");
    for (std::size_t k = 0; k < n; ++k) CHECK(t[k] == sample_values(k)[0]);
  }
  std::filesystem::remove(path);
}

TEST_CASE("RunWriter: an unwritable path throws runtime_error naming the path") {
  const std::string path = "/nonexistent_dir/x.h5";
  try {
    RunWriter w(path, test_metadata(0), test_columns());
    FAIL("no exception");
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    CHECK_MESSAGE(what.find(path) != std::string::npos, what);
    CHECK_MESSAGE(what.find("H5Fcreate") != std::string::npos, what);
  }
}

TEST_CASE("RunWriter: calls after finish() throw logic_error") {
  const std::string path = temp_path("dem_test_run_writer_finished.h5");
  {
    RunWriter w(path, test_metadata(1), test_columns());
    w.append_sample(sample_values(0));
    w.finish();
    const std::vector<Vec3> v(1);
    const std::vector<std::int32_t> type(1);
    const std::vector<BondEvent> events(1);
    CHECK_THROWS_AS(w.append_sample(sample_values(1)), std::logic_error);
    CHECK_THROWS_AS(w.append_events(events), std::logic_error);
    CHECK_THROWS_AS(w.write_snapshot(0.0, v, v, type), std::logic_error);
    CHECK_THROWS_AS(w.set_attribute("x", 1.0), std::logic_error);
    CHECK_THROWS_AS(w.flush(), std::logic_error);
    CHECK_THROWS_AS(w.finish(), std::logic_error);
    CHECK(w.sample_count() == 1);
  }
  {
    Reader r(path);
    CHECK(r.complete() == 1);
    CHECK(series_length(r, test_columns()) == 1);
  }
  std::filesystem::remove(path);
}

TEST_CASE("RunWriter: misuse is rejected with invalid_argument") {
  const std::string path = temp_path("dem_test_run_writer_misuse.h5");
  std::vector<SeriesColumn> duplicate = test_columns();
  duplicate.push_back({"t", "s", "again"});
  CHECK_THROWS_AS(RunWriter(path, test_metadata(2), duplicate), std::invalid_argument);
  CHECK_THROWS_AS(RunWriter(path, test_metadata(2), {{"a/b", "1", ""}}), std::invalid_argument);
  {
    RunWriter w(path, test_metadata(2), test_columns());
    const std::array<double, 2> too_few = {1.0, 2.0};
    CHECK_THROWS_AS(w.append_sample(too_few), std::invalid_argument);
    const std::vector<Vec3> one(1), two(2);
    const std::vector<std::int32_t> type2(2);
    CHECK_THROWS_AS(w.write_snapshot(0.0, one, two, type2), std::invalid_argument);
    CHECK_THROWS_AS(w.write_snapshot(0.0, one, one, type2), std::invalid_argument);
    CHECK_THROWS_AS(w.set_attribute("complete", 1.0), std::invalid_argument);
    CHECK_THROWS_AS(w.set_attribute("scene", 1.0), std::invalid_argument);
    CHECK(w.sample_count() == 0);
    w.append_sample(sample_values(0));
    w.write_snapshot(0.0, two, two, type2);
    w.finish();
  }
  {
    Reader r(path);
    CHECK(series_length(r, test_columns()) == 1);
    CHECK(r.exists("/snapshots/000000/type"));
    CHECK(!r.exists("/snapshots/000001"));
  }
  std::filesystem::remove(path);
}
