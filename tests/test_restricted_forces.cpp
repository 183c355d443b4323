// In restricted mode (the hybrid's event-driven intervals, System::restrict_to) the forces
// read the velocities of the stepped particles only. The multirate step relies on it: it
// swaps the whole arrays of velocities and predicted velocities around the force evaluation,
// and only the stepped particles' predictions are current (integrators/src/multirate.cpp).
// Checked by poisoning: two identical systems, restricted alike; in one the velocities of the
// particles not stepped are NaN. The stepped particles' forces must be the same bits in both.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "dem/integrators/integrator.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"

using namespace dem;

namespace {

std::string scene_path(const std::string& name) { return std::string(DEM_SOURCE_DIR) + "/data/scenes/" + name; }

// The stepped set the hybrid would have at least: every cohesive particle, here with the
// lower half of the bed's half x < L_x / 2, so that many listed pairs join a stepped particle to
// one that is not, and the wall's particles are stepped on one side and not on the other.
std::vector<std::uint32_t> lower_quarter_and_cohesive(const System& system) {
  const ParticleArrays& p = system.particles();
  std::vector<double> z;
  for (const Vec3& x : p.position) z.push_back(x.z);
  std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
  const double median = z[z.size() / 2];
  std::vector<std::uint8_t> stepped(p.size(), 0);
  const double half_x = 0.5 * system.scene().x_length_m;
  for (std::size_t i = 0; i < p.size(); ++i) stepped[i] = p.position[i].z < median && p.position[i].x < half_x;
  for (const std::uint32_t i : system.cohesive_particles()) stepped[i] = 1;
  std::vector<std::uint32_t> active;
  for (std::uint32_t i = 0; i < p.size(); ++i)
    if (stepped[i]) active.push_back(i);
  return active;
}

}  // namespace

TEST_CASE("restricted mode: the forces read the stepped particles' velocities only") {
  // Fixed steps first, to a state with contacts: the paper's lattice starts touching at rest
  // (no linear contact has overlap > 0, no velocity is read), the gas's particles apart (a
  // lattice of spacing 2 d). The gas smaller (1024 particles) and faster (2 m/s), so that it
  // has collisions by 5e-5 s.
  struct Case {
    std::string name;
    std::vector<std::string> overrides;
    double run_to_s;
  };
  const std::vector<Case> cases = {
      {"paper.toml", {"integrator.kind=fixed"}, 1e-5},
      {"paper_friction.toml", {"integrator.kind=fixed"}, 1e-5},
      {"granular_gas.toml", {"integrator.kind=fixed", "particles.lattice.counts=[8,8,16]", "particles.lattice.speed=2.0"},
       5e-5}};
  for (const Case& c : cases) {
    const std::string& name = c.name;
    CAPTURE(name);
    const Scene scene = load_scene_file(scene_path(name), c.overrides);
    System clean(scene), poisoned(scene);
    for (System* s : {&clean, &poisoned}) {
      auto integrator = make_integrator(scene, *s);
      while (integrator->advance_to(*s, c.run_to_s, 1'000'000) > 0) {
      }
    }
    const std::vector<std::uint32_t> active = lower_quarter_and_cohesive(clean);
    std::vector<std::uint8_t> is_active(clean.particles().size(), 0);
    for (const std::uint32_t i : active) is_active[i] = 1;
    clean.restrict_to(active);
    poisoned.restrict_to(active);
    for (std::size_t i = 0; i < is_active.size(); ++i)
      if (!is_active[i]) poisoned.particles().velocity[i] = Vec3{NAN, NAN, NAN};
    clean.compute_forces(ForceGroup::slow);
    poisoned.compute_forces(ForceGroup::slow);
    const ParticleArrays& a = clean.particles();
    const ParticleArrays& b = poisoned.particles();
    // Every particle's force and torque: the stepped ones' are evaluated anew, the others' are
    // left as they were (restricted mode neither clears nor writes them).
    std::size_t loaded = 0, differing = 0, not_finite = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      loaded += is_active[i] && norm(a.force[i]) > 0.0;
      differing += std::memcmp(&a.force[i], &b.force[i], sizeof(Vec3)) != 0;
      not_finite += !std::isfinite(norm(b.force[i]));
      if (a.rotates()) {
        differing += std::memcmp(&a.torque[i], &b.torque[i], sizeof(Vec3)) != 0;
        not_finite += !std::isfinite(norm(b.torque[i]));
      }
    }
    MESSAGE(name << ": " << active.size() << " of " << a.size() << " particles stepped, " << loaded
                 << " of them with a force");
    // Not vacuous: stepped particles in contacts (the slow forces hold no gravity).
    CHECK(loaded > 0);
    CHECK(not_finite == 0);
    CHECK(differing == 0);
  }
}
