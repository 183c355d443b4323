#pragma once
// Hertz-JKR normal contact between two cohesive spheres (Johnson, Kendall & Roberts 1971),
// in the form of the paper's eqs. 2-3 and LAMMPS pair granular:
//
//   F(a)     = 4 E* a^3 / (3 R*) - 2 pi a^2 sqrt(4 gamma E* / (pi a))   (repulsive > 0)
//   delta(a) = a^2 / R* - 2 sqrt(pi gamma a / E*)
//
// gamma is the surface energy (work of adhesion w = 2 gamma). With the scales
// a_s = (pi gamma R*^2 / E*)^(1/3), delta_s = a_s^2 / R*, F_s = pi gamma R* and
// alpha = a / a_s these read, free of parameters,
//
//   Delta = delta / delta_s = alpha^2 - 2 sqrt(alpha),   F / F_s = (4/3) alpha^3 - 4 alpha^(3/2).
//
// Contact radius in closed form: with x = sqrt(alpha), x^4 - 2x - Delta = 0, solved by
// Ferrari's method through the resolvent cubic y^3 + Delta y - 1/2 = 0 (one real root for
// every Delta above the fixed-grip limit, taken in a cancellation-free form).
//
// Hysteresis: a bond forms when the spheres touch (delta >= 0; the force jumps to
// -(8/9) F_c there) and persists into tension until delta falls below the rupture overlap:
// the force minimum -F_c (alpha^(3/2) = 3/2, the LAMMPS criterion) or the fixed-grip limit
// (alpha^(3/2) = 1/2, d delta/da = 0). F_c = 3 pi gamma R* is the pull-off force.
//
// Damping (optional): the viscous term of Tsuji et al. (1992) in the form used by EDEM and
// LIGGGHTS for Hertz contacts, with the Hertz stiffness taken at the JKR contact radius:
//   F_d = -2 sqrt(5/6) beta sqrt(S_n m*) v_n,  S_n = 2 E* a,  beta = -ln e / sqrt(ln^2 e + pi^2).
// It gives a restitution close to e for Hertz impacts (not exact for JKR: see
// docs/physics.md); beta = 0 gives the undamped, conservative JKR law.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <string_view>

#include "dem/contact/contact_force.hpp"
#include "dem/contact/contact_geometry.hpp"

namespace dem {

enum class JkrRuptureAt { force_minimum, fixed_grip };

struct HertzJkrParams {
  double effective_modulus_pa = 0.0;     // E*
  double effective_radius_m = 0.0;       // R* = R_i R_j / (R_i + R_j)
  double surface_energy_j_per_m2 = 0.0;  // gamma
  double contact_distance_m = 0.0;       // R_i + R_j
  double reduced_mass_kg = 0.0;          // m* (used by the damping only)
  JkrRuptureAt rupture = JkrRuptureAt::force_minimum;
  double damping_beta = 0.0;             // 0 = undamped
};

// Tsuji damping ratio beta for a target restitution e (e = 1 gives 0).
inline double tsuji_beta_for_restitution(double restitution) {
  const double log_e = std::log(restitution);
  return -log_e / std::sqrt(log_e * log_e + std::numbers::pi * std::numbers::pi);
}

// Standard two-body modulus mixing: E* = 1 / ((1 - nu1^2)/E1 + (1 - nu2^2)/E2).
inline double mixed_modulus(double e1_pa, double nu1, double e2_pa, double nu2) {
  return 1.0 / ((1.0 - nu1 * nu1) / e1_pa + (1.0 - nu2 * nu2) / e2_pa);
}

class HertzJkr {
 public:
  static constexpr std::string_view kName = "hertz_jkr";
  struct History {
    bool bonded = false;
    double max_overlap_m = 0.0;  // largest overlap since the bond formed (loading history)
  };
  using PairState = History;
  static constexpr bool kBonding = true;

  // Dimensionless contact radii alpha = a / a_s at the characteristic points.
  static double alpha_at_touch() { return std::cbrt(4.0); }             // alpha^(3/2) = 2
  static double alpha_at_zero_load() { return std::cbrt(9.0); }         // alpha^(3/2) = 3
  static double alpha_at_force_minimum() { return std::cbrt(9.0 / 4.0); }  // alpha^(3/2) = 3/2
  static double alpha_at_fixed_grip() { return std::cbrt(1.0 / 4.0); }  // alpha^(3/2) = 1/2

  explicit HertzJkr(const HertzJkrParams& p) : params_(p) {
    const double pi = std::numbers::pi;
    const double gamma = p.surface_energy_j_per_m2;
    const double r_eff = p.effective_radius_m;
    radius_scale_m_ = std::cbrt(pi * gamma * r_eff * r_eff / p.effective_modulus_pa);
    overlap_scale_m_ = radius_scale_m_ * radius_scale_m_ / r_eff;
    force_scale_n_ = pi * gamma * r_eff;
    rupture_overlap_m_ = overlap_at(p.rupture == JkrRuptureAt::force_minimum ? alpha_at_force_minimum()
                                                                             : alpha_at_fixed_grip());
    // Touch is delta >= 0, less a round-off allowance (1e-12 of the contact distance,
    // 1e-16 m for the paper: seven orders below the JKR range) so that lattice neighbours
    // placed exactly at contact count as touching.
    touch_tolerance_m_ = 1e-12 * p.contact_distance_m;
    const double touch_reach = p.contact_distance_m + touch_tolerance_m_;
    touch_reach_squared_ = touch_reach * touch_reach;
    damping_factor_ = 2.0 * std::sqrt(5.0 / 6.0) * p.damping_beta *
                      std::sqrt(2.0 * p.effective_modulus_pa * p.reduced_mass_kg);
  }

  // The same law for a pair of other sizes (R*, m* and the contact distance from the radii).
  HertzJkr rescaled(const PairScales& s) const {
    HertzJkrParams p = params_;
    p.contact_distance_m = s.contact_distance_m;
    p.effective_radius_m = s.effective_radius_m;
    p.reduced_mass_kg = s.effective_mass_kg;
    return HertzJkr(p);
  }
  const HertzJkrParams& params() const { return params_; }
  double contact_distance() const { return params_.contact_distance_m; }

  double pull_off_force() const { return 3.0 * force_scale_n_; }  // F_c = 3 pi gamma R*
  double radius_scale() const { return radius_scale_m_; }
  double overlap_scale() const { return overlap_scale_m_; }
  double force_scale() const { return force_scale_n_; }
  double rupture_overlap() const { return rupture_overlap_m_; }  // < 0
  double zero_load_overlap() const { return overlap_at(alpha_at_zero_load()); }
  double zero_load_radius() const { return radius_scale_m_ * alpha_at_zero_load(); }
  double touch_tolerance() const { return touch_tolerance_m_; }

  // delta(a)
  double overlap_from_radius(double a_m) const { return overlap_at(a_m / radius_scale_m_); }

  // a(delta) on the stable branch (a >= a at the fixed-grip limit), closed form. Overlaps
  // below the fixed-grip limit (where no contact exists) return the limit's radius.
  double contact_radius(double overlap_m) const {
    return contact_radius_from_root(overlap_m, std::cbrt(cube_of_resolvent_root(overlap_m)));
  }
  // contact_radius in two stages around its one cube root, u = cbrt(cube_of_resolvent_root),
  // for loops over many pairs that run each stage for all of them (JkrSubstepper).
  double cube_of_resolvent_root(double overlap_m) const {
    const double big_delta = overlap_m / overlap_scale_m_;
    const double discriminant = std::max(0.0, 1.0 / 16.0 + big_delta * big_delta * big_delta / 27.0);
    return 0.25 + std::sqrt(discriminant);
  }
  double contact_radius_from_root(double overlap_m, double u) const {
    const double big_delta = overlap_m / overlap_scale_m_;
    const double v = -big_delta / (3.0 * u);
    const double y = 0.5 / (u * u - u * v + v * v);  // root of y^3 + Delta y - 1/2 = 0
    const double s = std::sqrt(2.0 * y);
    const double x = 0.5 * (s + std::sqrt(std::max(0.0, 4.0 / s - 2.0 * y)));
    return radius_scale_m_ * x * x;
  }

  // F(a), repulsive > 0, without damping.
  double elastic_force_at_radius(double a_m) const {
    const double alpha = a_m / radius_scale_m_;
    return force_scale_n_ * ((4.0 / 3.0) * alpha * alpha * alpha - 4.0 * alpha * std::sqrt(alpha));
  }
  double elastic_force(double overlap_m) const { return elastic_force_at_radius(contact_radius(overlap_m)); }

  // Contact stiffness dF/d(delta) on the bonded branch at contact radius a.
  double stiffness_at_radius(double a_m) const {
    const double alpha = a_m / radius_scale_m_;
    const double sqrt_alpha = std::sqrt(alpha);
    return (force_scale_n_ / overlap_scale_m_) * (4.0 * alpha * alpha - 6.0 * sqrt_alpha) /
           (2.0 * alpha - 1.0 / sqrt_alpha);
  }
  // A time scale for choosing a step: the shorter of half an oscillation about zero load
  // and the Hertz impact duration 2.87 (m*^2 / (R* E*^2 v))^(1/5) at the given speed.
  double contact_time(double impact_speed_m_per_s) const {
    const double m_star = params_.reduced_mass_kg;
    const double oscillation = std::numbers::pi * std::sqrt(m_star / stiffness_at_radius(zero_load_radius()));
    const double e_star = params_.effective_modulus_pa;
    const double hertz = 2.87 * std::pow(m_star * m_star / (params_.effective_radius_m * e_star * e_star *
                                                            impact_speed_m_per_s), 0.2);
    return std::min(oscillation, hertz);
  }

  // Work done by the elastic force from overlap_from to overlap_to along the bonded
  // branch, integral of F d(delta) (closed form).
  double elastic_work(double overlap_from_m, double overlap_to_m) const {
    auto antiderivative = [](double alpha) {  // of F/F_s d(Delta)/d(alpha)
      return (8.0 / 15.0) * std::pow(alpha, 5.0) - (8.0 / 3.0) * std::pow(alpha, 3.5) + 2.0 * alpha * alpha;
    };
    const double alpha_from = contact_radius(overlap_from_m) / radius_scale_m_;
    const double alpha_to = contact_radius(overlap_to_m) / radius_scale_m_;
    return force_scale_n_ * overlap_scale_m_ * (antiderivative(alpha_to) - antiderivative(alpha_from));
  }

  // Elastic energy of a bonded pair, measured from the touch state (delta = 0):
  // U(delta) = integral from 0 to delta of F. It is W (> 0) at the rupture overlap and that W
  // is lost when the bond breaks: the JKR hysteresis. An unbonded pair stores nothing.
  double potential_energy(double overlap_m, const History& state) const {
    return state.bonded ? elastic_work(0.0, overlap_m) : 0.0;
  }

  // Pairs closer than this are evaluated; a bonded pair is evaluated at any distance so
  // that its rupture is seen.
  double reach_squared(const History& state) const {
    return state.bonded ? std::numeric_limits<double>::infinity() : touch_reach_squared_;
  }

  // One pair: updates the bond state (touch forms, rupture breaks) and returns the force.
  NormalForce evaluate(History& state, double overlap_m, double normal_velocity_m_per_s) const {
    BondTransition transition = BondTransition::none;
    if (!state.bonded) {
      if (!touches(overlap_m)) return {0.0, BondTransition::none, 0.0, false};
      state.bonded = true;
      transition = BondTransition::formed;
    } else if (overlap_m < rupture_overlap_m_) {
      state.bonded = false;
      return {0.0, BondTransition::ruptured, 0.0, false};
    }
    NormalForce f = bonded(overlap_m, normal_velocity_m_per_s);
    f.transition = transition;
    return f;
  }
  // The force of the bond as it stands, without changing its state (a pair that is not
  // bonded exerts nothing): the slow group's view of a pair the sub-stepper integrates.
  NormalForce current(const History& state, double overlap_m, double normal_velocity_m_per_s) const {
    if (!state.bonded) return {0.0, BondTransition::none, 0.0, false};
    return bonded(overlap_m, normal_velocity_m_per_s);
  }
  bool in_contact(const History& state, double) const { return state.bonded; }

  // The force of a bonded pair (elastic plus damping), without touching any state: for
  // integrators that locate the bond events themselves.
  double bonded_force(double overlap_m, double normal_velocity_m_per_s) const {
    return bonded_force_parts_from_root(overlap_m, std::cbrt(cube_of_resolvent_root(overlap_m)))
        .at(normal_velocity_m_per_s);
  }
  // The bonded force in its two parts at one overlap, with the cube root u of contact_radius
  // given: the elastic force and the damping coefficient damping_factor sqrt(a),
  // F = elastic - coefficient v_n (for integrators that evaluate one configuration at several
  // velocities).
  struct BondedForceParts {
    double elastic_n = 0.0;
    double damping_kg_per_s = 0.0;
    double at(double normal_velocity_m_per_s) const { return elastic_n - damping_kg_per_s * normal_velocity_m_per_s; }
  };
  BondedForceParts bonded_force_parts_from_root(double overlap_m, double u) const {
    const double a = contact_radius_from_root(overlap_m, u);
    return {elastic_force_at_radius(a), damping_factor_ * std::sqrt(a)};
  }
  // Bonded: the force and, for friction, |F_elastic + 2 F_c| (LAMMPS pair granular's JKR load).
  NormalForce bonded(double overlap_m, double normal_velocity_m_per_s) const {
    const double a = contact_radius(overlap_m);
    const double elastic = elastic_force_at_radius(a);
    return {elastic - damping_factor_ * std::sqrt(a) * normal_velocity_m_per_s, BondTransition::none,
            std::abs(elastic + 2.0 * pull_off_force()), true, a};
  }
  // Would an unbonded pair at this overlap form a bond (touch)?
  bool touches(double overlap_m) const { return overlap_m >= -touch_tolerance_m_; }

 private:
  double overlap_at(double alpha) const { return overlap_scale_m_ * (alpha * alpha - 2.0 * std::sqrt(alpha)); }

  HertzJkrParams params_;
  double radius_scale_m_ = 0.0;
  double overlap_scale_m_ = 0.0;
  double force_scale_n_ = 0.0;
  double rupture_overlap_m_ = 0.0;
  double touch_tolerance_m_ = 0.0;
  double touch_reach_squared_ = 0.0;
  double damping_factor_ = 0.0;  // F_d = -damping_factor sqrt(a) v_n
};

}  // namespace dem
