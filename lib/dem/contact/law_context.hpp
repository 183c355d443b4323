#pragma once
// What a tangential or rolling law is built from: the scene's choice (its name and
// parameters) and what the two bodies in contact contribute (a material pair, or a
// material and the wall).
#include <cmath>
#include <limits>
#include <string>

#include "dem/scene/scene.hpp"

namespace dem {

struct LawContext {
  const ContactModelChoice* choice = nullptr;  // [contact.tangential] or [contact.rolling]
  std::string bodies;  // "materials bed and agglomerate", "material bed and the bottom wall": for messages
  // G* = 1 / ((2 - nu_i)/G_i + (2 - nu_j)/G_j), G = E / (2 (1 + nu)); NaN when a body has no
  // elastic constants in the scene (a law that needs them refuses to be built).
  double effective_shear_modulus_pa = std::numeric_limits<double>::quiet_NaN();
  double parameter(std::string_view key) const { return choice->parameter(key); }
};

inline double shear_modulus(double youngs_modulus_pa, double poisson_ratio) {
  return youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio));
}
inline double mixed_shear_modulus(double e1_pa, double nu1, double e2_pa, double nu2) {
  return 1.0 / ((2.0 - nu1) / shear_modulus(e1_pa, nu1) + (2.0 - nu2) / shear_modulus(e2_pa, nu2));
}

}  // namespace dem
