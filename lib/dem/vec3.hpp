#pragma once
// A plain 3-vector of doubles for particle state and geometry. The hot loops work on
// arrays of these. Eigen is used where linear algebra serves: the least-squares fits of the
// analysis (dem/analysis/least_squares.hpp). Speed is not why the particle state keeps this
// type: the linear spring-dashpot pair loop over the paper's bed, written once over Vec3 and
// once over Eigen::Vector3d (`dem bench --vec3-vs-eigen`, docs/performance.md, "Vec3 or
// Eigen"), takes 0.93 to 1.02 times as long over Eigen (median of 200 interleaved pairs of
// timings, 11 runs), 0.94 to 0.98 on the fastest windows of the 8 runs at lighter load; with
// -ffp-contract=off, where the two give bitwise the same forces, 1.00 to 1.03. It stays
// because the engine, the integrators, the contact laws (their geometry, torques and spring
// histories, dem/contact/) and the readers and writers are written over it, and the checkpoint
// and pipe formats store it as three doubles: a switch would touch all of them for no
// measured gain. Rotation needs no matrices here (spheres: a scalar moment of inertia, no
// orientation), so Eigen would serve only as another vector type there too.
#include <cmath>

namespace dem {

struct Vec3 {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;

  constexpr Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
  constexpr Vec3& operator-=(const Vec3& o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
  constexpr Vec3& operator*=(double s) { x *= s; y *= s; z *= s; return *this; }
  friend constexpr Vec3 operator+(Vec3 a, const Vec3& b) { return a += b; }
  friend constexpr Vec3 operator-(Vec3 a, const Vec3& b) { return a -= b; }
  friend constexpr Vec3 operator*(Vec3 a, double s) { return a *= s; }
  friend constexpr Vec3 operator*(double s, Vec3 a) { return a *= s; }
  friend constexpr Vec3 operator-(const Vec3& a) { return {-a.x, -a.y, -a.z}; }
  friend constexpr bool operator==(const Vec3&, const Vec3&) = default;
};

constexpr double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr double norm_squared(const Vec3& a) { return dot(a, a); }
inline double norm(const Vec3& a) { return std::sqrt(norm_squared(a)); }
constexpr Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

}  // namespace dem
