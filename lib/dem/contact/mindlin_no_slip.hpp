#pragma once
// Mindlin-Deresiewicz tangential contact without micro-slip (Mindlin 1949; Mindlin &
// Deresiewicz 1953), as LIGGGHTS (Hertz-Mindlin "tangential_history") and LAMMPS pair granular
// `tangential mindlin` use it: a spring whose stiffness grows with the contact radius a,
//
//   k_t  = 8 G* a                         a: the normal law's contact radius (Hertz sqrt(R* delta))
//   xi  += v_t dt                         the displacement history, kept in the tangent plane
//   F_t  = -k_t xi - gamma_t v_t,         |F_t| <= mu F_N   (sliding: cut to mu F_N, xi reset to match)
//   gamma_t = 2 sqrt(5/6) beta sqrt(k_t m*),   beta = -ln e / sqrt(ln^2 e + pi^2)   (e = 1: none)
//
// with G* = 1 / ((2 - nu_i)/G_i + (2 - nu_j)/G_j) (LawContext::effective_shear_modulus_pa), the
// damping the Tsuji form of the Hertz normal law (dem/contact/hertz.hpp) on the tangential
// stiffness, and F_N the normal law's friction load. The full F_t = -k_t(a) xi (not force
// increments) is LAMMPS' `mindlin`, without its `mindlin_rescale` of xi on unloading.
// Hertz + mindlin against Maw, Barber & Fawcett's oblique impact: tests/test_impact_benchmarks.cpp.
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <string_view>

#include "dem/contact/no_tangential.hpp"

namespace dem {

class MindlinNoSlip {
 public:
  static constexpr std::string_view kName = "mindlin";
  static constexpr std::string_view kSummary =
      "Mindlin-Deresiewicz no-slip spring k_t = 8 G* a with a Coulomb limit (LAMMPS tangential mindlin)";
  static constexpr std::array<LawParameter, 2> kParameters{{
      {"friction", "1", kRequired, 0.0, kUnbounded, "Coulomb friction coefficient mu"},
      {"restitution", "1", 1.0, 0.0, 1.0, "restitution of the tangential dashpot, Tsuji form (1: no dashpot)"},
  }};
  static constexpr bool kActive = true;
  struct History {
    Vec3 displacement;  // xi
  };

  MindlinNoSlip(double friction, double effective_shear_modulus_pa, double restitution)
      : friction_(friction),
        shear_modulus_(effective_shear_modulus_pa),
        damping_factor_(2.0 * std::sqrt(5.0 / 6.0) * beta(restitution)) {}
  static MindlinNoSlip from(const LawContext& c) {
    if (std::isnan(c.effective_shear_modulus_pa))
      throw std::invalid_argument("tangential model mindlin needs the shear modulus of " + c.bodies +
                                  " (youngs_modulus and poisson_ratio of both)");
    return {c.parameter("friction"), c.effective_shear_modulus_pa, c.parameter("restitution")};
  }

  Vec3 force(History& h, const ContactGeometry& g, const NormalForce& normal, double dt_s) const {
    const double stiffness =
        8.0 * shear_modulus_ * contact_radius(normal, g.overlap_m, g.scales.effective_radius_m);
    const double damping = damping_factor_ * std::sqrt(stiffness * g.scales.effective_mass_kg);
    h.displacement = in_tangent_plane(h.displacement, g.normal) + g.slip_velocity * dt_s;
    return spring_dashpot_slider(h.displacement, g.slip_velocity, stiffness, damping,
                                 friction_ * normal.friction_load_n);
  }

 private:
  // -ln e / sqrt(ln^2 e + pi^2): 0 at e = 1, 1 at e = 0.
  static double beta(double restitution) {
    if (restitution <= 0.0) return 1.0;
    const double log_e = std::log(restitution);
    return -log_e / std::sqrt(log_e * log_e + std::numbers::pi * std::numbers::pi);
  }
  double friction_, shear_modulus_, damping_factor_;
};

}  // namespace dem
