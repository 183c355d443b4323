#pragma once
// A scene's initial state from an earlier run (the scene key particles.from_run): every
// particle's position and velocity, and the JKR bonds with their loading history, from the
// latest checkpoint in that run's HDF5 file. The scene still defines the particles (their
// number, materials, prescribed flags) and everything else; time restarts at 0. This is how
// a bed is prepared (poured and settled, the agglomerate formed under cohesion) before it is
// shaken: docs/scene.md.
#include <string>

#include "dem/scene/scene.hpp"

namespace dem {

// Replaces scene.particles[id].position_m / velocity_m_per_s by the checkpoint's and fills
// scene.initial_bonds. Throws SceneError (file: the scene, key: particles.from_run) when the
// file cannot be read, has no checkpoint, holds another number of particles, places one
// outside this scene's box, or has a bond between particles that are not both cohesive here.
// The file is first read in a child process (read_problem_in_child): call this before
// starting threads.
void import_initial_state(Scene& scene, const std::string& run_file);

// particles.agglomerate.select = "nearest": makes the scene.agglomerate_nearest->count
// particles nearest the centre particle (minimum image in x and y; ties by id) the
// agglomerate, and the other lattice particles of the agglomerate's material the lattice's
// material. The centre particle is always selected. No-op without that selection.
void select_nearest_agglomerate(Scene& scene);

}  // namespace dem
