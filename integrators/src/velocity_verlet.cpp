#include "dem/integrators/velocity_verlet.hpp"

namespace dem {

namespace {

// v += (h/2) (F/m + g) for every particle; gravity is hoisted out of the loop so a scene
// without it does not pay for it.
template <bool kGravity>
void half_kick(ParticleArrays& p, double half_step, const Vec3& g) {
  const std::size_t n = p.size();
  Vec3* v = p.velocity.data();
  const Vec3* f = p.force.data();
  const double* inv_m = p.inverse_mass.data();
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 a = f[i] * inv_m[i];
    if constexpr (kGravity) a += g;
    v[i] += a * half_step;
  }
}

void half_kick(System& system, double half_step) {
  if (system.has_gravity())
    half_kick<true>(system.particles(), half_step, system.gravity());
  else
    half_kick<false>(system.particles(), half_step, {});
}

void drift(ParticleArrays& p, double step) {
  const std::size_t n = p.size();
  Vec3* x = p.position.data();
  const Vec3* v = p.velocity.data();
  for (std::size_t i = 0; i < n; ++i) x[i] += v[i] * step;
}

}  // namespace

double VelocityVerlet::step(System& system) {
  const double half = 0.5 * step_s_;
  half_kick(system, half);
  drift(system.particles(), step_s_);
  ++stats_.macro_steps;
  system.set_time(start_time_s_ + static_cast<double>(stats_.macro_steps) * step_s_);
  system.after_drift();
  system.compute_forces();
  half_kick(system, half);
  stats_.particle_steps += system.particles().size();
  ++stats_.force_evaluations;
  return step_s_;
}

}  // namespace dem
