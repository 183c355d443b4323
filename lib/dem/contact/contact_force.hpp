#pragma once
// What the parts of a contact law return, and the history a part may keep per contact.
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
};

// The force and torques a whole contact law exerts: force_i on particle i (-force_i on j),
// torque_i on i, torque_j on j.
struct ContactForce {
  Vec3 force_i;
  Vec3 torque_i;
  Vec3 torque_j;
  BondTransition transition = BondTransition::none;
};

}  // namespace dem
