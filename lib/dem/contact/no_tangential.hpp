#pragma once
// No tangential force: smooth spheres (the paper's).
#include <array>
#include <string_view>

#include "dem/contact/contact_force.hpp"
#include "dem/contact/contact_geometry.hpp"
#include "dem/contact/law_catalog.hpp"
#include "dem/contact/law_context.hpp"

namespace dem {

struct NoTangential {
  static constexpr std::string_view kName = "none";
  static constexpr std::string_view kSummary = "no tangential force (smooth spheres)";
  static constexpr std::array<LawParameter, 0> kParameters{};
  static constexpr bool kActive = false;
  using History = NoHistory;
  static NoTangential from(const LawContext&) { return {}; }
};

// No rolling resistance.
struct NoRolling {
  static constexpr std::string_view kName = "none";
  static constexpr std::string_view kSummary = "no rolling resistance";
  static constexpr std::array<LawParameter, 0> kParameters{};
  static constexpr bool kActive = false;
  using History = NoHistory;
  static NoRolling from(const LawContext&) { return {}; }
};

// Keeps a spring displacement in the current tangent plane with its length (the contact
// turned since the last evaluation): LAMMPS pair granular's history rotation.
inline Vec3 in_tangent_plane(const Vec3& displacement, const Vec3& normal) {
  const double length_squared = norm_squared(displacement);
  if (length_squared == 0.0) return displacement;
  const Vec3 projected = displacement - normal * dot(displacement, normal);
  const double projected_squared = norm_squared(projected);
  return projected_squared > 0.0 ? projected * std::sqrt(length_squared / projected_squared) : Vec3{};
}

// A spring-dashpot force F = -k xi - gamma v with a Coulomb-like slider |F| <= limit. On
// sliding the force is cut to the limit and the spring set to the length that gives it
// (xi = -(F + gamma v) / k), as LAMMPS does: `xi` is updated.
inline Vec3 spring_dashpot_slider(Vec3& xi, const Vec3& velocity, double stiffness, double damping, double limit) {
  Vec3 f = xi * (-stiffness) - velocity * damping;
  const double f_squared = norm_squared(f);
  if (f_squared > limit * limit) {
    f *= limit / std::sqrt(f_squared);
    xi = stiffness > 0.0 ? (f + velocity * damping) * (-1.0 / stiffness) : Vec3{};
  }
  return f;
}

}  // namespace dem
