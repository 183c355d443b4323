#pragma once
// HDF5 output of one run (layout: docs/output.md). Written
// incrementally: /series and /events are chunked, extendible datasets that grow with each
// append, and flush() makes everything appended so far durable, so a run killed midway
// leaves a readable file up to its last flush.
//
// Checkpoints live in /checkpoint (two slots written alternately, so that the latest
// complete one survives a failed write); a file is reopened for a resumed run with the
// resume constructor, which cuts /series, /events and /snapshots back to the checkpoint.
//
// Space: before anything that makes the file grow, the writer checks that the file system
// has room for it and that RLIMIT_FSIZE allows it (with a reserve for HDF5's metadata), and
// otherwise throws OutOfSpaceError without touching the file, which then stays exactly as
// of its last flush. HDF5 1.10 cannot be trusted to leave a consistent file when a write
// fails midway (measured: an unreadable file after ENOSPC inside H5Fflush).
//
// Damage: every non-empty dataset is chunked with the Fletcher32 filter, so a chunk whose
// bytes changed on disk fails to read (check_run_file in run_file_check.hpp reads them all).
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/graph/bond_event.hpp"
#include "dem/state_record.hpp"
#include "dem/vec3.hpp"

namespace dem {

struct RunMetadata {
  std::string scene_toml;  // fully resolved scene
  std::string version;
  std::uint64_t n_particles = 0;
  std::uint64_t n0 = 0;       // agglomerate particles
  double d_m = 0.0;           // reference diameter (agglomerate material, else first material)
  double phi = 0.0;           // energy ratio (NaN if not defined)
  double amplitude_m = 0.0;
  double frequency_hz = 0.0;
  std::string integrator;     // e.g. "fixed"
  double dt_s = 0.0;
};

// One column of /series.
struct SeriesColumn {
  std::string name;         // dataset name under /series
  std::string units;        // attribute "units"
  std::string description;  // attribute "description"
};

// The write would not fit: the file system is (nearly) full or RLIMIT_FSIZE would be
// exceeded. Nothing was written; the file is as of its last flush.
class OutOfSpaceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Where a resumed run continues: the file is cut back to these lengths.
struct ResumePoint {
  std::size_t samples = 0;    // /series length at the checkpoint
  std::size_t events = 0;     // /events length at the checkpoint
  std::size_t snapshots = 0;  // snapshot groups written before the checkpoint
  std::optional<std::string> scene_toml;  // replaces the scene attribute (an extended run)
};

// The per-particle data of a snapshot beyond the state (docs/output.md, "/snapshots"): what
// a viewer colours by. Rows in id order, N each; `bonds` holds the M bonded pairs (i < j).
// `angular_velocity_rad_per_s` is given (N rows) only for a system that rotates
// (System::rotates()); left empty, the snapshot has no angular_velocity dataset.
struct SnapshotExtras {
  std::span<const double> diameter_m;
  std::span<const double> kinetic_energy_j;
  std::span<const std::int32_t> bond_count;
  std::span<const std::array<std::uint32_t, 2>> bonds;
  std::span<const Vec3> angular_velocity_rad_per_s{};
};

// How the writer writes, not what: the file's content is the same either way.
struct WriterOptions {
  // A Fletcher32 checksum on every chunk of every dataset, checked by HDF5 whenever the chunk
  // is read (docs/output.md, "Checksums"). Off only to measure their cost (dem bench
  // --checksum-cost).
  bool checksums = true;
};

// What --resume needs from a file.
struct RunFile {
  std::string scene_toml;
  int complete = 0;
  std::size_t series_length = 0;          // of /series/t
  std::optional<Checkpoint> checkpoint;   // the latest complete one, if any
  std::vector<graph::BondEvent> events;   // /events, cut to the checkpoint's event count
};

// Reads a run file for resuming. Throws std::runtime_error naming the path and the problem
// (not an HDF5 file, not a dem file, damaged, inconsistent with its checkpoint).
RunFile read_run_file(const std::string& path);
// read_run_file, every /series and /events dataset readable and of one length, and every
// snapshot readable. Throws std::runtime_error otherwise (the writer's check after a failed
// write; HDF5 may also crash on a damaged file, so the writer runs it in a child process).
void verify_run_file(const std::string& path);
// HDF5 can crash (SIGSEGV, SIGABRT) on a damaged file instead of reporting it. This runs
// read_run_file(path) (or verify_run_file with `whole`) in a forked child process and
// returns the problem, or nothing when the file reads: "reading it crashed HDF5 (signal 11)"
// or the exception's message. Call it before reading a file that may be damaged in-process;
// not from a process with threads running.
std::optional<std::string> read_problem_in_child(const std::string& path, bool whole);

class RunWriter {
 public:
  // Creates (truncates) the file and writes the root attributes. Throws std::runtime_error
  // with the path and the HDF5 reason on failure.
  RunWriter(const std::string& path, const RunMetadata& meta, std::vector<SeriesColumn> columns,
            const WriterOptions& options = {});
  // Reopens an existing run file for a resumed run: cuts /series, /events and /snapshots
  // back to `at`, sets complete = 0 and appends from there. The columns must be the file's.
  // The options apply to the datasets created from here on (snapshots, a new checkpoint slot).
  RunWriter(const std::string& path, std::vector<SeriesColumn> columns, const ResumePoint& at,
            const WriterOptions& options = {});
  ~RunWriter();
  RunWriter(const RunWriter&) = delete;
  RunWriter& operator=(const RunWriter&) = delete;

  // One sample: values in the order of the columns given at construction (otherwise
  // std::invalid_argument). Writes the sample and any buffered events and flushes the
  // file, so every sample is durable when this returns.
  void append_sample(std::span<const double> values);
  // Buffered; written with the next append_sample, flush, snapshot, finish or destructor.
  void append_events(std::span<const graph::BondEvent> events);
  // /snapshots/NNNNNN/{position,velocity,type} (N x 3, N x 3, N), attribute t (s); ids order.
  // N must equal RunMetadata::n_particles (otherwise std::invalid_argument). Flushes.
  void write_snapshot(double t_s, std::span<const Vec3> position_m,
                      std::span<const Vec3> velocity_m_per_s, std::span<const std::int32_t> type);
  // The same plus id (0 .. N-1, the XDMF sidecar's vertex list), diameter, kinetic_energy,
  // bond_count (N each), bonds (M x 2) and, when given, angular_velocity (N x 3); what
  // `dem run` writes. A bond naming a particle >= N, or an angular velocity that is neither
  // empty nor N rows, is refused (std::invalid_argument).
  void write_snapshot(double t_s, std::span<const Vec3> position_m, std::span<const Vec3> velocity_m_per_s,
                      std::span<const std::int32_t> type, const SnapshotExtras& extras);
  // Extra root attribute (double); replaces one of the same name. The layout's own root
  // attributes (scene, version, n_particles, ..., complete) are refused. Flushes.
  void set_attribute(const std::string& name, double value);
  // Writes any buffered samples and events, then the checkpoint into the slot that does not
  // hold the latest one, flushes, and only then marks it the latest (and flushes again).
  void write_checkpoint(const Checkpoint& checkpoint);
  void flush();
  // Writes root attribute complete = 1 and closes. A file without complete = 1 is incomplete.
  // Every other call except the counts throws std::logic_error after finish().
  void finish();

  // Samples and events appended so far (written or buffered).
  std::size_t sample_count() const;
  std::size_t event_count() const;

 private:
  void write_snapshot_with(double t_s, std::span<const Vec3> position_m, std::span<const Vec3> velocity_m_per_s,
                           std::span<const std::int32_t> type, const SnapshotExtras* extras);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dem
