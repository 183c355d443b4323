// HDF5 output of one run, written with the HDF5 1.10 C API. Layout: docs/output.md.
//
// Crash safety. HDF5 1.10 without SWMR gives no guarantee for a file whose writer dies
// while HDF5 holds dirty metadata. The writer therefore keeps the file quiescent between
// its public calls: append_sample and append_events only buffer in memory, and every call
// that touches the file (flush, write_snapshot, set_attribute, and append_sample itself,
// which flushes after every sample) ends with H5Fflush. A process killed between calls
// leaves the file exactly as it was after the last flush. A kill during a flush (about
// 50 us per sample for ten columns) can still leave series of unequal length or, rarely,
// an unreadable file; HDF5 1.10 offers no atomic commit short of SWMR.
//
// Strings (the scene text, units, descriptions) are variable-length UTF-8: the text lives
// in the global heap, so even a scene of hundreds of kB fits the 64 kB limit of an object
// header message, and h5py reads them as str.
#include "dem/io/run_writer.hpp"

#include <hdf5.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string_view>
#include <utility>

namespace dem {
namespace {

// Chunk sizes (elements) of the extendible 1-D datasets. Every flush rewrites the last,
// partly filled chunk of each dataset that grew, so a moderate chunk keeps a per-sample
// flush cheap (8 kB per double column) while a long run still has few chunks.
constexpr hsize_t kSeriesChunk = 1024;
constexpr hsize_t kEventsChunk = 4096;
// append_sample writes and flushes after this many samples: every sample is durable at
// once (docs/output.md promises it). Events are written with the next sample or flush, or
// on their own when this many are buffered.
constexpr std::size_t kSamplesPerFlush = 1;
constexpr std::size_t kMaxPendingEvents = 65536;

constexpr std::array<std::string_view, 11> kReservedRootAttributes = {
    "scene", "version", "n_particles", "n0", "d", "phi",
    "amplitude", "frequency", "integrator", "dt", "complete"};

// Owns one HDF5 identifier.
class Hid {
 public:
  using Closer = herr_t (*)(hid_t);
  Hid() = default;
  Hid(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  Hid(Hid&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), closer_(o.closer_) {}
  Hid& operator=(Hid&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      closer_ = o.closer_;
    }
    return *this;
  }
  ~Hid() { reset(); }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes the identifier; returns the close call's status (0 if there was nothing to close).
  herr_t reset() noexcept {
    herr_t status = 0;
    if (id_ >= 0 && closer_ != nullptr) status = closer_(id_);
    id_ = H5I_INVALID_HID;
    return status;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

// One error stack entry as "function: description [major / minor]".
std::string describe_error(const H5E_error2_t* e) {
  std::string text = e->func_name != nullptr ? e->func_name : "?";
  text += ": ";
  text += e->desc != nullptr ? e->desc : "";
  std::array<char, 256> major{};
  std::array<char, 256> minor{};
  const bool have_major = H5Eget_msg(e->maj_num, nullptr, major.data(), major.size()) > 0;
  const bool have_minor = H5Eget_msg(e->min_num, nullptr, minor.data(), minor.size()) > 0;
  if (have_major || have_minor) {
    text += " [";
    text += have_major ? major.data() : "?";
    text += " / ";
    text += have_minor ? minor.data() : "?";
    text += "]";
  }
  return text;
}

struct ErrorStackText {
  std::string outer;  // the API call that failed
  std::string inner;  // the root cause
  unsigned count = 0;
};

herr_t collect_error(unsigned /*n*/, const H5E_error2_t* e, void* data) {
  auto* text = static_cast<ErrorStackText*>(data);
  std::string entry = describe_error(e);
  if (text->count == 0) text->outer = entry;
  text->inner = std::move(entry);
  ++text->count;
  return 0;
}

// The outermost and innermost entries of the current HDF5 error stack; clears the stack.
std::string hdf5_reason() {
  ErrorStackText text;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, &collect_error, &text);
  H5Eclear2(H5E_DEFAULT);
  if (text.count == 0) return "no HDF5 error reported";
  if (text.count == 1) return text.outer;
  return text.outer + " <- " + text.inner;
}

// Errors are reported by exceptions; HDF5's own printing to stderr is switched off. The
// setting is per thread in a thread-safe HDF5 build, so every entry point repeats it.
void silence_hdf5_errors() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

[[noreturn]] void fail(const std::string& path, const std::string& operation) {
  throw std::runtime_error("RunWriter: " + path + ": " + operation + " failed: " + hdf5_reason());
}

herr_t check(herr_t status, const std::string& path, const std::string& operation) {
  if (status < 0) fail(path, operation);
  return status;
}

Hid make(hid_t id, Hid::Closer closer, const std::string& path, const std::string& operation) {
  if (id < 0) fail(path, operation);
  return Hid(id, closer);
}

Hid utf8_string_type(const std::string& path) {
  Hid type = make(H5Tcopy(H5T_C_S1), H5Tclose, path, "H5Tcopy(H5T_C_S1)");
  check(H5Tset_size(type.get(), H5T_VARIABLE), path, "H5Tset_size(H5T_VARIABLE)");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), path, "H5Tset_cset(UTF8)");
  return type;
}

// Creates attribute `name` on `obj`, deleting an existing one of that name first.
Hid create_attribute(hid_t obj, const std::string& name, hid_t file_type, const std::string& path,
                     const std::string& where) {
  const htri_t exists = H5Aexists(obj, name.c_str());
  if (exists < 0) fail(path, "H5Aexists(" + where + name + ")");
  if (exists > 0) check(H5Adelete(obj, name.c_str()), path, "H5Adelete(" + where + name + ")");
  Hid space = make(H5Screate(H5S_SCALAR), H5Sclose, path, "H5Screate(scalar)");
  return make(H5Acreate2(obj, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose, path, "H5Acreate2(" + where + name + ")");
}

void write_string_attribute(hid_t obj, const std::string& name, const std::string& value,
                            const std::string& path, const std::string& where) {
  Hid type = utf8_string_type(path);
  Hid attr = create_attribute(obj, name, type.get(), path, where);
  const char* data = value.c_str();
  check(H5Awrite(attr.get(), type.get(), &data), path, "H5Awrite(" + where + name + ")");
}

void write_scalar_attribute(hid_t obj, const std::string& name, hid_t file_type, hid_t mem_type,
                            const void* value, const std::string& path, const std::string& where) {
  Hid attr = create_attribute(obj, name, file_type, path, where);
  check(H5Awrite(attr.get(), mem_type, value), path, "H5Awrite(" + where + name + ")");
}

void write_units(hid_t obj, const std::string& units, const std::string& description,
                 const std::string& path, const std::string& where) {
  write_string_attribute(obj, "units", units, path, where);
  write_string_attribute(obj, "description", description, path, where);
}

// An empty, extendible, chunked 1-D dataset.
Hid create_extendible(hid_t group, const std::string& name, hid_t file_type, hsize_t chunk,
                      const std::string& path, const std::string& where) {
  const hsize_t dims = 0;
  const hsize_t maxdims = H5S_UNLIMITED;
  Hid space = make(H5Screate_simple(1, &dims, &maxdims), H5Sclose, path, "H5Screate_simple");
  Hid dcpl = make(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, path, "H5Pcreate(dataset create)");
  check(H5Pset_chunk(dcpl.get(), 1, &chunk), path, "H5Pset_chunk(" + where + name + ")");
  return make(H5Dcreate2(group, name.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(),
                         H5P_DEFAULT),
              H5Dclose, path, "H5Dcreate2(" + where + name + ")");
}

// Extends 1-D dataset `ds` to offset + count and writes `data` (count elements) at offset.
void append_1d(hid_t ds, hid_t mem_type, hsize_t offset, hsize_t count, const void* data,
               const std::string& path, const std::string& what) {
  const hsize_t new_size = offset + count;
  check(H5Dset_extent(ds, &new_size), path, "H5Dset_extent(" + what + ")");
  Hid file_space = make(H5Dget_space(ds), H5Sclose, path, "H5Dget_space(" + what + ")");
  check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &offset, nullptr, &count, nullptr),
        path, "H5Sselect_hyperslab(" + what + ")");
  Hid mem_space = make(H5Screate_simple(1, &count, nullptr), H5Sclose, path, "H5Screate_simple");
  check(H5Dwrite(ds, mem_type, mem_space.get(), file_space.get(), H5P_DEFAULT, data), path,
        "H5Dwrite(" + what + ")");
}

// A fixed-size dataset of rank 1 or 2, written whole.
void write_fixed(hid_t group, const std::string& name, hid_t file_type, hid_t mem_type,
                 std::span<const hsize_t> dims, const void* data, const std::string& units,
                 const std::string& description, const std::string& path,
                 const std::string& where) {
  Hid space = make(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                   H5Sclose, path, "H5Screate_simple");
  Hid ds = make(H5Dcreate2(group, name.c_str(), file_type, space.get(), H5P_DEFAULT,
                           H5P_DEFAULT, H5P_DEFAULT),
                H5Dclose, path, "H5Dcreate2(" + where + name + ")");
  hsize_t elements = 1;
  for (const hsize_t d : dims) elements *= d;
  if (elements > 0) {
    check(H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), path,
          "H5Dwrite(" + where + name + ")");
  }
  write_units(ds.get(), units, description, path, where + name + "/");
}

void validate_column_names(const std::vector<SeriesColumn>& columns) {
  for (std::size_t a = 0; a < columns.size(); ++a) {
    const std::string& name = columns[a].name;
    if (name.empty() || name == "." || name.find('/') != std::string::npos) {
      throw std::invalid_argument("RunWriter: invalid series column name '" + name + "'");
    }
    for (std::size_t b = 0; b < a; ++b) {
      if (columns[b].name == name) {
        throw std::invalid_argument("RunWriter: duplicate series column name '" + name + "'");
      }
    }
  }
}

}  // namespace

struct RunWriter::Impl {
  std::string path;
  std::uint64_t n_particles = 0;
  std::vector<SeriesColumn> columns;

  Hid file;
  Hid root;
  Hid series_group;
  Hid events_group;
  Hid snapshots_group;  // created by the first snapshot
  std::vector<Hid> series;
  // /events datasets in the order t, i, j, kind, overlap, normal_velocity.
  std::array<Hid, 6> events;

  std::vector<double> pending_samples;  // row-major, columns.size() values per row
  std::size_t pending_sample_rows = 0;
  std::size_t written_samples = 0;
  std::vector<graph::BondEvent> pending_events;
  std::size_t written_events = 0;
  std::size_t snapshot_count = 0;
  bool finished = false;

  void require_open(const char* operation) const {
    silence_hdf5_errors();
    if (finished) {
      throw std::logic_error(std::string("RunWriter: ") + operation + " after finish() on " +
                             path);
    }
  }

  // Writes buffered samples and events (without H5Fflush). Retry-safe: the written
  // counters advance only when every dataset of a group has been written.
  void write_pending() {
    if (pending_sample_rows > 0) {
      const std::size_t n_cols = columns.size();
      std::vector<double> column(pending_sample_rows);
      for (std::size_t c = 0; c < n_cols; ++c) {
        for (std::size_t r = 0; r < pending_sample_rows; ++r) {
          column[r] = pending_samples[r * n_cols + c];
        }
        append_1d(series[c].get(), H5T_NATIVE_DOUBLE, written_samples, pending_sample_rows,
                  column.data(), path, "/series/" + columns[c].name);
      }
      written_samples += pending_sample_rows;
      pending_sample_rows = 0;
      pending_samples.clear();
    }
    if (!pending_events.empty()) {
      const std::size_t n = pending_events.size();
      std::vector<double> t(n), overlap(n), normal_velocity(n);
      std::vector<std::uint32_t> i(n), j(n);
      std::vector<std::uint8_t> kind(n);
      for (std::size_t k = 0; k < n; ++k) {
        const graph::BondEvent& e = pending_events[k];
        t[k] = e.time_s;
        i[k] = e.i;
        j[k] = e.j;
        kind[k] = static_cast<std::uint8_t>(e.kind);
        overlap[k] = e.overlap_m;
        normal_velocity[k] = e.normal_velocity_m_per_s;
      }
      append_1d(events[0].get(), H5T_NATIVE_DOUBLE, written_events, n, t.data(), path,
                "/events/t");
      append_1d(events[1].get(), H5T_NATIVE_UINT32, written_events, n, i.data(), path,
                "/events/i");
      append_1d(events[2].get(), H5T_NATIVE_UINT32, written_events, n, j.data(), path,
                "/events/j");
      append_1d(events[3].get(), H5T_NATIVE_UINT8, written_events, n, kind.data(), path,
                "/events/kind");
      append_1d(events[4].get(), H5T_NATIVE_DOUBLE, written_events, n, overlap.data(), path,
                "/events/overlap");
      append_1d(events[5].get(), H5T_NATIVE_DOUBLE, written_events, n, normal_velocity.data(),
                path, "/events/normal_velocity");
      written_events += n;
      pending_events.clear();
    }
  }

  void flush_file() { check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), path, "H5Fflush"); }

  void flush() {
    write_pending();
    flush_file();
  }

  // Closes every identifier, the file last. Returns false if any close failed.
  bool close_all() noexcept {
    bool ok = true;
    for (Hid& ds : series) ok = ds.reset() >= 0 && ok;
    for (Hid& ds : events) ok = ds.reset() >= 0 && ok;
    ok = snapshots_group.reset() >= 0 && ok;
    ok = events_group.reset() >= 0 && ok;
    ok = series_group.reset() >= 0 && ok;
    ok = root.reset() >= 0 && ok;
    ok = file.reset() >= 0 && ok;
    return ok;
  }
};

RunWriter::RunWriter(const std::string& path, const RunMetadata& meta,
                     std::vector<SeriesColumn> columns)
    : impl_(std::make_unique<Impl>()) {
  validate_column_names(columns);
  Impl& w = *impl_;
  w.path = path;
  w.n_particles = meta.n_particles;
  w.columns = std::move(columns);

  silence_hdf5_errors();

  // Object header version 2 (low bound 1.8) would also move any attribute over 64 kB to
  // dense storage. The high bound 1.8 keeps the file readable by HDF5 1.8 and avoids the
  // 1.10 superblock, whose "open for write" flag makes a killed run's file unreadable
  // until h5clear -s is run on it.
  Hid fapl = make(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, path, "H5Pcreate(file access)");
  check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18), path,
        "H5Pset_libver_bounds");
  w.file = make(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose, path,
                "H5Fcreate (create/truncate the file)");
  w.root = make(H5Gopen2(w.file.get(), "/", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/)");

  const hid_t root = w.root.get();
  write_string_attribute(root, "scene", meta.scene_toml, path, "/@");
  write_string_attribute(root, "version", meta.version, path, "/@");
  write_scalar_attribute(root, "n_particles", H5T_STD_U64LE, H5T_NATIVE_UINT64,
                         &meta.n_particles, path, "/@");
  write_scalar_attribute(root, "n0", H5T_STD_U64LE, H5T_NATIVE_UINT64, &meta.n0, path, "/@");
  write_scalar_attribute(root, "d", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &meta.d_m, path, "/@");
  write_scalar_attribute(root, "phi", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &meta.phi, path, "/@");
  write_scalar_attribute(root, "amplitude", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                         &meta.amplitude_m, path, "/@");
  write_scalar_attribute(root, "frequency", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                         &meta.frequency_hz, path, "/@");
  write_string_attribute(root, "integrator", meta.integrator, path, "/@");
  write_scalar_attribute(root, "dt", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &meta.dt_s, path, "/@");
  const int complete = 0;
  write_scalar_attribute(root, "complete", H5T_STD_I32LE, H5T_NATIVE_INT, &complete, path, "/@");

  w.series_group = make(H5Gcreate2(w.file.get(), "series", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                        H5Gclose, path, "H5Gcreate2(/series)");
  w.series.reserve(w.columns.size());
  for (const SeriesColumn& c : w.columns) {
    Hid ds = create_extendible(w.series_group.get(), c.name, H5T_IEEE_F64LE, kSeriesChunk, path,
                               "/series/");
    write_units(ds.get(), c.units, c.description, path, "/series/" + c.name + "/");
    w.series.push_back(std::move(ds));
  }

  w.events_group = make(H5Gcreate2(w.file.get(), "events", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                        H5Gclose, path, "H5Gcreate2(/events)");
  struct EventColumn {
    const char* name;
    hid_t file_type;
    const char* units;
    const char* description;
  };
  const std::array<EventColumn, 6> event_columns = {{
      {"t", H5T_IEEE_F64LE, "s", "time of the bond event"},
      {"i", H5T_STD_U32LE, "1", "first particle id (scene index), i < j"},
      {"j", H5T_STD_U32LE, "1", "second particle id (scene index), i < j"},
      {"kind", H5T_STD_U8LE, "1", "0 = bond formed, 1 = bond ruptured"},
      {"overlap", H5T_IEEE_F64LE, "m", "overlap delta = R_i + R_j - |r_ij| at the event"},
      {"normal_velocity", H5T_IEEE_F64LE, "m/s",
       "(v_i - v_j) . n_ij with n_ij = (r_i - r_j)/|r_ij| at the event; > 0 separating"},
  }};
  for (std::size_t k = 0; k < event_columns.size(); ++k) {
    const EventColumn& c = event_columns[k];
    w.events[k] = create_extendible(w.events_group.get(), c.name, c.file_type, kEventsChunk, path,
                                    "/events/");
    write_units(w.events[k].get(), c.units, c.description, path,
                std::string("/events/") + c.name + "/");
  }

  w.flush_file();
}

RunWriter::~RunWriter() {
  if (!impl_ || impl_->finished) return;
  silence_hdf5_errors();
  try {
    impl_->flush();
  } catch (...) {
    // A destructor never throws; what was flushed before stays readable.
  }
  impl_->close_all();
  H5Eclear2(H5E_DEFAULT);
}

void RunWriter::append_sample(std::span<const double> values) {
  Impl& w = *impl_;
  w.require_open("append_sample");
  if (values.size() != w.columns.size()) {
    throw std::invalid_argument("RunWriter: append_sample got " + std::to_string(values.size()) +
                                " values for " + std::to_string(w.columns.size()) +
                                " series columns");
  }
  w.pending_samples.insert(w.pending_samples.end(), values.begin(), values.end());
  ++w.pending_sample_rows;
  if (w.pending_sample_rows >= kSamplesPerFlush) w.flush();
}

void RunWriter::append_events(std::span<const graph::BondEvent> events) {
  Impl& w = *impl_;
  w.require_open("append_events");
  w.pending_events.insert(w.pending_events.end(), events.begin(), events.end());
  if (w.pending_events.size() >= kMaxPendingEvents) w.flush();
}

void RunWriter::write_snapshot(double t_s, std::span<const Vec3> position_m,
                               std::span<const Vec3> velocity_m_per_s,
                               std::span<const std::int32_t> type) {
  Impl& w = *impl_;
  w.require_open("write_snapshot");
  const std::size_t n = position_m.size();
  if (velocity_m_per_s.size() != n || type.size() != n || n != w.n_particles) {
    throw std::invalid_argument(
        "RunWriter: write_snapshot needs n_particles = " + std::to_string(w.n_particles) +
        " entries each, got position " + std::to_string(n) + ", velocity " +
        std::to_string(velocity_m_per_s.size()) + ", type " + std::to_string(type.size()));
  }
  // Everything appended before the snapshot goes to the file first, so that the file
  // reflects the calls in order.
  w.write_pending();
  if (!w.snapshots_group.valid()) {
    w.snapshots_group =
        make(H5Gcreate2(w.file.get(), "snapshots", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
             H5Gclose, w.path, "H5Gcreate2(/snapshots)");
  }
  std::array<char, 32> name{};
  std::snprintf(name.data(), name.size(), "%06zu", w.snapshot_count);
  const std::string where = std::string("/snapshots/") + name.data() + "/";
  Hid group = make(H5Gcreate2(w.snapshots_group.get(), name.data(), H5P_DEFAULT, H5P_DEFAULT,
                              H5P_DEFAULT),
                   H5Gclose, w.path, "H5Gcreate2(" + where + ")");
  write_scalar_attribute(group.get(), "t", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &t_s, w.path,
                         where + "@");

  std::vector<double> xyz(3 * n);
  const std::array<hsize_t, 2> dims3 = {n, 3};
  for (std::size_t k = 0; k < n; ++k) {
    xyz[3 * k] = position_m[k].x;
    xyz[3 * k + 1] = position_m[k].y;
    xyz[3 * k + 2] = position_m[k].z;
  }
  write_fixed(group.get(), "position", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims3, xyz.data(), "m",
              "particle centre positions (x, y, z) in id order", w.path, where);
  for (std::size_t k = 0; k < n; ++k) {
    xyz[3 * k] = velocity_m_per_s[k].x;
    xyz[3 * k + 1] = velocity_m_per_s[k].y;
    xyz[3 * k + 2] = velocity_m_per_s[k].z;
  }
  write_fixed(group.get(), "velocity", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims3, xyz.data(),
              "m/s", "particle velocities (x, y, z) in id order", w.path, where);
  const std::array<hsize_t, 1> dims1 = {n};
  write_fixed(group.get(), "type", H5T_STD_I32LE, H5T_NATIVE_INT32, dims1, type.data(), "1",
              "material index of each particle in id order", w.path, where);
  check(group.reset(), w.path, "H5Gclose(" + where + ")");
  ++w.snapshot_count;
  w.flush_file();
}

void RunWriter::set_attribute(const std::string& name, double value) {
  Impl& w = *impl_;
  w.require_open("set_attribute");
  for (const std::string_view reserved : kReservedRootAttributes) {
    if (name == reserved) {
      throw std::invalid_argument("RunWriter: set_attribute: '" + name +
                                  "' is a reserved root attribute");
    }
  }
  if (name.empty()) throw std::invalid_argument("RunWriter: set_attribute: empty name");
  write_scalar_attribute(w.root.get(), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value, w.path,
                         "/@");
  w.flush();
}

void RunWriter::flush() {
  impl_->require_open("flush");
  impl_->flush();
}

void RunWriter::finish() {
  Impl& w = *impl_;
  w.require_open("finish");
  w.write_pending();
  {
    Hid attr = make(H5Aopen(w.root.get(), "complete", H5P_DEFAULT), H5Aclose, w.path,
                    "H5Aopen(/@complete)");
    const int complete = 1;
    check(H5Awrite(attr.get(), H5T_NATIVE_INT, &complete), w.path, "H5Awrite(/@complete)");
  }
  w.flush_file();
  w.finished = true;
  if (!w.close_all()) fail(w.path, "closing the file");
}

std::size_t RunWriter::sample_count() const {
  return impl_->written_samples + impl_->pending_sample_rows;
}

std::size_t RunWriter::event_count() const {
  return impl_->written_events + impl_->pending_events.size();
}

}  // namespace dem
