#pragma once
// A system's state as a snapshot writes it (docs/output.md, "/snapshots"): the particle
// arrays in id order (the engine may hold them in another order), with what a viewer
// colours by. `dem run` writes it with RunWriter::write_snapshot.
#include "dem/io/run_writer.hpp"
#include "dem/io/snapshot_file.hpp"
#include "dem/system.hpp"

namespace dem {

// Rows in id order. kinetic_energy is m v^2 / 2 (NaN for a prescribed particle);
// bond_count and bonds from the bond network (none without cohesion); angular_velocity only
// when the system rotates (System::rotates()), otherwise empty.
SnapshotData snapshot_of(const System& system);

// The extras of `data` for RunWriter::write_snapshot (views into `data`).
SnapshotExtras extras_of(const SnapshotData& data);

}  // namespace dem
