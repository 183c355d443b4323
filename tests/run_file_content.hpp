#pragma once
// What a dem run file holds, as raw bytes, and byte-for-byte comparison of two files: the
// /series, /events and /snapshots datasets, the final checkpoint's positions, velocities and
// forces, and the integrator's statistics (read through the HDF5 C API). For the tests that
// compare runs' files: test_restart, test_particle_order.
#include <doctest/doctest.h>
#include <hdf5.h>

#include <array>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace dem::test {

// ---------------------------------------------------------------------------------------
// What a file holds, as raw bytes.

struct FileContent {
  bool opened = false;
  int complete = -1;
  std::map<std::string, std::vector<unsigned char>> data;  // compared between files
  std::vector<hsize_t> series_lengths, event_lengths;
  bool has_checkpoint = false;
  double checkpoint_time = -1.0;
  double last_sample_time = -1.0;
  std::size_t snapshots = 0;
};

inline std::vector<std::string> link_names(hid_t group) {
  std::vector<std::string> names;
  H5G_info_t info{};
  if (H5Gget_info(group, &info) < 0) return names;
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    const ssize_t n = H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (n <= 0) continue;
    std::string name(static_cast<std::size_t>(n), '\0');
    H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, k, name.data(), name.size() + 1, H5P_DEFAULT);
    names.push_back(name);
  }
  return names;
}

// Dataset `name` of `loc` as bytes in its native type; its first dimension in `rows`.
inline bool read_raw(hid_t loc, const std::string& name, std::vector<unsigned char>& bytes, hsize_t& rows) {
  const hid_t ds = H5Dopen2(loc, name.c_str(), H5P_DEFAULT);
  if (ds < 0) return false;
  const hid_t space = H5Dget_space(ds);
  const hid_t type = H5Dget_type(ds);
  const hid_t native = H5Tget_native_type(type, H5T_DIR_ASCEND);
  const hssize_t elements = H5Sget_simple_extent_npoints(space);
  std::array<hsize_t, 2> dims{};
  H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  rows = dims[0];
  bytes.assign(static_cast<std::size_t>(elements) * H5Tget_size(native), 0);
  const bool ok = elements == 0 || H5Dread(ds, native, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()) >= 0;
  H5Tclose(native);
  H5Tclose(type);
  H5Sclose(space);
  H5Dclose(ds);
  return ok;
}

inline bool read_double_attribute(hid_t loc, const char* obj, const char* name, double& value) {
  const hid_t attr = H5Aopen_by_name(loc, obj, name, H5P_DEFAULT, H5P_DEFAULT);
  if (attr < 0) return false;
  const bool ok = H5Aread(attr, H5T_NATIVE_DOUBLE, &value) >= 0;
  H5Aclose(attr);
  return ok;
}

inline FileContent read_content(const std::filesystem::path& path) {
  FileContent c;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) return c;
  c.opened = true;
  if (const hid_t a = H5Aopen_by_name(file, "/", "complete", H5P_DEFAULT, H5P_DEFAULT); a >= 0) {
    H5Aread(a, H5T_NATIVE_INT, &c.complete);
    H5Aclose(a);
  }
  // The integrator's statistics (written at the end).
  H5O_info_t info{};
  H5Oget_info2(file, &info, H5O_INFO_NUM_ATTRS);
  for (hsize_t k = 0; k < info.num_attrs; ++k) {
    std::array<char, 256> name{};
    H5Aget_name_by_idx(file, "/", H5_INDEX_NAME, H5_ITER_INC, k, name.data(), name.size(), H5P_DEFAULT);
    if (std::strncmp(name.data(), "integrator_", 11) != 0) continue;
    double v = 0.0;
    if (read_double_attribute(file, "/", name.data(), v)) {
      std::vector<unsigned char> bytes(sizeof v);
      std::memcpy(bytes.data(), &v, sizeof v);
      c.data[std::string("/@") + name.data()] = bytes;
    }
  }
  for (const char* group : {"/series", "/events"}) {
    const hid_t g = H5Gopen2(file, group, H5P_DEFAULT);
    if (g < 0) continue;
    for (const std::string& name : link_names(g)) {
      std::vector<unsigned char> bytes;
      hsize_t rows = 0;
      if (!read_raw(g, name, bytes, rows)) continue;
      c.data[std::string(group) + "/" + name] = bytes;
      (group[1] == 's' ? c.series_lengths : c.event_lengths).push_back(rows);
      if (group[1] == 's' && name == "t" && rows > 0) std::memcpy(&c.last_sample_time, &bytes[(rows - 1) * 8], 8);
    }
    H5Gclose(g);
  }
  if (H5Lexists(file, "snapshots", H5P_DEFAULT) > 0) {
    const hid_t g = H5Gopen2(file, "snapshots", H5P_DEFAULT);
    for (const std::string& name : link_names(g)) {
      const hid_t s = H5Gopen2(g, name.c_str(), H5P_DEFAULT);
      for (const char* d : {"position", "velocity", "type"}) {
        std::vector<unsigned char> bytes;
        hsize_t rows = 0;
        if (read_raw(s, d, bytes, rows)) c.data["/snapshots/" + name + "/" + d] = bytes;
      }
      double t = 0.0;
      if (read_double_attribute(s, ".", "t", t)) {
        std::vector<unsigned char> bytes(sizeof t);
        std::memcpy(bytes.data(), &t, sizeof t);
        c.data["/snapshots/" + name + "/@t"] = bytes;
      }
      H5Gclose(s);
      ++c.snapshots;
    }
    H5Gclose(g);
  }
  if (H5Lexists(file, "checkpoint", H5P_DEFAULT) > 0) {
    const hid_t g = H5Gopen2(file, "checkpoint", H5P_DEFAULT);
    int latest = -1;
    if (const hid_t a = H5Aopen(g, "latest", H5P_DEFAULT); a >= 0) {
      H5Aread(a, H5T_NATIVE_INT, &latest);
      H5Aclose(a);
    }
    if (latest >= 0) {
      const std::string system = std::to_string(latest) + "/system";
      const hid_t s = H5Gopen2(g, system.c_str(), H5P_DEFAULT);
      if (s >= 0) {
        c.has_checkpoint = read_double_attribute(s, ".", "time", c.checkpoint_time);
        for (const char* d : {"position", "velocity", "force"}) {
          std::vector<unsigned char> bytes;
          hsize_t rows = 0;
          if (read_raw(s, d, bytes, rows)) c.data[std::string("/checkpoint/latest/system/") + d] = bytes;
        }
        H5Gclose(s);
      }
    }
    H5Gclose(g);
  }
  H5Fclose(file);
  return c;
}

// The checks a file of an interrupted run must pass: it opens, it says complete = 0, and its
// /series and /events are each of one length (0 if the run was killed before its first
// sample reached the writer).
inline void check_incomplete_file(const FileContent& c) {
  REQUIRE(c.opened);
  CHECK(c.complete == 0);
  REQUIRE(c.series_lengths.size() >= 10);
  for (const hsize_t n : c.series_lengths) CHECK(n == c.series_lengths.front());
  REQUIRE(c.event_lengths.size() == 6);
  for (const hsize_t n : c.event_lengths) CHECK(n == c.event_lengths.front());
}

// Byte-for-byte equality, naming the first few datasets that differ.
inline void check_identical(const FileContent& a, const FileContent& b) {
  REQUIRE(a.opened);
  REQUIRE(b.opened);
  CHECK(a.complete == b.complete);
  int differences = 0;
  for (const auto& [name, bytes] : a.data) {
    const auto it = b.data.find(name);
    if (it == b.data.end() || it->second != bytes) {
      if (++differences <= 5) FAIL_CHECK("differs: " << name);
    }
  }
  for (const auto& [name, bytes] : b.data)
    if (a.data.count(name) == 0 && ++differences <= 5) FAIL_CHECK("only in one file: " << name);
  CHECK(differences == 0);
  CHECK(a.data.size() >= 23);  // 14 series, 6 events, the checkpoint's 3 arrays (and snapshots, stats)
}

}  // namespace dem::test
