// Reading a run file's snapshots with the HDF5 C API (layout: docs/output.md).
#include "dem/io/snapshot_file.hpp"
#include "hdf5_handle.hpp"

#include <hdf5.h>

#include <filesystem>
#include <type_traits>
#include <utility>

namespace dem {
namespace {

using Handle = Hdf5Handle;

// The innermost message of the HDF5 error stack (the cause); clears the stack.
std::string hdf5_cause() {
  std::string cause = "no HDF5 error reported";
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_DOWNWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        *static_cast<std::string*>(data) = e->desc != nullptr ? e->desc : "";
        return 0;
      },
      &cause);
  H5Eclear2(H5E_DEFAULT);
  return cause;
}

}  // namespace

struct SnapshotFile::Impl {
  std::string path;
  hid_t file = H5I_INVALID_HID;
  std::uint64_t n_particles = 0;

  [[noreturn]] void fail(const std::string& what) const { throw SnapshotFileError(path + ": " + what); }

  Handle open(hid_t id, Handle::Closer closer, const std::string& what) const {
    if (id < 0) fail("cannot read " + what + " (" + hdf5_cause() + ")");
    return Handle(id, closer);
  }

  bool has(hid_t group, const std::string& name) const {
    const htri_t exists = H5Lexists(group, name.c_str(), H5P_DEFAULT);
    if (exists < 0) fail("cannot read " + name + " (" + hdf5_cause() + ")");
    return exists > 0;
  }

  double time_of(hid_t group, const std::string& where) const {
    if (H5Aexists(group, "t") <= 0) fail(where + " has no attribute t");
    Handle attr = open(H5Aopen(group, "t", H5P_DEFAULT), H5Aclose, where + "@t");
    double t = 0.0;
    if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &t) < 0) fail("cannot read " + where + "@t (" + hdf5_cause() + ")");
    return t;
  }

  // The dimensions of dataset `name` in `group`.
  std::vector<hsize_t> dims_of(hid_t group, const std::string& name, const std::string& where) const {
    Handle ds = open(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, where + name);
    Handle space = open(H5Dget_space(ds.get()), H5Sclose, where + name);
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 0) fail("cannot read " + where + name);
    std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
    if (rank > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
    return dims;
  }

  // Dataset `name` of `group`, which must have the shape rows x cols (cols 0: 1-D), read
  // whole into `out` (elements of `cols` or 1 values each).
  template <class T>
  void read_into(hid_t group, const std::string& name, hid_t mem_type, hsize_t rows, hsize_t cols,
                 const std::string& where, std::vector<T>& out) const {
    if (!has(group, name)) fail(where + name + " is missing");
    const std::vector<hsize_t> dims = dims_of(group, name, where);
    const bool fits = cols == 0 ? dims.size() == 1 && dims[0] == rows
                                : dims.size() == 2 && dims[0] == rows && dims[1] == cols;
    if (!fits)
      fail(where + name + " should be " + std::to_string(rows) + (cols ? " x " + std::to_string(cols) : "") +
           " values");
    out.resize(rows);
    if (rows == 0) return;
    Handle ds = open(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, where + name);
    if (H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
      fail("cannot read " + where + name + " (" + hdf5_cause() + ")");
  }
};

SnapshotFile::SnapshotFile(const std::string& path) : impl_(std::make_unique<Impl>()) {
  Impl& f = *impl_;
  f.path = path;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors come back as exceptions
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) f.fail("no such file");
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 == 0) f.fail("not an HDF5 file (not a dem run file)");
  if (is_hdf5 < 0) f.fail("cannot open it (" + hdf5_cause() + "; is a dem run still writing it?)");
  f.file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f.file < 0) f.fail("cannot open it (" + hdf5_cause() + "; is a dem run still writing it?)");
  for (const char* name : {"n_particles", "scene"})
    if (H5Aexists(f.file, name) <= 0) {
      H5Fclose(f.file);
      f.fail(std::string("not a dem run file (no root attribute '") + name + "')");
    }
  Handle attr = f.open(H5Aopen(f.file, "n_particles", H5P_DEFAULT), H5Aclose, "/@n_particles");
  if (H5Aread(attr.get(), H5T_NATIVE_UINT64, &f.n_particles) < 0) {
    H5Fclose(f.file);
    f.fail("cannot read /@n_particles");
  }
}

SnapshotFile::~SnapshotFile() {
  if (impl_ && impl_->file >= 0) H5Fclose(impl_->file);
}

std::uint64_t SnapshotFile::n_particles() const { return impl_->n_particles; }

std::string SnapshotFile::scene_toml() const {
  const Impl& f = *impl_;
  Handle attr = f.open(H5Aopen(f.file, "scene", H5P_DEFAULT), H5Aclose, "/@scene");
  Handle type = f.open(H5Tcopy(H5T_C_S1), H5Tclose, "a string type");
  H5Tset_size(type.get(), H5T_VARIABLE);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  char* text = nullptr;
  if (H5Aread(attr.get(), type.get(), &text) < 0) f.fail("cannot read /@scene (" + hdf5_cause() + ")");
  std::string scene = text != nullptr ? text : "";
  H5free_memory(text);
  return scene;
}

SnapshotIndex SnapshotFile::index(std::uint64_t limit) const {
  const Impl& f = *impl_;
  SnapshotIndex index;
  index.n_particles = f.n_particles;
  if (!f.has(f.file, "snapshots")) return index;
  Handle group = f.open(H5Gopen2(f.file, "snapshots", H5P_DEFAULT), H5Gclose, "/snapshots");
  H5G_info_t info{};
  if (H5Gget_info(group.get(), &info) < 0) f.fail("cannot read /snapshots (" + hdf5_cause() + ")");
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    const ssize_t length =
        H5Lget_name_by_idx(group.get(), ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (length < 0) f.fail("cannot read /snapshots (" + hdf5_cause() + ")");
    std::string name(static_cast<std::size_t>(length) + 1, '\0');
    H5Lget_name_by_idx(group.get(), ".", H5_INDEX_NAME, H5_ITER_INC, k, name.data(), name.size(), H5P_DEFAULT);
    name.resize(static_cast<std::size_t>(length));
    const bool numbered = !name.empty() && name.find_first_not_of("0123456789") == std::string::npos;
    if (!numbered || std::stoull(name) >= limit) continue;
    const std::string where = "/snapshots/" + name + "/";
    Handle snapshot = f.open(H5Gopen2(group.get(), name.c_str(), H5P_DEFAULT), H5Gclose, where);
    SnapshotEntry entry;
    entry.name = name;
    entry.t_s = f.time_of(snapshot.get(), where);
    entry.full = f.has(snapshot.get(), "id") && f.has(snapshot.get(), "bonds");
    if (entry.full) {
      const std::vector<hsize_t> dims = f.dims_of(snapshot.get(), "bonds", where);
      if (dims.size() != 2 || dims[1] != 2) f.fail(where + "bonds should be M x 2 values");
      entry.bond_rows = dims[0];
    }
    entry.angular_velocity = f.has(snapshot.get(), "angular_velocity");
    index.entries.push_back(std::move(entry));
  }
  return index;
}

SnapshotData SnapshotFile::read(const SnapshotEntry& entry) const {
  const Impl& f = *impl_;
  const std::string where = "/snapshots/" + entry.name + "/";
  Handle group = f.open(H5Gopen2(f.file, where.c_str(), H5P_DEFAULT), H5Gclose, where);
  static_assert(sizeof(Vec3) == 3 * sizeof(double) && std::is_standard_layout_v<Vec3>);
  const hsize_t n = f.n_particles;
  SnapshotData d;
  d.t_s = f.time_of(group.get(), where);
  f.read_into(group.get(), "position", H5T_NATIVE_DOUBLE, n, 3, where, d.position_m);
  f.read_into(group.get(), "velocity", H5T_NATIVE_DOUBLE, n, 3, where, d.velocity_m_per_s);
  f.read_into(group.get(), "type", H5T_NATIVE_INT32, n, 0, where, d.type);
  if (entry.full) {
    f.read_into(group.get(), "diameter", H5T_NATIVE_DOUBLE, n, 0, where, d.diameter_m);
    f.read_into(group.get(), "kinetic_energy", H5T_NATIVE_DOUBLE, n, 0, where, d.kinetic_energy_j);
    f.read_into(group.get(), "bond_count", H5T_NATIVE_INT32, n, 0, where, d.bond_count);
    f.read_into(group.get(), "bonds", H5T_NATIVE_UINT32, entry.bond_rows, 2, where, d.bonds);
  }
  if (entry.angular_velocity)
    f.read_into(group.get(), "angular_velocity", H5T_NATIVE_DOUBLE, n, 3, where, d.angular_velocity_rad_per_s);
  return d;
}

}  // namespace dem
