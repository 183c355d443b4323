#pragma once
// HDF5 output of one run (layout: docs/output.md, DESIGN.md section 3). Written
// incrementally: /series and /events are chunked, extendible datasets that grow with each
// append, and flush() makes everything appended so far durable, so a run killed midway
// leaves a readable file up to its last flush.
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "dem/graph/bond_event.hpp"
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

class RunWriter {
 public:
  // Creates (truncates) the file and writes the root attributes. Throws std::runtime_error
  // with the path and the HDF5 reason on failure.
  RunWriter(const std::string& path, const RunMetadata& meta, std::vector<SeriesColumn> columns);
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
  // Extra root attribute (double); replaces one of the same name. The layout's own root
  // attributes (scene, version, n_particles, ..., complete) are refused. Flushes.
  void set_attribute(const std::string& name, double value);
  void flush();
  // Writes root attribute complete = 1 and closes. A file without complete = 1 is incomplete.
  // Every other call except the counts throws std::logic_error after finish().
  void finish();

  // Samples and events appended so far (written or buffered).
  std::size_t sample_count() const;
  std::size_t event_count() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dem
