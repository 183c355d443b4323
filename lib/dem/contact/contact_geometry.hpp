#pragma once
// The geometry of one contact, built in one place for every law: between two spheres i and j
// (pair_geometry) or between sphere i and a plane (wall_geometry, in dem/forces/walls.hpp).
//
//   n      = (x_i - x_j) / |x_i - x_j|          unit normal, from j to i
//   delta  = R_i + R_j - |x_i - x_j|            overlap (> 0 in contact)
//   v_n    = (v_i - v_j) . n                    normal relative velocity (> 0 separating)
//   v_c    = v_i - v_j - (a_i w_i + a_j w_j) x n  relative velocity of the contact points
//   v_t    = v_c - (v_c . n) n                  its tangential part (slip velocity)
//   v_r    = R* (w_i - w_j) x n                 rolling velocity (LAMMPS pair granular, "rolling sds")
//
// The contact point is taken in the middle of the overlap, at a_i = R_i - delta/2 from i's
// centre and a_j = R_j - delta/2 from j's (LAMMPS pair granular's torque arms): a_i + a_j is
// the centre distance, so the torques of a pair conserve its angular momentum. Against a
// wall, a_i = R_i (LAMMPS' walls too). R* = R_i R_j / (R_i + R_j)
// and m* = m_i m_j / (m_i + m_j) are the pair's effective radius and mass (PairScales): from the
// two particles' own radii and masses, so that two sizes within one material pair are
// possible (docs/architecture.md).
#include "dem/vec3.hpp"

namespace dem {

// The sizes a law scales with, for one pair (or one particle and a wall: R* = R_i, m* = m_i).
struct PairScales {
  double contact_distance_m = 0.0;  // R_i + R_j (a wall: R_i)
  double effective_radius_m = 0.0;  // R*
  double effective_mass_kg = 0.0;   // m*
};

inline double reduced(double a, double b) { return a * b / (a + b); }

// The scales of two spheres of radii r_i, r_j and masses m_i, m_j (a mass of +inf, a
// prescribed particle, gives m* = the other's mass).
inline PairScales pair_scales(double radius_i, double radius_j, double mass_i, double mass_j) {
  const double m_star = mass_i == INFINITY ? mass_j : mass_j == INFINITY ? mass_i : reduced(mass_i, mass_j);
  return {radius_i + radius_j, reduced(radius_i, radius_j), m_star};
}

struct ContactGeometry {
  Vec3 normal;                // n
  double overlap_m = 0.0;     // delta
  double normal_velocity_m_per_s = 0.0;  // v_n
  // Filled only for laws with a tangential or rolling part (ComposedLaw::kNeedsSlip):
  Vec3 slip_velocity;         // v_t
  Vec3 rolling_velocity;      // v_r
  double lever_i_m = 0.0;     // a_i: distance from i's centre to the contact point
  double lever_j_m = 0.0;     // a_j (0 for a wall)
  PairScales scales;
};

// The slip and rolling velocities of a contact whose normal, overlap and normal velocity are
// set: relative velocity v_ij = v_i - v_j, angular velocities w_i, w_j (w_j = 0 for a wall).
inline void add_slip_geometry(ContactGeometry& g, const Vec3& relative_velocity, const Vec3& angular_velocity_i,
                              const Vec3& angular_velocity_j) {
  const Vec3& n = g.normal;
  const Vec3 contact_velocity =
      relative_velocity - cross(angular_velocity_i * g.lever_i_m + angular_velocity_j * g.lever_j_m, n);
  g.slip_velocity = contact_velocity - n * dot(contact_velocity, n);
  g.rolling_velocity = cross(angular_velocity_i - angular_velocity_j, n) * g.scales.effective_radius_m;
}

}  // namespace dem
