#pragma once
// Linear spring-dashpot normal contact (Cundall & Strack 1979; the paper's eq. 1):
//
//   F_n = k_n delta - gamma_n v_n          (repulsive > 0, acting along n_ij on i)
//
// with delta > 0 the overlap and v_n = (v_i - v_j).n_ij (> 0 separating). The dashpot is
// not clipped, so the force may turn slightly attractive just before separation; this is
// the model whose restitution has the closed form below (Schwager & Poeschel 2007, sec. 2):
//
//   gamma_n = 2 sqrt(m* k_n) (-ln e) / sqrt(pi^2 + ln^2 e),
//   t_c     = pi / sqrt(k_n/m* - (gamma_n / (2 m*))^2).
//
// Used for bed-bed and bed-agglomerate pairs, and (with gamma_n = 0, contact distance R,
// the wall's velocity in v_n) for the smooth elastic bottom wall.
#include <cmath>
#include <numbers>

#include <string_view>

#include "dem/contact/contact_force.hpp"
#include "dem/contact/contact_geometry.hpp"

namespace dem {

struct LinearSpringDashpotParams {
  double stiffness_n_per_m = 0.0;
  double damping_kg_per_s = 0.0;
  double contact_distance_m = 0.0;  // R_i + R_j (pairs) or R_i (wall)
  double restitution = 1.0;         // the e gamma_n was set for (rescaled() recomputes gamma_n for another m*)
};

// gamma_n that gives restitution e for a pair of reduced mass m* (e = 1 gives 0).
inline double linear_damping_for_restitution(double restitution, double reduced_mass_kg,
                                             double stiffness_n_per_m) {
  const double log_e = std::log(restitution);
  return 2.0 * std::sqrt(reduced_mass_kg * stiffness_n_per_m) * (-log_e) /
         std::sqrt(std::numbers::pi * std::numbers::pi + log_e * log_e);
}

// Duration of a linear contact (from touch to separation at delta = 0).
inline double linear_contact_time(double stiffness_n_per_m, double damping_kg_per_s,
                                  double reduced_mass_kg) {
  const double damping_rate = damping_kg_per_s / (2.0 * reduced_mass_kg);
  return std::numbers::pi /
         std::sqrt(stiffness_n_per_m / reduced_mass_kg - damping_rate * damping_rate);
}

class LinearSpringDashpot {
 public:
  static constexpr std::string_view kName = "linear_spring_dashpot";
  using History = NoHistory;
  using PairState = History;
  static constexpr bool kBonding = false;

  explicit LinearSpringDashpot(const LinearSpringDashpotParams& p)
      : params_(p), reach_squared_(p.contact_distance_m * p.contact_distance_m) {}

  // The same law for a pair of other sizes: contact distance from the radii, gamma_n from m*
  // for the same restitution.
  LinearSpringDashpot rescaled(const PairScales& s) const {
    LinearSpringDashpotParams p = params_;
    p.contact_distance_m = s.contact_distance_m;
    p.damping_kg_per_s = linear_damping_for_restitution(p.restitution, s.effective_mass_kg, p.stiffness_n_per_m);
    return LinearSpringDashpot(p);
  }
  // Duration of one contact of reduced mass m* (for the default step).
  double contact_time(double reduced_mass_kg) const {
    return linear_contact_time(params_.stiffness_n_per_m, params_.damping_kg_per_s, reduced_mass_kg);
  }
  // The velocity-Verlet stability bound 2/omega_0 at reduced mass m*.
  double stability_limit(double reduced_mass_kg) const {
    return 2.0 * std::sqrt(reduced_mass_kg / params_.stiffness_n_per_m);
  }

  const LinearSpringDashpotParams& params() const { return params_; }
  double contact_distance() const { return params_.contact_distance_m; }
  // Pairs closer than this interact (squared centre distance).
  double reach_squared(const PairState&) const { return reach_squared_; }

  double normal_force(double overlap_m, double normal_velocity_m_per_s) const {
    return params_.stiffness_n_per_m * overlap_m - params_.damping_kg_per_s * normal_velocity_m_per_s;
  }
  // A pair within reach is in contact (delta > 0).
  NormalForce evaluate(History&, double overlap_m, double normal_velocity_m_per_s) const {
    const double f = normal_force(overlap_m, normal_velocity_m_per_s);
    return {f, BondTransition::none, std::abs(f), true};
  }
  bool in_contact(const History&, double overlap_m) const { return overlap_m > 0.0; }
  // Elastic energy stored at a given overlap (for energy bookkeeping).
  double potential_energy(double overlap_m, const History& = {}) const {
    return overlap_m > 0.0 ? 0.5 * params_.stiffness_n_per_m * overlap_m * overlap_m : 0.0;
  }

 private:
  LinearSpringDashpotParams params_;
  double reach_squared_;
};

}  // namespace dem
