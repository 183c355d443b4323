#include "dem/io/system_snapshot.hpp"

#include <limits>

#include "dem/graph/bond_network.hpp"

namespace dem {

SnapshotData snapshot_of(const System& system) {
  const ParticleArrays& p = system.particles();
  const std::size_t n = p.size();
  SnapshotData s;
  s.t_s = system.time();
  s.position_m.resize(n);
  s.velocity_m_per_s.resize(n);
  s.type.resize(n);
  s.diameter_m.resize(n);
  s.kinetic_energy_j.resize(n);
  s.bond_count.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    s.position_m[p.id[i]] = p.position[i];
    s.velocity_m_per_s[p.id[i]] = p.velocity[i];
    s.type[p.id[i]] = static_cast<std::int32_t>(p.material[i]);
    s.diameter_m[p.id[i]] = 2.0 * p.radius[i];
    // NaN for a prescribed particle (infinite mass): its energy is not defined, and NaN is
    // what a viewer leaves out of a colour range (inf would stretch it).
    s.kinetic_energy_j[p.id[i]] = p.inverse_mass[i] > 0.0 ? 0.5 * norm_squared(p.velocity[i]) / p.inverse_mass[i]
                                                          : std::numeric_limits<double>::quiet_NaN();
  }
  if (p.rotates()) {
    s.angular_velocity_rad_per_s.resize(n);
    for (std::size_t i = 0; i < n; ++i) s.angular_velocity_rad_per_s[p.id[i]] = p.angular_velocity[i];
  }
  if (const graph::BondNetwork* network = system.bonds()) {
    for (const auto& b : network->current_bonds()) {  // sorted, i < j
      s.bonds.push_back({b.i, b.j});
      ++s.bond_count[b.i];
      ++s.bond_count[b.j];
    }
  }
  return s;
}

SnapshotExtras extras_of(const SnapshotData& data) {
  return {data.diameter_m, data.kinetic_energy_j, data.bond_count, data.bonds, data.angular_velocity_rad_per_s};
}

}  // namespace dem
