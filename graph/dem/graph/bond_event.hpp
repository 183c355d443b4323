#pragma once
// One JKR bond event: a bond formed (two agglomerate particles touched, delta >= 0) or
// ruptured (the overlap fell below the rupture overlap). Every integrator reports bond
// events in this form; the bond network and the HDF5 writer consume them.
#include <cstdint>

namespace dem::graph {

// Stable particle identifier: the particle's index in the scene (0 .. N-1). It never
// changes when the engine reorders its arrays.
using ParticleId = std::uint32_t;

enum class BondEventKind : std::uint8_t { formed = 0, ruptured = 1 };

struct BondEvent {
  double time_s = 0.0;
  ParticleId i = 0;  // i < j by convention
  ParticleId j = 0;
  BondEventKind kind = BondEventKind::formed;
  double overlap_m = 0.0;                 // delta = R_i + R_j - |r_ij| at the event
  double normal_velocity_m_per_s = 0.0;   // (v_i - v_j) . n_ij, n_ij = (r_i - r_j)/|r_ij|; > 0 separating
};

}  // namespace dem::graph
