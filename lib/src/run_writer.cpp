// HDF5 output of one run, written with the HDF5 1.10 C API. Layout: docs/output.md.
//
// Crash safety. HDF5 1.10 without SWMR gives no guarantee for a file whose writer dies
// while HDF5 holds dirty metadata. The writer therefore keeps the file quiescent between
// its public calls: append_sample and append_events only buffer in memory, and every call
// that touches the file (flush, write_snapshot, set_attribute, and append_sample itself,
// which flushes after every sample) ends with H5Fflush. A process killed between calls
// leaves the file exactly as it was after the last flush. A kill during a flush (about
// 50 us per sample for ten columns) can still leave series of unequal length or, rarely,
// an unreadable file; HDF5 1.10 offers no atomic commit short of SWMR. So `dem run` does
// not use this class in the simulation process but in a writer process that outlives it
// (writer_process.hpp; docs/reliability.md). A write that fails inside HDF5 (ENOSPC) is
// just as dangerous, hence the space check before every write that grows the file
// (Impl::require_space).
//
// Strings (the scene text, units, descriptions) are variable-length UTF-8: the text lives
// in the global heap, so even a scene of hundreds of kB fits the 64 kB limit of an object
// header message, and h5py reads them as str.
#include "dem/io/run_writer.hpp"

#include <hdf5.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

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

// The creation properties of a chunked dataset: the chunk shape and, with `checksums`, the
// Fletcher32 filter (4 bytes per chunk; a chunk that no longer matches fails to read).
Hid chunked_properties(std::span<const hsize_t> chunk, bool checksums, const std::string& path,
                       const std::string& what) {
  Hid dcpl = make(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, path, "H5Pcreate(dataset create)");
  check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), path, "H5Pset_chunk(" + what + ")");
  if (checksums) check(H5Pset_fletcher32(dcpl.get()), path, "H5Pset_fletcher32(" + what + ")");
  return dcpl;
}

// An empty, extendible, chunked 1-D dataset.
Hid create_extendible(hid_t group, const std::string& name, hid_t file_type, hsize_t chunk, bool checksums,
                      const std::string& path, const std::string& where) {
  const hsize_t dims = 0;
  const hsize_t maxdims = H5S_UNLIMITED;
  Hid space = make(H5Screate_simple(1, &dims, &maxdims), H5Sclose, path, "H5Screate_simple");
  Hid dcpl = chunked_properties(std::span(&chunk, 1), checksums, path, where + name);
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

// Chunks of a fixed-size dataset: whole rows, about kFixedChunkBytes each, the rows shared
// out evenly so that the last chunk is not mostly padding (HDF5 stores every chunk whole).
constexpr hsize_t kFixedChunkBytes = 64 * 1024;
std::vector<hsize_t> fixed_chunk(std::span<const hsize_t> dims, std::size_t element_bytes) {
  std::vector<hsize_t> chunk(dims.begin(), dims.end());
  hsize_t row_bytes = element_bytes;
  for (std::size_t k = 1; k < dims.size(); ++k) row_bytes *= dims[k];
  const hsize_t chunks = std::max<hsize_t>(1, (dims[0] * row_bytes + kFixedChunkBytes - 1) / kFixedChunkBytes);
  chunk[0] = (dims[0] + chunks - 1) / chunks;
  return chunk;
}

// A fixed-size dataset of rank 1 or 2, written whole. Chunked (fixed_chunk) so that it can
// carry checksums; an empty one has nothing to check and stays contiguous (a chunk cannot
// be empty). `checksums`: WriterOptions::checksums (a caller that does not pass it gets them).
void write_fixed(hid_t group, const std::string& name, hid_t file_type, hid_t mem_type,
                 std::span<const hsize_t> dims, const void* data, const std::string& units,
                 const std::string& description, const std::string& path,
                 const std::string& where, bool checksums = true) {
  Hid space = make(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                   H5Sclose, path, "H5Screate_simple");
  hsize_t elements = 1;
  for (const hsize_t d : dims) elements *= d;
  Hid dcpl;
  if (elements > 0) dcpl = chunked_properties(fixed_chunk(dims, H5Tget_size(file_type)), checksums, path, where + name);
  Hid ds = make(H5Dcreate2(group, name.c_str(), file_type, space.get(), H5P_DEFAULT,
                           dcpl.valid() ? dcpl.get() : H5P_DEFAULT, H5P_DEFAULT),
                H5Dclose, path, "H5Dcreate2(" + where + name + ")");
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

// Space the writer keeps free beyond the raw bytes of a write: new chunks of the extendible
// datasets (up to 8 kB per series column and 132 kB for /events), B-tree nodes, object
// headers and HDF5's 2 kB allocation blocks. A write is refused unless the file system has
// twice its raw bytes plus this reserve free.
constexpr std::uint64_t kSpaceReserve = 512 * 1024;

constexpr std::array<const char*, 6> kEventNames = {"t", "i", "j", "kind", "overlap", "normal_velocity"};

// Rows per chunk of the checkpoint datasets (at most 8192 rows of N x 3 doubles: 192 kB).
constexpr hsize_t kCheckpointChunkRows = 8192;

static_assert(sizeof(Vec3) == 3 * sizeof(double) && std::is_standard_layout_v<Vec3>,
              "Vec3 arrays are written as N x 3 doubles");

// Dataset `name` in `group`, created chunked and extendible along its first dimension if it
// does not exist, resized to rows x cols (cols = 1: a 1-D dataset), then written whole.
void write_array(hid_t group, const std::string& name, hid_t file_type, hid_t mem_type, hsize_t rows, hsize_t cols,
                 const void* data, const std::string& units, const std::string& description, bool checksums,
                 const std::string& path, const std::string& where) {
  const int rank = cols > 1 ? 2 : 1;
  const std::array<hsize_t, 2> dims = {rows, cols};
  const htri_t exists = H5Lexists(group, name.c_str(), H5P_DEFAULT);
  if (exists < 0) fail(path, "H5Lexists(" + where + name + ")");
  Hid ds;
  if (exists > 0) {
    ds = make(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, path, "H5Dopen2(" + where + name + ")");
    Hid space = make(H5Dget_space(ds.get()), H5Sclose, path, "H5Dget_space(" + where + name + ")");
    if (H5Sget_simple_extent_ndims(space.get()) != rank)
      throw std::runtime_error("RunWriter: " + path + ": " + where + name + " has another shape than the checkpoint's");
    check(H5Dset_extent(ds.get(), dims.data()), path, "H5Dset_extent(" + where + name + ")");
  } else {
    const std::array<hsize_t, 2> maxdims = {H5S_UNLIMITED, cols};
    const std::array<hsize_t, 2> chunk = {std::clamp<hsize_t>(rows, 1, kCheckpointChunkRows), cols};
    Hid space = make(H5Screate_simple(rank, dims.data(), maxdims.data()), H5Sclose, path, "H5Screate_simple");
    Hid dcpl = chunked_properties(std::span(chunk.data(), static_cast<std::size_t>(rank)), checksums, path, where + name);
    ds = make(H5Dcreate2(group, name.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose,
              path, "H5Dcreate2(" + where + name + ")");
    write_units(ds.get(), units, description, path, where + name + "/");
  }
  if (rows > 0)
    check(H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), path, "H5Dwrite(" + where + name + ")");
}

// Raw bytes of a record's arrays (for the space check).
std::uint64_t record_bytes(const StateRecord& r) {
  std::uint64_t bytes = 0;
  for (const auto& [name, entry] : r.entries()) {
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (!std::is_arithmetic_v<T> && !std::is_same_v<T, std::string>)
            bytes += v.size() * sizeof(typename T::value_type) + 4096;
        },
        entry.value);
  }
  return bytes;
}

// Names of the attributes of an object.
std::vector<std::string> attribute_names(hid_t obj, const std::string& path, const std::string& where) {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5A_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->emplace_back(name);
    return 0;
  };
  hsize_t index = 0;
  check(H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_INC, &index, collect, &names), path, "H5Aiterate2(" + where + ")");
  return names;
}

// Names of the links in a group, in name order.
std::vector<std::string> link_names(hid_t group, const std::string& path, const std::string& where) {
  H5G_info_t info{};
  check(H5Gget_info(group, &info), path, "H5Gget_info(" + where + ")");
  std::vector<std::string> names;
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    const ssize_t length = H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (length < 0) fail(path, "H5Lget_name_by_idx(" + where + ")");
    std::string name(static_cast<std::size_t>(length) + 1, '\0');
    if (H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, k, name.data(), name.size(), H5P_DEFAULT) < 0)
      fail(path, "H5Lget_name_by_idx(" + where + ")");
    name.resize(static_cast<std::size_t>(length));
    names.push_back(std::move(name));
  }
  return names;
}

// A StateRecord as one group: scalars as attributes, arrays as datasets. The group may hold
// an older record (a checkpoint slot is rewritten in place): its entries that this record
// lacks are deleted, since the reader takes every attribute and dataset of the group as an
// entry, and a component may write an entry only in some states.
void write_record(hid_t group, const StateRecord& r, bool checksums, const std::string& path, const std::string& where) {
  for (const std::string& name : attribute_names(group, path, where))
    if (!r.has(name)) check(H5Adelete(group, name.c_str()), path, "H5Adelete(" + where + "@" + name + ")");
  for (const std::string& name : link_names(group, path, where))
    if (!r.has(name)) check(H5Ldelete(group, name.c_str(), H5P_DEFAULT), path, "H5Ldelete(" + where + name + ")");
  for (const auto& [name, entry] : r.entries()) {
    const auto& value = entry.value;
    if (const auto* d = std::get_if<double>(&value)) {
      write_scalar_attribute(group, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, d, path, where + "@");
    } else if (const auto* u = std::get_if<std::uint64_t>(&value)) {
      write_scalar_attribute(group, name, H5T_STD_U64LE, H5T_NATIVE_UINT64, u, path, where + "@");
    } else if (const auto* s = std::get_if<std::string>(&value)) {
      write_string_attribute(group, name, *s, path, where + "@");
    } else if (const auto* vd = std::get_if<std::vector<double>>(&value)) {
      write_array(group, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, vd->size(), 1, vd->data(), entry.units,
                  entry.description, checksums, path, where);
    } else if (const auto* vu = std::get_if<std::vector<std::uint64_t>>(&value)) {
      write_array(group, name, H5T_STD_U64LE, H5T_NATIVE_UINT64, vu->size(), 1, vu->data(), entry.units,
                  entry.description, checksums, path, where);
    } else if (const auto* v32 = std::get_if<std::vector<std::uint32_t>>(&value)) {
      write_array(group, name, H5T_STD_U32LE, H5T_NATIVE_UINT32, v32->size(), 1, v32->data(), entry.units,
                  entry.description, checksums, path, where);
    } else if (const auto* v8 = std::get_if<std::vector<std::uint8_t>>(&value)) {
      write_array(group, name, H5T_STD_U8LE, H5T_NATIVE_UINT8, v8->size(), 1, v8->data(), entry.units,
                  entry.description, checksums, path, where);
    } else if (const auto* v3 = std::get_if<std::vector<Vec3>>(&value)) {
      write_array(group, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v3->size(), 3, v3->data(), entry.units,
                  entry.description, checksums, path, where);
    }
  }
}

Hid open_or_create_group(hid_t parent, const std::string& name, const std::string& path, const std::string& where) {
  const htri_t exists = H5Lexists(parent, name.c_str(), H5P_DEFAULT);
  if (exists < 0) fail(path, "H5Lexists(" + where + name + ")");
  if (exists > 0)
    return make(H5Gopen2(parent, name.c_str(), H5P_DEFAULT), H5Gclose, path, "H5Gopen2(" + where + name + ")");
  return make(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose, path,
              "H5Gcreate2(" + where + name + ")");
}

std::string read_string_attribute(hid_t obj, const std::string& name, const std::string& path,
                                  const std::string& where) {
  Hid attr = make(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose, path, "H5Aopen(" + where + name + ")");
  Hid file_type = make(H5Aget_type(attr.get()), H5Tclose, path, "H5Aget_type(" + where + name + ")");
  if (H5Tget_class(file_type.get()) != H5T_STRING || H5Tis_variable_str(file_type.get()) <= 0)
    throw std::runtime_error("RunWriter: " + path + ": " + where + name + " is not a variable-length string");
  Hid type = utf8_string_type(path);
  char* data = nullptr;
  check(H5Aread(attr.get(), type.get(), &data), path, "H5Aread(" + where + name + ")");
  std::string text = data != nullptr ? data : "";
  H5free_memory(data);
  return text;
}

template <class T>
T read_scalar_attribute(hid_t obj, const std::string& name, hid_t mem_type, const std::string& path,
                        const std::string& where) {
  Hid attr = make(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose, path, "H5Aopen(" + where + name + ")");
  T value{};
  check(H5Aread(attr.get(), mem_type, &value), path, "H5Aread(" + where + name + ")");
  return value;
}

bool has_link(hid_t group, const std::string& name, const std::string& path) {
  const htri_t exists = H5Lexists(group, name.c_str(), H5P_DEFAULT);
  if (exists < 0) fail(path, "H5Lexists(" + name + ")");
  return exists > 0;
}


hsize_t dataset_length(hid_t ds, const std::string& path, const std::string& what) {
  Hid space = make(H5Dget_space(ds), H5Sclose, path, "H5Dget_space(" + what + ")");
  std::array<hsize_t, 2> dims{};
  if (H5Sget_simple_extent_ndims(space.get()) < 1) return 0;
  if (H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0) fail(path, "H5Sget_simple_extent_dims(" + what + ")");
  return dims[0];
}

template <class T>
std::vector<T> read_dataset(hid_t ds, hid_t mem_type, std::size_t elements, const std::string& path,
                            const std::string& what) {
  std::vector<T> data(elements);
  if (elements > 0) check(H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), path, "H5Dread(" + what + ")");
  return data;
}

// The first `rows` rows of 1-D dataset `name` of `group`.
template <class T>
std::vector<T> read_prefix(hid_t group, const std::string& name, hid_t mem_type, hsize_t rows, const std::string& path,
                           const std::string& where) {
  Hid ds = make(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, path, "H5Dopen2(" + where + name + ")");
  if (dataset_length(ds.get(), path, where + name) < rows)
    throw std::runtime_error("RunWriter: " + path + ": " + where + name + " is shorter than the checkpoint says");
  std::vector<T> data(rows);
  if (rows == 0) return data;
  Hid file_space = make(H5Dget_space(ds.get()), H5Sclose, path, "H5Dget_space");
  const hsize_t start = 0;
  check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &start, nullptr, &rows, nullptr), path,
        "H5Sselect_hyperslab(" + where + name + ")");
  Hid mem_space = make(H5Screate_simple(1, &rows, nullptr), H5Sclose, path, "H5Screate_simple");
  check(H5Dread(ds.get(), mem_type, mem_space.get(), file_space.get(), H5P_DEFAULT, data.data()), path,
        "H5Dread(" + where + name + ")");
  return data;
}

// A group written by write_record, read back without knowing its names.
StateRecord read_record(hid_t group, const std::string& path, const std::string& where) {
  StateRecord r;
  H5O_info_t info{};
  check(H5Oget_info2(group, &info, H5O_INFO_NUM_ATTRS), path, "H5Oget_info2(" + where + ")");
  for (hsize_t k = 0; k < info.num_attrs; ++k) {
    Hid attr = make(H5Aopen_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, k, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                    path, "H5Aopen_by_idx(" + where + ")");
    const ssize_t length = H5Aget_name(attr.get(), 0, nullptr);
    if (length < 0) fail(path, "H5Aget_name(" + where + ")");
    std::string name(static_cast<std::size_t>(length) + 1, '\0');
    if (H5Aget_name(attr.get(), name.size(), name.data()) < 0) fail(path, "H5Aget_name(" + where + ")");
    name.resize(static_cast<std::size_t>(length));
    Hid type = make(H5Aget_type(attr.get()), H5Tclose, path, "H5Aget_type(" + where + name + ")");
    switch (H5Tget_class(type.get())) {
      case H5T_FLOAT:
        r.set(name, read_scalar_attribute<double>(group, name, H5T_NATIVE_DOUBLE, path, where + "@"));
        break;
      case H5T_INTEGER:
        r.set(name, read_scalar_attribute<std::uint64_t>(group, name, H5T_NATIVE_UINT64, path, where + "@"));
        break;
      case H5T_STRING:
        r.set(name, read_string_attribute(group, name, path, where + "@"));
        break;
      default:
        throw std::runtime_error("RunWriter: " + path + ": " + where + "@" + name + " has an unexpected type");
    }
  }
  for (const std::string& name : link_names(group, path, where)) {
    const std::string what = where + name;
    Hid ds = make(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, path, "H5Dopen2(" + what + ")");
    Hid space = make(H5Dget_space(ds.get()), H5Sclose, path, "H5Dget_space(" + what + ")");
    Hid type = make(H5Dget_type(ds.get()), H5Tclose, path, "H5Dget_type(" + what + ")");
    const int rank = H5Sget_simple_extent_ndims(space.get());
    std::array<hsize_t, 2> dims{};
    if (rank < 1 || rank > 2 || H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0 ||
        (rank == 2 && dims[1] != 3))
      throw std::runtime_error("RunWriter: " + path + ": " + what + " has an unexpected shape");
    const auto rows = static_cast<std::size_t>(dims[0]);
    const H5T_class_t type_class = H5Tget_class(type.get());
    const std::size_t size = H5Tget_size(type.get());
    if (type_class == H5T_FLOAT && rank == 2) {
      std::vector<Vec3> v(rows);
      if (rows > 0)
        check(H5Dread(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), path, "H5Dread(" + what + ")");
      r.set(name, std::move(v));
    } else if (rank == 1 && type_class == H5T_FLOAT) {
      r.set(name, read_dataset<double>(ds.get(), H5T_NATIVE_DOUBLE, rows, path, what));
    } else if (rank == 1 && type_class == H5T_INTEGER && size == 8) {
      r.set(name, read_dataset<std::uint64_t>(ds.get(), H5T_NATIVE_UINT64, rows, path, what));
    } else if (rank == 1 && type_class == H5T_INTEGER && size == 4) {
      r.set(name, read_dataset<std::uint32_t>(ds.get(), H5T_NATIVE_UINT32, rows, path, what));
    } else if (rank == 1 && type_class == H5T_INTEGER && size == 1) {
      r.set(name, read_dataset<std::uint8_t>(ds.get(), H5T_NATIVE_UINT8, rows, path, what));
    } else {
      throw std::runtime_error("RunWriter: " + path + ": " + what + " has an unexpected type");
    }
  }
  return r;
}

void check_snapshot_extras(const SnapshotExtras& e, std::size_t n) {
  if (e.diameter_m.size() != n || e.kinetic_energy_j.size() != n || e.bond_count.size() != n)
    throw std::invalid_argument("RunWriter: write_snapshot needs " + std::to_string(n) +
                                " diameters, kinetic energies and bond counts, got " +
                                std::to_string(e.diameter_m.size()) + ", " + std::to_string(e.kinetic_energy_j.size()) +
                                ", " + std::to_string(e.bond_count.size()));
  if (!e.angular_velocity_rad_per_s.empty() && e.angular_velocity_rad_per_s.size() != n)
    throw std::invalid_argument("RunWriter: write_snapshot needs " + std::to_string(n) +
                                " angular velocities or none, got " +
                                std::to_string(e.angular_velocity_rad_per_s.size()));
  for (const auto& [i, j] : e.bonds)
    if (i >= n || j >= n)
      throw std::invalid_argument("RunWriter: write_snapshot: bond (" + std::to_string(i) + ", " + std::to_string(j) +
                                  ") names a particle >= N = " + std::to_string(n));
}

// The snapshot's datasets beyond the state (docs/output.md, "/snapshots").
void write_snapshot_extras(hid_t group, const SnapshotExtras& e, std::size_t n, const std::string& path,
                           const std::string& where, bool checksums) {
  const std::array<hsize_t, 1> dims1 = {n};
  std::vector<std::uint32_t> ids(n);
  for (std::size_t k = 0; k < n; ++k) ids[k] = static_cast<std::uint32_t>(k);
  write_fixed(group, "id", H5T_STD_U32LE, H5T_NATIVE_UINT32, dims1, ids.data(), "1",
              "particle id of each row (0 .. N-1): the vertex list of the XDMF sidecar", path, where, checksums);
  write_fixed(group, "diameter", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims1, e.diameter_m.data(), "m",
              "particle diameter in id order", path, where, checksums);
  write_fixed(group, "kinetic_energy", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims1, e.kinetic_energy_j.data(), "J",
              "translational kinetic energy m v^2 / 2 of each particle in id order", path, where, checksums);
  write_fixed(group, "bond_count", H5T_STD_I32LE, H5T_NATIVE_INT32, dims1, e.bond_count.data(), "1",
              "JKR bonds each particle holds (0 for bed particles) in id order", path, where, checksums);
  const std::array<hsize_t, 2> dims_bonds = {e.bonds.size(), 2};
  write_fixed(group, "bonds", H5T_STD_U32LE, H5T_NATIVE_UINT32, dims_bonds, e.bonds.data(), "1",
              "the JKR bonds at the snapshot: particle id pairs (i, j), i < j", path, where, checksums);
  if (!e.angular_velocity_rad_per_s.empty()) {  // a rotating system only (docs/output.md)
    static_assert(sizeof(Vec3) == 3 * sizeof(double) && std::is_standard_layout_v<Vec3>);
    const std::array<hsize_t, 2> dims3 = {n, 3};
    write_fixed(group, "angular_velocity", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims3,
                e.angular_velocity_rad_per_s.data(), "rad/s", "particle angular velocities (x, y, z) in id order",
                path, where, checksums);
  }
}

}  // namespace

struct RunWriter::Impl {
  std::string path;
  std::uint64_t n_particles = 0;
  std::vector<SeriesColumn> columns;
  WriterOptions options;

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
  Hid checkpoint_group;  // created by the first checkpoint
  int latest_slot = -1;  // slot of /checkpoint holding the latest complete checkpoint

  // Throws OutOfSpaceError unless a write of `bytes` raw bytes (plus HDF5's overhead) fits
  // on the file system and under RLIMIT_FSIZE. Called before anything that can grow the file.
  void require_space(std::uint64_t bytes, const char* what) const {
    // Test hook (tests/test_restart.cpp): let HDF5 itself run into the full disk, to test what
    // happens when this estimate is wrong or another process fills the disk meanwhile.
    static const bool skip = std::getenv("DEM_TEST_SKIP_SPACE_CHECK") != nullptr;
    if (skip) return;
    const std::uint64_t need = 2 * bytes + kSpaceReserve;
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    if (dir.empty()) dir = ".";
    struct statvfs fs {};
    if (statvfs(dir.c_str(), &fs) == 0) {
      const std::uint64_t available = static_cast<std::uint64_t>(fs.f_bavail) * fs.f_frsize;
      if (available < need) {
        throw OutOfSpaceError("RunWriter: " + path + ": no space left for " + what + ": " +
                              std::to_string(available / 1024) + " kB free on the file system, " +
                              std::to_string(need / 1024) + " kB needed");
      }
    }
    struct rlimit limit {};
    if (getrlimit(RLIMIT_FSIZE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
      struct stat st {};
      const std::uint64_t size = ::stat(path.c_str(), &st) == 0 ? static_cast<std::uint64_t>(st.st_size) : 0;
      if (size + need > limit.rlim_cur) {
        throw OutOfSpaceError("RunWriter: " + path + ": no space left for " + what + ": the file size limit " +
                              "(RLIMIT_FSIZE, ulimit -f) is " + std::to_string(limit.rlim_cur / 1024) +
                              " kB, the file has " + std::to_string(size / 1024) + " kB and " +
                              std::to_string(need / 1024) + " kB more are needed");
      }
    }
  }
  std::uint64_t pending_bytes() const {
    return pending_samples.size() * sizeof(double) + pending_events.size() * 33;
  }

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
    if (pending_bytes() > 0) require_space(pending_bytes(), "the next samples");
    write_pending();
    flush_file();
  }

  // Closes every identifier, the file last. Returns false if any close failed.
  bool close_all() noexcept {
    bool ok = true;
    for (Hid& ds : series) ok = ds.reset() >= 0 && ok;
    for (Hid& ds : events) ok = ds.reset() >= 0 && ok;
    ok = snapshots_group.reset() >= 0 && ok;
    ok = checkpoint_group.reset() >= 0 && ok;
    ok = events_group.reset() >= 0 && ok;
    ok = series_group.reset() >= 0 && ok;
    ok = root.reset() >= 0 && ok;
    ok = file.reset() >= 0 && ok;
    return ok;
  }
};

RunWriter::RunWriter(const std::string& path, const RunMetadata& meta,
                     std::vector<SeriesColumn> columns, const WriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  validate_column_names(columns);
  Impl& w = *impl_;
  w.path = path;
  w.options = options;
  w.n_particles = meta.n_particles;
  w.columns = std::move(columns);

  silence_hdf5_errors();
  w.require_space(meta.scene_toml.size() + 65536, "a new file");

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
    Hid ds = create_extendible(w.series_group.get(), c.name, H5T_IEEE_F64LE, kSeriesChunk,
                               w.options.checksums, path, "/series/");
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
    w.events[k] = create_extendible(w.events_group.get(), c.name, c.file_type, kEventsChunk,
                                    w.options.checksums, path, "/events/");
    write_units(w.events[k].get(), c.units, c.description, path,
                std::string("/events/") + c.name + "/");
  }

  w.flush_file();
}

RunWriter::RunWriter(const std::string& path, std::vector<SeriesColumn> columns, const ResumePoint& at,
                     const WriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  validate_column_names(columns);
  Impl& w = *impl_;
  w.path = path;
  w.options = options;
  w.columns = std::move(columns);
  silence_hdf5_errors();
  w.require_space(at.scene_toml ? at.scene_toml->size() : 0, "resuming the run");

  Hid fapl = make(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, path, "H5Pcreate(file access)");
  check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18), path, "H5Pset_libver_bounds");
  w.file = make(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()), H5Fclose, path, "H5Fopen (open for resuming)");
  w.root = make(H5Gopen2(w.file.get(), "/", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/)");
  w.n_particles = read_scalar_attribute<std::uint64_t>(w.root.get(), "n_particles", H5T_NATIVE_UINT64, path, "/@");

  // Everything after the checkpoint goes: a killed run may have written samples, events and
  // snapshots after it.
  w.series_group = make(H5Gopen2(w.file.get(), "series", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/series)");
  for (const SeriesColumn& c : w.columns) {
    const std::string what = "/series/" + c.name;
    Hid ds = make(H5Dopen2(w.series_group.get(), c.name.c_str(), H5P_DEFAULT), H5Dclose, path, "H5Dopen2(" + what + ")");
    if (dataset_length(ds.get(), path, what) < at.samples)
      throw std::runtime_error("RunWriter: " + path + ": " + what + " is shorter than the checkpoint says");
    const hsize_t n = at.samples;
    check(H5Dset_extent(ds.get(), &n), path, "H5Dset_extent(" + what + ")");
    w.series.push_back(std::move(ds));
  }
  w.events_group = make(H5Gopen2(w.file.get(), "events", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/events)");
  for (std::size_t k = 0; k < kEventNames.size(); ++k) {
    const std::string what = std::string("/events/") + kEventNames[k];
    w.events[k] = make(H5Dopen2(w.events_group.get(), kEventNames[k], H5P_DEFAULT), H5Dclose, path, "H5Dopen2(" + what + ")");
    if (dataset_length(w.events[k].get(), path, what) < at.events)
      throw std::runtime_error("RunWriter: " + path + ": " + what + " is shorter than the checkpoint says");
    const hsize_t n = at.events;
    check(H5Dset_extent(w.events[k].get(), &n), path, "H5Dset_extent(" + what + ")");
  }
  if (has_link(w.root.get(), "snapshots", path)) {
    w.snapshots_group = make(H5Gopen2(w.file.get(), "snapshots", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/snapshots)");
    for (const std::string& name : link_names(w.snapshots_group.get(), path, "/snapshots/")) {
      std::size_t index = 0;
      const bool numbered = !name.empty() && name.find_first_not_of("0123456789") == std::string::npos;
      if (numbered) index = std::stoul(name);
      if (!numbered || index >= at.snapshots)
        check(H5Ldelete(w.snapshots_group.get(), name.c_str(), H5P_DEFAULT), path, "H5Ldelete(/snapshots/" + name + ")");
    }
  }
  w.snapshot_count = at.snapshots;
  if (has_link(w.root.get(), "checkpoint", path)) {
    w.checkpoint_group = make(H5Gopen2(w.file.get(), "checkpoint", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/checkpoint)");
    if (H5Aexists(w.checkpoint_group.get(), "latest") > 0)
      w.latest_slot = read_scalar_attribute<int>(w.checkpoint_group.get(), "latest", H5T_NATIVE_INT, path, "/checkpoint/@");
  }
  w.written_samples = at.samples;
  w.written_events = at.events;

  const int complete = 0;
  write_scalar_attribute(w.root.get(), "complete", H5T_STD_I32LE, H5T_NATIVE_INT, &complete, path, "/@");
  if (at.scene_toml) write_string_attribute(w.root.get(), "scene", *at.scene_toml, path, "/@");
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
  write_snapshot_with(t_s, position_m, velocity_m_per_s, type, nullptr);
}

void RunWriter::write_snapshot(double t_s, std::span<const Vec3> position_m, std::span<const Vec3> velocity_m_per_s,
                               std::span<const std::int32_t> type, const SnapshotExtras& extras) {
  write_snapshot_with(t_s, position_m, velocity_m_per_s, type, &extras);
}

void RunWriter::write_snapshot_with(double t_s, std::span<const Vec3> position_m,
                                    std::span<const Vec3> velocity_m_per_s,
                                    std::span<const std::int32_t> type, const SnapshotExtras* extras) {
  Impl& w = *impl_;
  w.require_open("write_snapshot");
  const std::size_t n = position_m.size();
  if (velocity_m_per_s.size() != n || type.size() != n || n != w.n_particles) {
    throw std::invalid_argument(
        "RunWriter: write_snapshot needs n_particles = " + std::to_string(w.n_particles) +
        " entries each, got position " + std::to_string(n) + ", velocity " +
        std::to_string(velocity_m_per_s.size()) + ", type " + std::to_string(type.size()));
  }
  if (extras) check_snapshot_extras(*extras, n);
  const std::uint64_t extra_bytes = extras ? n * (2 * sizeof(double) + 2 * sizeof(std::int32_t)) +
                                                 extras->bonds.size() * 2 * sizeof(std::uint32_t) +
                                                 extras->angular_velocity_rad_per_s.size() * sizeof(Vec3)
                                           : 0;
  w.require_space(w.pending_bytes() + n * (6 * sizeof(double) + sizeof(std::int32_t)) + extra_bytes + 65536,
                  "a snapshot");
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
              "particle centre positions (x, y, z) in id order", w.path, where, w.options.checksums);
  for (std::size_t k = 0; k < n; ++k) {
    xyz[3 * k] = velocity_m_per_s[k].x;
    xyz[3 * k + 1] = velocity_m_per_s[k].y;
    xyz[3 * k + 2] = velocity_m_per_s[k].z;
  }
  write_fixed(group.get(), "velocity", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, dims3, xyz.data(),
              "m/s", "particle velocities (x, y, z) in id order", w.path, where, w.options.checksums);
  const std::array<hsize_t, 1> dims1 = {n};
  write_fixed(group.get(), "type", H5T_STD_I32LE, H5T_NATIVE_INT32, dims1, type.data(), "1",
              "material index of each particle in id order", w.path, where, w.options.checksums);
  if (extras) write_snapshot_extras(group.get(), *extras, n, w.path, where, w.options.checksums);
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
  w.require_space(w.pending_bytes() + 4096, "an attribute");
  write_scalar_attribute(w.root.get(), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value, w.path,
                         "/@");
  w.flush();
}

void RunWriter::write_checkpoint(const Checkpoint& checkpoint) {
  Impl& w = *impl_;
  w.require_open("write_checkpoint");
  w.require_space(w.pending_bytes() + record_bytes(checkpoint.run) + record_bytes(checkpoint.system) +
                      record_bytes(checkpoint.integrator),
                  "a checkpoint");
  w.write_pending();
  if (!w.checkpoint_group.valid()) {
    w.checkpoint_group = open_or_create_group(w.file.get(), "checkpoint", w.path, "/");
    write_string_attribute(w.checkpoint_group.get(), "description",
                           "the state to resume the run from (dem run --resume); slot 'latest' is the last "
                           "complete checkpoint",
                           w.path, "/checkpoint/@");
  }
  const int slot = w.latest_slot == 0 ? 1 : 0;
  const std::string slot_name = std::to_string(slot);
  const std::string where = "/checkpoint/" + slot_name + "/";
  {
    Hid group = open_or_create_group(w.checkpoint_group.get(), slot_name, w.path, "/checkpoint/");
    const std::pair<const char*, const StateRecord*> parts[] = {
        {"run", &checkpoint.run}, {"system", &checkpoint.system}, {"integrator", &checkpoint.integrator}};
    for (const auto& [name, record] : parts) {
      Hid part = open_or_create_group(group.get(), name, w.path, where);
      write_record(part.get(), *record, w.options.checksums, w.path, where + name + "/");
    }
  }
  w.flush_file();  // the slot is complete on disk before it becomes the latest
  write_scalar_attribute(w.checkpoint_group.get(), "latest", H5T_STD_I32LE, H5T_NATIVE_INT, &slot, w.path,
                         "/checkpoint/@");
  w.flush_file();
  w.latest_slot = slot;
}

void RunWriter::flush() {
  impl_->require_open("flush");
  impl_->flush();
}

void RunWriter::finish() {
  Impl& w = *impl_;
  w.require_open("finish");
  w.require_space(w.pending_bytes(), "closing the file");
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

RunFile read_run_file(const std::string& path) {
  silence_hdf5_errors();
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": no such file");
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 < 0) fail(path, "H5Fis_hdf5");  // e.g. locked: a writer still has it open
  if (is_hdf5 == 0) throw std::runtime_error(path + ": not an HDF5 file");
  Hid file = make(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, path, "H5Fopen (read)");
  Hid root = make(H5Gopen2(file.get(), "/", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/)");
  RunFile f;
  f.scene_toml = read_string_attribute(root.get(), "scene", path, "/@");
  f.complete = read_scalar_attribute<int>(root.get(), "complete", H5T_NATIVE_INT, path, "/@");
  Hid series = make(H5Gopen2(file.get(), "series", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/series)");
  {
    Hid t = make(H5Dopen2(series.get(), "t", H5P_DEFAULT), H5Dclose, path, "H5Dopen2(/series/t)");
    f.series_length = dataset_length(t.get(), path, "/series/t");
  }
  hsize_t events = 0;
  Hid events_group = make(H5Gopen2(file.get(), "events", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/events)");
  Hid group;
  if (has_link(root.get(), "checkpoint", path))
    group = make(H5Gopen2(file.get(), "checkpoint", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/checkpoint)");
  if (group.valid() && H5Aexists(group.get(), "latest") > 0) {
    const int slot = read_scalar_attribute<int>(group.get(), "latest", H5T_NATIVE_INT, path, "/checkpoint/@");
    const std::string where = "/checkpoint/" + std::to_string(slot) + "/";
    Hid slot_group = make(H5Gopen2(group.get(), std::to_string(slot).c_str(), H5P_DEFAULT), H5Gclose, path,
                          "H5Gopen2(" + where + ")");
    Checkpoint c;
    const std::pair<const char*, StateRecord*> parts[] = {
        {"run", &c.run}, {"system", &c.system}, {"integrator", &c.integrator}};
    for (const auto& [name, record] : parts) {
      Hid part = make(H5Gopen2(slot_group.get(), name, H5P_DEFAULT), H5Gclose, path, "H5Gopen2(" + where + name + ")");
      *record = read_record(part.get(), path, where + name + "/");
    }
    try {
      if (c.run.count("samples") > f.series_length)
        throw std::runtime_error("/series holds fewer samples than the checkpoint");
      events = c.system.has("event_count") ? c.system.count("event_count") : 0;
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(path + ": " + e.what());
    }
    f.checkpoint = std::move(c);
  }  // without a checkpoint the run starts again from t = 0: no events are kept
  const auto t = read_prefix<double>(events_group.get(), "t", H5T_NATIVE_DOUBLE, events, path, "/events/");
  const auto i = read_prefix<std::uint32_t>(events_group.get(), "i", H5T_NATIVE_UINT32, events, path, "/events/");
  const auto j = read_prefix<std::uint32_t>(events_group.get(), "j", H5T_NATIVE_UINT32, events, path, "/events/");
  const auto kind = read_prefix<std::uint8_t>(events_group.get(), "kind", H5T_NATIVE_UINT8, events, path, "/events/");
  const auto overlap = read_prefix<double>(events_group.get(), "overlap", H5T_NATIVE_DOUBLE, events, path, "/events/");
  const auto nv =
      read_prefix<double>(events_group.get(), "normal_velocity", H5T_NATIVE_DOUBLE, events, path, "/events/");
  f.events.resize(events);
  for (std::size_t k = 0; k < events; ++k) {
    graph::BondEvent& e = f.events[k];
    e.time_s = t[k];
    e.i = i[k];
    e.j = j[k];
    e.kind = static_cast<graph::BondEventKind>(kind[k]);
    e.overlap_m = overlap[k];
    e.normal_velocity_m_per_s = nv[k];
  }
  return f;
}

void verify_run_file(const std::string& path) {
  read_run_file(path);  // the root attributes, /series/t, the latest checkpoint, /events
  Hid file = make(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, path, "H5Fopen (read)");
  // Reads every dataset of a group whole; returns the common first dimension (or throws).
  // `own_length`: a dataset exempt from the common length (a snapshot's bonds, M rows).
  auto read_group = [&](hid_t group, const std::string& where, bool same_length, const char* own_length = "") {
    std::optional<hsize_t> length;
    for (const std::string& name : link_names(group, path, where)) {
      const std::string what = where + name;
      Hid ds = make(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, path, "H5Dopen2(" + what + ")");
      Hid space = make(H5Dget_space(ds.get()), H5Sclose, path, "H5Dget_space(" + what + ")");
      const hssize_t elements = H5Sget_simple_extent_npoints(space.get());
      if (elements < 0) fail(path, "H5Sget_simple_extent_npoints(" + what + ")");
      const hsize_t n = dataset_length(ds.get(), path, what);
      if (name != own_length) {
        if (same_length && length && n != *length)
          throw std::runtime_error(path + ": the datasets of " + where + " differ in length");
        length = n;
      }
      Hid type = make(H5Dget_type(ds.get()), H5Tclose, path, "H5Dget_type(" + what + ")");
      Hid native = make(H5Tget_native_type(type.get(), H5T_DIR_ASCEND), H5Tclose, path, "H5Tget_native_type");
      std::vector<unsigned char> bytes(static_cast<std::size_t>(elements) * H5Tget_size(native.get()));
      if (elements > 0)
        check(H5Dread(ds.get(), native.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()), path, "H5Dread(" + what + ")");
    }
  };
  for (const char* name : {"series", "events"}) {
    Hid group = make(H5Gopen2(file.get(), name, H5P_DEFAULT), H5Gclose, path, std::string("H5Gopen2(/") + name + ")");
    read_group(group.get(), std::string("/") + name + "/", true);
  }
  if (has_link(file.get(), "snapshots", path)) {
    Hid snapshots = make(H5Gopen2(file.get(), "snapshots", H5P_DEFAULT), H5Gclose, path, "H5Gopen2(/snapshots)");
    for (const std::string& name : link_names(snapshots.get(), path, "/snapshots/")) {
      const std::string where = "/snapshots/" + name + "/";
      Hid s = make(H5Gopen2(snapshots.get(), name.c_str(), H5P_DEFAULT), H5Gclose, path, "H5Gopen2(" + where + ")");
      read_scalar_attribute<double>(s.get(), "t", H5T_NATIVE_DOUBLE, path, where + "@");
      read_group(s.get(), where, true, "bonds");
    }
  }
}

std::size_t RunWriter::sample_count() const {
  return impl_->written_samples + impl_->pending_sample_rows;
}

std::size_t RunWriter::event_count() const {
  return impl_->written_events + impl_->pending_events.size();
}

std::optional<std::string> read_problem_in_child(const std::string& path, bool whole) {
  int fds[2];
  if (::pipe(fds) != 0) return "it could not be checked (pipe: " + std::string(std::strerror(errno)) + ")";
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return "it could not be checked (fork: " + std::string(std::strerror(errno)) + ")";
  }
  if (child == 0) {
    ::close(fds[0]);
    int status = 0;
    try {
      if (whole)
        verify_run_file(path);
      else
        read_run_file(path);
    } catch (const std::exception& e) {
      const std::string message = e.what();
      [[maybe_unused]] const ssize_t written = ::write(fds[1], message.data(), message.size());
      status = 1;
    }
    std::_Exit(status);  // no atexit handlers: HDF5's own can crash on a damaged file
  }
  ::close(fds[1]);
  std::string message;
  char buffer[512];
  ssize_t n = 0;
  while ((n = ::read(fds[0], buffer, sizeof buffer)) > 0 || (n < 0 && errno == EINTR))
    if (n > 0) message.append(buffer, static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0)
    if (errno != EINTR) return "it could not be checked (waitpid: " + std::string(std::strerror(errno)) + ")";
  if (WIFSIGNALED(status)) return "reading it crashed HDF5 (signal " + std::to_string(WTERMSIG(status)) + ")";
  if (WEXITSTATUS(status) != 0) return message.empty() ? std::string("it does not read") : message;
  return std::nullopt;
}

}  // namespace dem
