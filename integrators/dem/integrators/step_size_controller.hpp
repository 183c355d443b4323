#pragma once
// Step-size control from an error estimate, kept separate from any integrator (as in
// SUNDIALS). The integrator measures a normalised error norm `err` of a trial step
// (err <= 1: within tolerance) whose local error scales as h^(order + 1); the controller
// accepts or rejects it and proposes the next step
//
//   h_next = h * clamp(safety * err^(-1/(order + 1)), shrink_limit, growth_limit)
//
// (the elementary controller; Hairer, Norsett & Wanner, Solving ODEs I, sec. II.4),
// limited to [min_step, max_step]. A rejected step is retried with h_next < h.
#include <algorithm>
#include <cmath>

namespace dem {

struct StepSizeControllerSettings {
  double order = 2.0;          // order of the method whose error is estimated
  double safety = 0.9;
  double shrink_limit = 0.2;   // never shrink by more than this factor at once
  double growth_limit = 4.0;   // never grow by more than this factor at once
  double min_step_s = 1e-15;
  double max_step_s = 1.0;
};

class StepSizeController {
 public:
  explicit StepSizeController(StepSizeControllerSettings settings = {}) : settings_(settings) {}

  const StepSizeControllerSettings& settings() const { return settings_; }
  static bool accept(double error_norm) { return error_norm <= 1.0; }

  // The next step after a trial step of size h with error norm err (accepted or not).
  double propose(double h, double error_norm) const {
    double factor = settings_.growth_limit;
    if (error_norm > 0.0) factor = settings_.safety * std::pow(error_norm, -1.0 / (settings_.order + 1.0));
    factor = std::clamp(factor, settings_.shrink_limit, settings_.growth_limit);
    return std::clamp(h * factor, settings_.min_step_s, settings_.max_step_s);
  }
  // A step at the floor that still fails the tolerance cannot be rescued.
  bool at_floor(double h) const { return h <= settings_.min_step_s; }

 private:
  StepSizeControllerSettings settings_;
};

}  // namespace dem
