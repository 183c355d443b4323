#pragma once
// The JKR sub-step as a property of the bonded orbit, not of the phase on it.
//
// A bonded pair moves in the one-dimensional potential U(delta) (the JKR elastic work) with
// energy E = (1/2) m* delta'^2 + U(delta). Measured from the well's bottom (zero load,
// delta_0), E bounds the whole orbit: the speed |delta'| <= v_max = sqrt(2 E / m*), the overlap
// delta <= delta_max with U(delta_max) - U(delta_0) = E, and, the JKR stiffness F'(delta)
// growing with the overlap on the bonded branch, the stiffness F' <= k_max = F'(delta_max).
// The jerk of particle i is then at most J_i = sum over its bonds of k_max v_max / m_i, and
// velocity Verlet's local position error per sub-step (h^2/6) |a(t+h) - a(t)| <= (h^3/6) J_i
// (the estimate the sub-stepper measures, jkr_substepper.hpp).
//
// The sub-step that meets the tolerance at the orbit's worst point, chosen from these bounds,
// depends on the state only through E: it is invariant along the undamped orbit and the same
// for the orbit run backwards (E is even in the velocity). A constant-step velocity Verlet is
// symplectic and symmetric, so its energy error stays bounded, O(h^2), with no secular drift
// (backward error analysis: Hairer, Lubich & Wanner, Geometric Numerical Integration, 2nd ed.
// 2006, secs. IX.3, IX.8), whereas a step that varies with the phase on the orbit, as a local
// error controller's does, makes a drift (Calvo & Sanz-Serna 1993, SIAM J. Sci. Comput. 14,
// 936; Hairer, Lubich & Wanner sec. VIII.1).
#include <algorithm>
#include <cmath>

#include "dem/contact/hertz_jkr.hpp"

namespace dem {

struct BondedOrbitBound {
  double max_speed_m_per_s = 0.0;     // v_max: the largest |d delta / dt| on the orbit
  double max_stiffness_n_per_m = 0.0;  // k_max: F'(delta_max)
};

// The bounds of the orbit through (overlap, overlap rate) of a bonded pair of reduced mass m*.
inline BondedOrbitBound bonded_orbit_bound(const HertzJkr& law, double overlap_m, double overlap_rate_m_per_s,
                                           double reduced_mass_kg) {
  const double delta_0 = law.zero_load_overlap();
  const double energy = std::max(0.0, 0.5 * reduced_mass_kg * overlap_rate_m_per_s * overlap_rate_m_per_s +
                                          law.elastic_work(delta_0, overlap_m));
  BondedOrbitBound bound;
  bound.max_speed_m_per_s = std::sqrt(2.0 * energy / reduced_mass_kg);
  // delta_max from the closed-form work, in x = sqrt(alpha) (alpha = a / a_s): the work's
  // antiderivative (8/15) x^10 - (8/3) x^7 + 2 x^4 in units of F_s delta_s (hertz_jkr.hpp)
  // increases for x above zero load; bracketed by doubling, then bisected to 1e-12 relative.
  const auto antiderivative = [](double x) {
    const double x2 = x * x, x4 = x2 * x2;
    return x4 * ((8.0 / 15.0) * x4 * x2 - (8.0 / 3.0) * x2 * x + 2.0);
  };
  const double x_0 = std::sqrt(HertzJkr::alpha_at_zero_load());
  const double target = antiderivative(x_0) + energy / (law.force_scale() * law.overlap_scale());
  double lo = x_0, hi = 2.0 * x_0;
  while (antiderivative(hi) < target) {
    lo = hi;
    hi *= 2.0;
  }
  for (int k = 0; k < 60 && hi - lo > 1e-12 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    (antiderivative(mid) < target ? lo : hi) = mid;
  }
  bound.max_stiffness_n_per_m = law.stiffness_at_radius(hi * hi * law.radius_scale());
  return bound;
}

}  // namespace dem
