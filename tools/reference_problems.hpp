#pragma once
// The ARKODE problem set: small scenes with a reference solution, used by the integrator
// tests (tests/test_integrators_vs_arkode.cpp) and the work-precision study
// (`dem study work-precision`). Paper parameters (d = 1e-4 m, rho = 1500 kg/m^3,
// E = 1e8 Pa, nu = 0.3, gamma = 0.25e-3 J/m^2, k_n = 1540.9512 N/m, e = 0.9).
#include <string>
#include <vector>

#include "dem/graph/bond_event.hpp"
#include "dem/scene/scene.hpp"

namespace dem::problems {

// Sticking velocity of the undamped paper JKR pair (force-minimum rupture), sqrt(2 W / m*).
double sticking_velocity();

// Two cohesive particles on the x axis approaching head-on at relative speed `speed`,
// 1e-9 m apart; JKR damping as given. Runs until `head_on_end_time(speed)`.
Scene head_on_jkr(double speed_m_per_s, JkrDamping damping);
double head_on_end_time(double speed_m_per_s);
// The 20 speeds of the test set: 0.5 to 1000 times the sticking velocity, geometric.
std::vector<double> head_on_speeds();

// Two prescribed cohesive particles bonded at touch, pulled apart at relative speed `speed`:
// the overlap is -speed * t, so the bond ruptures at t = -rupture_overlap / speed.
Scene pulled_dimer(double speed_m_per_s);

// Five cohesive particles in a vertical chain (touching, so bonded at t = 0), the lowest
// 0.2 d above the bottom wall, falling under gravity onto the wall vibrating at the paper's
// phi = 17 amplitude; 2e-3 s.
Scene chain_on_wall();
constexpr double kChainEndTime = 2e-3;

// What a run of a problem produced.
struct Outcome {
  std::vector<Vec3> velocity;  // id order, at the end
  std::vector<Vec3> position;
  std::vector<graph::BondEvent> bond_events;
  double wall_seconds = 0.0;
};

// The scene's own integrator (scene.integrator and its settings) to end_time.
Outcome run_engine(const Scene& scene, double end_time_s);
// The ARKODE reference at its default tolerances (rtol 1e-10).
Outcome run_reference(const Scene& scene, double end_time_s);

}  // namespace dem::problems
