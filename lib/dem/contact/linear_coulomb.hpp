#pragma once
// Linear tangential spring-dashpot with a Coulomb limit (Cundall & Strack 1979; LAMMPS pair
// granular `tangential linear_history`):
//
//   xi  += v_t dt                       (the spring, kept in the tangent plane)
//   F_t  = -k_t xi - gamma_t v_t,       |F_t| <= mu F_N   (sliding: cut to mu F_N, xi reset to match)
//
// F_N is the normal law's friction load (NormalForce::friction_load_n).
#include <array>
#include <string_view>

#include "dem/contact/no_tangential.hpp"

namespace dem {

class LinearCoulomb {
 public:
  static constexpr std::string_view kName = "linear_coulomb";
  static constexpr std::string_view kSummary = "linear spring-dashpot with a Coulomb limit (Cundall & Strack 1979)";
  static constexpr std::array<LawParameter, 3> kParameters{{
      {"friction", "1", kRequired, 0.0, kUnbounded, "Coulomb friction coefficient mu"},
      {"stiffness", "N/m", kRequired, kPositive, kUnbounded, "tangential spring stiffness k_t"},
      {"damping", "kg/s", 0.0, 0.0, kUnbounded, "tangential dashpot gamma_t"},
  }};
  static constexpr bool kActive = true;
  struct History {
    Vec3 displacement;  // xi
  };

  LinearCoulomb(double friction, double stiffness_n_per_m, double damping_kg_per_s)
      : friction_(friction), stiffness_(stiffness_n_per_m), damping_(damping_kg_per_s) {}
  static LinearCoulomb from(const LawContext& c) {
    return {c.parameter("friction"), c.parameter("stiffness"), c.parameter("damping")};
  }
  double stiffness() const { return stiffness_; }

  Vec3 force(History& h, const ContactGeometry& g, const NormalForce& normal, double dt_s) const {
    h.displacement = in_tangent_plane(h.displacement, g.normal) + g.slip_velocity * dt_s;
    return spring_dashpot_slider(h.displacement, g.slip_velocity, stiffness_, damping_,
                                 friction_ * normal.friction_load_n);
  }

 private:
  double friction_, stiffness_, damping_;
};

}  // namespace dem
