#pragma once
// Rolling resistance as a spring-dashpot-slider on the rolling displacement (Luding 2008;
// LAMMPS pair granular `rolling sds`, Marshall 2009):
//
//   v_r  = R* (w_i - w_j) x n,   xi_r += v_r dt   (kept in the tangent plane)
//   F_r  = -k_r xi_r - gamma_r v_r,   |F_r| <= mu_r F_N
//   M_i  = R* n x F_r,  M_j = -M_i
//
// At the slider limit the resisting torque is the constant mu_r F_N R* (tests/test_rolling.cpp:
// a sphere rolling on a wall stops after 7 v0^2 / (10 mu_r g)).
#include <array>
#include <string_view>

#include "dem/contact/no_tangential.hpp"

namespace dem {

class RollingSds {
 public:
  static constexpr std::string_view kName = "sds";
  static constexpr std::string_view kSummary = "rolling spring-dashpot-slider (LAMMPS rolling sds)";
  static constexpr std::array<LawParameter, 3> kParameters{{
      {"stiffness", "N/m", kRequired, kPositive, kUnbounded, "rolling spring stiffness k_r"},
      {"damping", "kg/s", 0.0, 0.0, kUnbounded, "rolling dashpot gamma_r"},
      {"friction", "1", kRequired, 0.0, kUnbounded, "rolling friction coefficient mu_r"},
  }};
  static constexpr bool kActive = true;
  struct History {
    Vec3 displacement;  // xi_r
  };

  RollingSds(double stiffness_n_per_m, double damping_kg_per_s, double friction)
      : stiffness_(stiffness_n_per_m), damping_(damping_kg_per_s), friction_(friction) {}
  static RollingSds from(const LawContext& c) {
    return {c.parameter("stiffness"), c.parameter("damping"), c.parameter("friction")};
  }

  // The torque on i (the torque on j is its opposite).
  Vec3 torque(History& h, const ContactGeometry& g, const NormalForce& normal, double dt_s) const {
    h.displacement = in_tangent_plane(h.displacement, g.normal) + g.rolling_velocity * dt_s;
    const Vec3 f = spring_dashpot_slider(h.displacement, g.rolling_velocity, stiffness_, damping_,
                                         friction_ * normal.friction_load_n);
    return cross(g.normal, f) * g.scales.effective_radius_m;
  }

 private:
  double stiffness_, damping_, friction_;
};

}  // namespace dem
