#pragma once
// The XDMF sidecar of a run file (docs/visualisation.md): RUN.xdmf beside RUN.h5, XML that
// points ParaView (or any XDMF reader) at the snapshot datasets of the run file, so that
// no data is copied. One temporal collection, one step per snapshot; per step a Polyvertex
// grid of the particles (geometry: position; attributes velocity, type, diameter,
// kinetic_energy, bond_count, and angular_velocity for a rotating run) and a Polyline grid
// of the JKR bonds on the same points and with the same attributes.
#include <string>

#include "dem/io/snapshot_file.hpp"

namespace dem {

// The sidecar's text. `h5_reference` is the run file as the sidecar names it: relative to
// the sidecar's folder (normally the file name alone), so that the pair can be moved
// together. Snapshots that are not full (files written before the extras existed) get the
// particles with position, velocity and type and no bond grid.
std::string xdmf_text(const std::string& h5_reference, const SnapshotIndex& snapshots);

// RUN.xdmf for RUN.h5 (the extension replaced; appended if there is none).
std::string xdmf_path_for(const std::string& h5_path);

// Writes `text` to `path` through a temporary file in the same folder, synced and then
// renamed over `path`: a reader sees the old file or the new one, never half of one.
// Throws std::runtime_error naming the path and the system's reason (OutOfSpaceError for a
// full disk or a file size limit).
void write_file_atomically(const std::string& path, const std::string& text);

}  // namespace dem

namespace dem {

// The sidecar of a run being written, kept by the writer process (which knows what is
// flushed): rewritten whole after each snapshot, so it only ever names flushed snapshots.
class XdmfSidecar {
 public:
  // A new run file: removes a RUN.xdmf left by an earlier run of the same name.
  XdmfSidecar(const std::string& h5_path, std::uint64_t n_particles);
  // A resumed run file: the snapshots it keeps (names below `kept`), as read from the file
  // before it is reopened; write() then rewrites the sidecar from them.
  XdmfSidecar(const std::string& h5_path, const SnapshotIndex& kept);
  // Rewrites the sidecar (write_file_atomically), or removes it if there are no snapshots.
  void write() const;
  // A snapshot the run file now holds, flushed; rewrites the sidecar.
  void add(SnapshotEntry entry);
  std::size_t snapshot_count() const { return snapshots_.entries.size(); }

 private:
  std::string h5_path_;
  SnapshotIndex snapshots_;
};

}  // namespace dem
