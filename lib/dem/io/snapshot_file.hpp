#pragma once
// Reading the snapshots of a run file (docs/output.md, "/snapshots") for the viewers:
// the XDMF sidecar (dem/io/xdmf.hpp) needs their list, `dem export` their data.
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/vec3.hpp"

namespace dem {

// The file is not a readable dem run file, or a snapshot is malformed: bad input.
class SnapshotFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One snapshot group as listed, without its data.
struct SnapshotEntry {
  std::string name;          // the group under /snapshots, "000000", ...
  double t_s = 0.0;          // its attribute t
  bool full = false;         // has id, diameter, kinetic_energy, bond_count, bonds (dem run since issue 9)
  std::uint64_t bond_rows = 0;  // M, the rows of bonds (0 if not full)
  bool angular_velocity = false;  // has angular_velocity (N x 3): a run whose particles rotate
};

struct SnapshotIndex {
  std::uint64_t n_particles = 0;
  std::vector<SnapshotEntry> entries;  // in name order (= the order written)
};

// One snapshot's data, rows in id order. The extras are empty for a snapshot that is not full.
struct SnapshotData {
  double t_s = 0.0;
  std::vector<Vec3> position_m, velocity_m_per_s;
  std::vector<std::int32_t> type;
  std::vector<double> diameter_m, kinetic_energy_j;
  std::vector<std::int32_t> bond_count;
  std::vector<std::array<std::uint32_t, 2>> bonds;
  std::vector<Vec3> angular_velocity_rad_per_s;  // empty unless the entry has angular_velocity
};

class SnapshotFile {
 public:
  // Opens a dem run file read-only. Throws SnapshotFileError naming the path and the
  // problem: no such file, not an HDF5 file, not a dem file (no n_particles or scene
  // attribute), locked by a writer, unreadable.
  explicit SnapshotFile(const std::string& path);
  ~SnapshotFile();
  SnapshotFile(const SnapshotFile&) = delete;
  SnapshotFile& operator=(const SnapshotFile&) = delete;

  std::uint64_t n_particles() const;
  std::string scene_toml() const;
  // The snapshots whose group names are numbers below `limit` (a resumed run keeps those
  // below its checkpoint's count; the others are not opened).
  SnapshotIndex index(std::uint64_t limit = std::numeric_limits<std::uint64_t>::max()) const;
  // Throws SnapshotFileError if a dataset is missing or has the wrong shape.
  SnapshotData read(const SnapshotEntry& entry) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dem
