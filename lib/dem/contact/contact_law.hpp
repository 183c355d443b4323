#pragma once
// A contact law composed of a normal, a tangential and a rolling part (LAMMPS pair granular
// after 2023, MercuryDPM's Interaction<Normal, Friction, Adhesive>): each part is a small
// class in its own header with its parameters and its own per-contact history; this class
// only puts their results together. The pair loop (dem/forces/pair_term.hpp) and the wall
// (dem/forces/walls.hpp) evaluate a ContactLaw, compiled for each combination a scene can ask
// for (dem/contact/law_registry.hpp): a part that is "none" compiles to nothing.
//
// Forces and torques (n from j to i, contact point a_i from i's centre and a_j from j's,
// contact_geometry.hpp):
//   F_i = F_n n + F_t,    M_i = -a_i n x F_t + M_r,    M_j = -a_j n x F_t - M_r,    F_j = -F_i
#include <string>

#include "dem/contact/contact_force.hpp"
#include "dem/contact/contact_geometry.hpp"

namespace dem {

template <class NormalLaw, class TangentialLaw, class RollingLaw>
struct ContactLaw {
  using Normal = NormalLaw;
  using Tangential = TangentialLaw;
  using Rolling = RollingLaw;
  static constexpr bool kBonding = Normal::kBonding;
  // The law needs the slip and rolling velocities, angular velocities and torques.
  static constexpr bool kNeedsSlip = Tangential::kActive || Rolling::kActive;

  Normal normal;
  Tangential tangential;
  Rolling rolling;

  static std::string name() {
    std::string s(Normal::kName);
    if constexpr (Tangential::kActive) s += " + " + std::string(Tangential::kName);
    if constexpr (Rolling::kActive) s += " + rolling " + std::string(Rolling::kName);
    return s;
  }
  ContactLaw rescaled(const PairScales& s) const { return {normal.rescaled(s), tangential, rolling}; }

  // The tangential force and the torques of a contact in which the normal law gave `normal`
  // (the slip geometry of `g` set), added to `out`; dt is the time since the contact's last
  // evaluation (the springs' increment).
  void add_slip(typename Tangential::History& tangential_history, typename Rolling::History& rolling_history,
                const ContactGeometry& g, const NormalForce& normal_force, double dt_s, ContactForce& out) const {
    if constexpr (Tangential::kActive) {
      const Vec3 f = tangential.force(tangential_history, g, normal_force, dt_s);
      out.force_i += f;
      const Vec3 n_cross_f = cross(g.normal, f);
      out.torque_i -= n_cross_f * g.lever_i_m;
      out.torque_j -= n_cross_f * g.lever_j_m;
    }
    if constexpr (Rolling::kActive) {
      const Vec3 m = rolling.torque(rolling_history, g, normal_force, dt_s);
      out.torque_i += m;
      out.torque_j -= m;
    }
  }
};

}  // namespace dem
