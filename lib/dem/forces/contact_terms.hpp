#pragma once
// The force terms a scene's contact laws make: one pair term per material pair and the
// bottom wall, each compiled for the composition of normal, tangential and rolling laws the
// scene names (dem/contact/law_registry.hpp).
#include <cstdint>
#include <memory>
#include <vector>

#include "dem/forces/pair_term.hpp"
#include "dem/forces/walls.hpp"
#include "dem/graph/bond_network.hpp"
#include "dem/scene/scene.hpp"

namespace dem {

// The pair term between materials a and b. `uniform_sizes`: every particle of both has its
// material's diameter. `bonds` is required when both are cohesive and the scene has JKR.
// Throws SceneError when a law cannot be built from the scene (a missing elastic constant).
std::unique_ptr<PairTermBase> make_pair_term(const Scene& scene, std::uint32_t material_a, std::uint32_t material_b,
                                             bool uniform_sizes, graph::BondNetwork* bonds);

// The bottom wall, for a scene that has one. particles_of_material[m]: how many particles have
// material m (a material without any needs no law); uniform_by_material[m]: all of them have
// the material's diameter.
std::unique_ptr<BottomWall> make_bottom_wall(const Scene& scene, std::unique_ptr<const WallMotion> motion,
                                             const std::vector<std::size_t>& particles_of_material,
                                             const std::vector<bool>& uniform_by_material, std::size_t particle_count);

// Whether the scene's tangential or rolling law acts on pairs (and the wall): rotation is
// simulated only then.
bool scene_needs_rotation(const Scene& scene);

}  // namespace dem
