// Contact histories (the tangential and rolling springs) belong to the contact, not to the
// neighbour list: they are carried across neighbour rebuilds by particle ids, with the
// tangential spring's sign turned when a rebuild lists the pair the other way round. The
// pair loop is exactly antisymmetric in i and j (IEEE negation and commutative sums), so a
// run with a rebuild every few steps must follow the same trajectory, bit for bit, as one
// that never rebuilds.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "dem/integrators/integrator.hpp"
#include "dem/system.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {

// A JKR-bonded dimer of agglomerate particles spinning about its centre in the empty box,
// with linear_coulomb friction and sds rolling resistance: a contact that lasts (the bond
// holds: the centrifugal pull m* v^2 / d ~ 4e-10 N is far below the pull-off force 6e-8 N)
// and whose springs are loaded (the particles start without spin, so the contact slips).
Scene spinning_dimer(double skin_m) {
  Scene s = empty_box();
  add_cohesion(s, JkrDamping::none);
  const double k_n = s.linear.stiffness_n_per_m;
  s.tangential = {"linear_coulomb", {{"friction", 0.3}, {"stiffness", 2.0 / 7.0 * k_n}, {"damping", 0.0}}};
  s.rolling = {"sds", {{"stiffness", k_n}, {"damping", 0.0}, {"friction", 0.01}}};
  const double c = 0.5 * s.x_length_m;
  const double v = 0.005;  // m/s, each particle, opposite, perpendicular to the bond
  s.particles = {particle({c - kRadius, c, c}, {0, v, 0}, 1), particle({c + kRadius, c, c}, {0, -v, 0}, 1)};
  s.skin_m = skin_m;
  s.end_time_s = 2e-4;
  return s;
}

template <class T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

}  // namespace

TEST_CASE("tangential and rolling histories survive neighbour rebuilds: the same trajectory bit for bit") {
  const Scene rarely = spinning_dimer(0.5 * kDiameter);  // skin/2 = 2.5e-5 m: no rebuild in the run
  const Scene often = spinning_dimer(1e-3 * kDiameter);  // skin/2 = 5e-8 m: a rebuild every ~200 steps
  System a(rarely), b(often);
  auto ia = make_integrator(rarely, a);
  auto ib = make_integrator(often, b);
  REQUIRE(a.rotates());
  const std::uint64_t builds_a = a.neighbor_search().build_count(), builds_b = b.neighbor_search().build_count();
  double largest_spin = 0.0;
  for (int k = 1; k <= 40; ++k) {
    ia->advance_to(a, k * 5e-6, 1'000'000);
    ib->advance_to(b, k * 5e-6, 1'000'000);
    largest_spin = std::max(largest_spin, norm(a.particles().angular_velocity[0]));
  }
  const std::uint64_t rebuilds_a = a.neighbor_search().build_count() - builds_a;
  const std::uint64_t rebuilds_b = b.neighbor_search().build_count() - builds_b;
  MESSAGE("rebuilds: " << rebuilds_a << " (large skin), " << rebuilds_b << " (small skin); largest spin "
                       << largest_spin << " rad/s; bonds " << a.bonds()->bond_count());
  CHECK(rebuilds_a == 0);
  CHECK(rebuilds_b >= 10);
  CHECK(a.bonds()->bond_count() == 1);  // the contact lasted the whole run
  // The friction acted: the particles, started without spin, spin now (the slip velocity
  // 2v = 0.01 m/s over the lever R = 5e-5 m gives spins of order 100 rad/s).
  CHECK(largest_spin > 1.0);
  CHECK(same_bytes(a.particles().position, b.particles().position));
  CHECK(same_bytes(a.particles().velocity, b.particles().velocity));
  CHECK(same_bytes(a.particles().angular_velocity, b.particles().angular_velocity));
  CHECK(same_bytes(a.particles().torque, b.particles().torque));
}

TEST_CASE("a frictionless scene allocates no rotation state") {
  const Scene s = spinning_dimer(0.1 * kDiameter);
  Scene smooth = s;
  smooth.tangential = {};
  smooth.rolling = {};
  System sys(smooth);
  CHECK_FALSE(sys.rotates());
  CHECK(sys.particles().angular_velocity.empty());
  CHECK(sys.particles().torque.empty());
  CHECK(sys.particles().inverse_moment_of_inertia.empty());
  System rough(s);
  CHECK(rough.particles().angular_velocity.size() == 2);
}
