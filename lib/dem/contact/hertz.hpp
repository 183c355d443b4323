#pragma once
// Hertz normal contact between elastic spheres (Hertz 1882; Johnson, Contact Mechanics, 1985,
// sec. 4.2) with the viscous damping of Tsuji, Tanaka & Ishida (1992) in the form EDEM,
// LIGGGHTS and LAMMPS (`damping tsuji`-like "viscoelastic") use:
//
//   F_n = (4/3) E* sqrt(R*) delta^(3/2) - 2 sqrt(5/6) beta sqrt(S_n m*) v_n,   S_n = 2 E* sqrt(R* delta)
//   beta = -ln e / sqrt(ln^2 e + pi^2)                                            (e = 1: beta = 0)
//
// (repulsive > 0, along n on i). Undamped, an impact at speed v lasts
// t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5) and reaches delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)
// and F_max = (4/3) E* sqrt(R*) delta_max^(3/2) (Johnson 1985, sec. 11.4; the Chung & Ooi 2011
// benchmarks, tests/test_impact_benchmarks.cpp).
#include <algorithm>
#include <cmath>
#include <string_view>

#include "dem/contact/contact_force.hpp"
#include "dem/contact/contact_geometry.hpp"

namespace dem {

struct HertzParams {
  double effective_modulus_pa = 0.0;  // E*
  double effective_radius_m = 0.0;    // R*
  double reduced_mass_kg = 0.0;       // m*
  double contact_distance_m = 0.0;    // R_i + R_j, or R_i against a wall
  double damping_beta = 0.0;          // from the restitution (tsuji_beta_for_restitution)
};

class Hertz {
 public:
  static constexpr std::string_view kName = "hertz";
  using History = NoHistory;
  static constexpr bool kBonding = false;

  explicit Hertz(const HertzParams& p)
      : params_(p),
        reach_squared_(p.contact_distance_m * p.contact_distance_m),
        stiffness_factor_((4.0 / 3.0) * p.effective_modulus_pa * std::sqrt(p.effective_radius_m)),
        damping_factor_(2.0 * std::sqrt(5.0 / 6.0) * p.damping_beta *
                        std::sqrt(2.0 * p.effective_modulus_pa * std::sqrt(p.effective_radius_m) * p.reduced_mass_kg)) {}

  Hertz rescaled(const PairScales& s) const {
    HertzParams p = params_;
    p.contact_distance_m = s.contact_distance_m;
    p.effective_radius_m = s.effective_radius_m;
    p.reduced_mass_kg = s.effective_mass_kg;
    return Hertz(p);
  }
  const HertzParams& params() const { return params_; }
  double contact_distance() const { return params_.contact_distance_m; }
  double reach_squared(const History&) const { return reach_squared_; }

  double normal_force(double overlap_m, double normal_velocity_m_per_s) const {
    const double root = std::sqrt(overlap_m);
    return stiffness_factor_ * overlap_m * root - damping_factor_ * std::sqrt(root) * normal_velocity_m_per_s;
  }
  NormalForce evaluate(History&, double overlap_m, double normal_velocity_m_per_s) const {
    const double f = normal_force(overlap_m, normal_velocity_m_per_s);
    return {f, BondTransition::none, std::abs(f), true, std::sqrt(params_.effective_radius_m * std::max(0.0, overlap_m))};
  }
  bool in_contact(const History&, double overlap_m) const { return overlap_m > 0.0; }
  // (8/15) E* sqrt(R*) delta^(5/2)
  double potential_energy(double overlap_m, const History& = {}) const {
    return overlap_m > 0.0 ? 0.4 * stiffness_factor_ * overlap_m * overlap_m * std::sqrt(overlap_m) : 0.0;
  }
  // Undamped impact duration at speed v (for the default step).
  double contact_time(double impact_speed_m_per_s) const {
    const double m = params_.reduced_mass_kg, e = params_.effective_modulus_pa;
    return 2.87 * std::pow(m * m / (params_.effective_radius_m * e * e * impact_speed_m_per_s), 0.2);
  }

 private:
  HertzParams params_;
  double reach_squared_;
  double stiffness_factor_;  // (4/3) E* sqrt(R*)
  double damping_factor_;    // F_d = -damping_factor delta^(1/4) v_n
};

}  // namespace dem
