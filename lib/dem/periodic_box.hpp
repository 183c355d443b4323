#pragma once
// The box is periodic in x and y (docs/physics.md): a pair vector's nearest image.
#include <cmath>

#include "dem/vec3.hpp"

namespace dem {

// d reduced to its nearest periodic image: |result| <= length / 2.
inline double minimum_image(double d, double length) { return d - length * std::round(d / length); }

// r_i - r_j as the nearest image in x and y (z is bounded by walls, not periodic).
inline Vec3 minimum_image(const Vec3& d, double x_length, double y_length) {
  return {minimum_image(d.x, x_length), minimum_image(d.y, y_length), d.z};
}

// A coordinate wrapped into [0, length) (the cell binning's: a particle's periodic position).
inline double wrapped_into_box(double coordinate, double length) {
  double wrapped = coordinate - length * std::floor(coordinate / length);
  if (wrapped >= length) wrapped -= length;  // floor round-off at the upper edge
  if (wrapped < 0.0) wrapped = 0.0;
  return wrapped;
}

}  // namespace dem
