#pragma once
// What a run records at each sample (the /series columns of the output file).
#include <cstddef>
#include <optional>
#include <vector>

#include "dem/io/run_writer.hpp"
#include "dem/system.hpp"

namespace dem {

struct Sample {
  double t_s = 0.0;
  double t_star = 0.0;                       // t / T (NaN without vibration)
  double com_z_over_d = 0.0;                 // mean z of all particles / d
  double wall_z_m = 0.0;                     // bottom wall position (NaN without a wall)
  double cluster_fraction_bonds = 0.0;       // largest bonded cluster / N0 (NaN without cohesion)
  double cluster_fraction_contacts = 0.0;    // largest cluster by r <= d / N0 (NaN without cohesion)
  double ke_agglomerate_over_surface = 0.0;  // mean KE of agglomerate particles / (4 pi d^2 gamma)
  double bond_count = 0.0;
  double kinetic_energy_j = 0.0;             // all particles
  double granular_temperature = 0.0;         // (1/3N) sum |v_i - <v>|^2 over all particles, m^2/s^2
  double contacts = 0.0;                     // pairs in contact (or bonded) plus wall contacts
  double mechanical_energy_j = 0.0;          // System::mechanical_energy()
  double wall_work_j = 0.0;                  // work done by the moving wall since t = 0
  double dissipated_energy_j = 0.0;          // wall work - (E(t) - E(0))
  // sum of I w^2 / 2 over the particles of finite mass; only when the system rotates
  // (System::rotates()), so that a frictionless run's /series is what it was.
  std::optional<double> rotational_kinetic_energy_j;
};

// The columns, in the order of sample_values(): rotational_kinetic_energy last, and only
// for a system that rotates.
std::vector<SeriesColumn> sample_columns(bool rotates);
std::vector<double> sample_values(const Sample& s);

Sample measure(const System& system);

// Largest cluster of the cohesive particles by geometric contact, r_ij <= R_i + R_j (the
// paper's criterion; a round-off allowance of 1e-12 of the contact distance lets lattice
// neighbours at exactly r = d count).
std::size_t largest_contact_cluster(const System& system);

// phi = (2 pi A f)^2 / (pi d^2 gamma / m) of the scene (NaN if it has no vibration or no
// cohesive material).
double energy_ratio(const Scene& scene);

}  // namespace dem
