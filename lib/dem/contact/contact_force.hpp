#pragma once
// What the parts of a contact law return, and the history a part may keep per contact.
#include <algorithm>
#include <cmath>

#include "dem/vec3.hpp"

namespace dem {

// A law part without history keeps nothing per contact.
struct NoHistory {};

// A bond transition found while evaluating a pair (only bonding normal laws produce them).
enum class BondTransition : unsigned char { none, formed, ruptured };

// What a normal law returns for one contact.
struct NormalForce {
  double normal_force_n = 0.0;  // along the normal on particle i, repulsive > 0
  BondTransition transition = BondTransition::none;
  // The load that bounds friction (Coulomb's |F_n|): |F_n| for a repulsive law, and for
  // Hertz-JKR |F_elastic + 2 F_c| (as LAMMPS pair granular), so that a bond in tension
  // still has friction. 0 when the pair is not in contact.
  double friction_load_n = 0.0;
  bool in_contact = false;  // the tangential and rolling parts act (their history resets otherwise)
  // Radius a of the contact area, for laws whose stiffness scales with it (Mindlin's
  // k_t = 8 G* a): Hertz sqrt(R* delta), Hertz-JKR its JKR radius. 0 from a law without a
  // contact area of its own (the linear spring): a law that needs one takes the geometric
  // sqrt(R* delta) then (contact_radius() below; LAMMPS pair granular does the same for
  // every normal model but JKR and DMT).
  double contact_radius_m = 0.0;
};

// The contact radius of a contact of overlap delta and effective radius R*: the normal
// law's own, or sqrt(R* delta) when the law has none.
inline double contact_radius(const NormalForce& normal, double overlap_m, double effective_radius_m) {
  return normal.contact_radius_m > 0.0 ? normal.contact_radius_m
                                       : std::sqrt(std::max(0.0, effective_radius_m * overlap_m));
}

// The force and torques a whole contact law exerts: force_i on particle i (-force_i on j),
// torque_i on i, torque_j on j.
struct ContactForce {
  Vec3 force_i;
  Vec3 torque_i;
  Vec3 torque_j;
  BondTransition transition = BondTransition::none;
};

}  // namespace dem
