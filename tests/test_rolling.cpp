// Rolling resistance (issue 10, point 2): a sphere rolling on the flat wall under gravity
// stops over the distance a constant resisting torque gives.
//
// The sphere (mass m, radius R, I = 2/5 m R^2) rolls without slipping (v = R w, the wall's
// linear_coulomb friction holds the contact point) and the sds rolling law at its slider
// limit exerts the constant torque M_r = mu_r F_N R* = mu_r m g R against the rolling (on a
// wall R* = R, F_N = m g at the static overlap). With F the friction force at the contact:
//   m dv/dt = F,   I dw/dt = -R F - M_r,   v = R w
//   =>  (I + m R^2) dw/dt = -M_r  =>  dv/dt = -M_r R / (I + m R^2) = -(5/7) mu_r g,
// so from v0 the sphere stops after s = v0^2 / (2 (5/7) mu_r g) = 7 v0^2 / (10 mu_r g).
//
// The slider is reached after the rolling spring has stretched to xi_sat = mu_r m g / k_r
// (the rolling displacement grows at v_r = R w = v); meanwhile the torque k_r xi R is below
// the limit, and the work it does over that stretch is half the limit's, so the sphere rolls
// xi_sat / 2 further than s. k_r = 1e4 N/m makes xi_sat = 1.3e-7 m, 2e-5 of s: the slider
// limit is reached within the first 1.3e-7 m of the 7 mm. (k_r enters the step's stability
// through the rolling mode sqrt(k_r / (2/5 m)) = 4400 rad/s, below the normal contact's
// sqrt(k_n / m) = 8800 rad/s that sets the step.)
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "dem/integrators/velocity_verlet.hpp"
#include "dem/system.hpp"
#include "impact_runs.hpp"

using namespace dem;
using namespace dem::test;

TEST_CASE("a sphere rolling on the wall with sds rolling resistance stops after 7 v0^2 / (10 mu_r g)") {
  const ImpactMaterial glass{"glass", 0.005, 2500.0, 4.8e10, 0.20};
  const double g = 9.81, v0 = 0.1, mu_r = 0.1, mu = 0.5;
  const double m = glass.mass_kg(), r = glass.radius_m;
  const double k_n = 1e5, k_t = 2.0 / 7.0 * k_n, k_r = 1e4;
  // Tangential dashpot at critical damping of the contact point's mode (mass 2m/7): it damps
  // the tangential spring's start-up transient; it does no work while the contact rolls.
  const double gamma_t = 2.0 * std::sqrt(2.0 / 7.0 * m * k_t);
  ImpactSetup s{glass, NormalLawKind::linear_spring_dashpot, k_n, 0.5, linear_coulomb(mu, k_t), {}, g};
  s.tangential.parameters[2].second = gamma_t;
  s.rolling = {"sds", {{"stiffness", k_r}, {"damping", 0.0}, {"friction", mu_r}}};
  Scene scene = impact_scene(s);
  BottomWallSettings wall;
  wall.stiffness_n_per_m = k_n;
  wall.restitution = 0.5;
  scene.bottom_wall = wall;
  // At the static overlap m g / k_n, at rest vertically: no bounce.
  const double c = 0.5 * scene.x_length_m;
  ParticleSpec p{{c, c, r - m * g / k_n}, {v0, 0.0, 0.0}, 0, false};
  p.angular_velocity_rad_per_s = {0.0, v0 / r, 0.0};  // v = R w_y (contact point at rest)
  scene.particles = {p};

  const double analytic = 7.0 * v0 * v0 / (10.0 * mu_r * g);
  const double slider_stretch = mu_r * m * g / k_r;
  auto stopping_distance = [&](double dt) {
    System system(scene);
    VelocityVerlet verlet(dt);
    const double x0 = system.particles().position[0].x;
    double x_previous = x0;
    double highest_slip = 0.0;
    for (long step = 0; step < 10000000; ++step) {
      x_previous = system.particles().position[0].x;
      verlet.step(system);
      const Vec3& v = system.particles().velocity[0];
      const Vec3& w = system.particles().angular_velocity[0];
      highest_slip = std::max(highest_slip, std::abs(v.x - r * w.y));
      if (v.x <= 0.0) break;  // the farthest point: the position is stationary here
    }
    MESSAGE("dt " << dt << " s: stopped after " << system.time() << " s (analytic " << v0 / (5.0 / 7.0 * mu_r * g)
                  << " s); largest contact-point slip " << highest_slip << " m/s");
    // The step at which v crosses zero: the position there differs from the farthest by
    // less than the last step's travel.
    return std::max(x_previous, system.particles().position[0].x) - x0;
  };
  const double dt = 0.05 * std::sqrt(m / k_n);  // 1/20 of the normal contact's 1/omega
  const double distance = stopping_distance(dt);
  const double distance_fine = stopping_distance(0.5 * dt);
  MESSAGE("stopping distance " << distance << " m (at dt/2: " << distance_fine << "); analytic 7 v0^2/(10 mu_r g) = "
                               << analytic << " m, rel. err " << std::abs(distance / analytic - 1.0)
                               << "; slider stretch xi_sat/2 = " << 0.5 * slider_stretch << " m");
  // The bound: 1 %.
  CHECK(std::abs(distance / analytic - 1.0) < 0.01);
  CHECK(std::abs(distance_fine / analytic - 1.0) < 0.01);
}
