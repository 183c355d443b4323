// The step-size controller on its own: an error model err(h) = (h / h_star)^(p+1) whose
// tolerance-meeting step h_star is known.
#include <doctest/doctest.h>

#include <cmath>

#include "dem/integrators/step_size_controller.hpp"

using dem::StepSizeController;

TEST_CASE("the controller converges to the step that meets the tolerance") {
  for (const double order : {1.0, 2.0, 4.0}) {
    CAPTURE(order);
    StepSizeController c({order, 0.9, 0.2, 4.0, 1e-15, 1.0});
    const double h_star = 3.7e-8;
    const auto err = [&](double h) { return std::pow(h / h_star, order + 1.0); };
    double h = 1e-12;  // far too small: grows by the growth limit at most
    double previous = h;
    int rejections = 0;
    for (int k = 0; k < 200; ++k) {
      const double e = err(h);
      if (!StepSizeController::accept(e)) ++rejections;
      previous = h;
      h = c.propose(h, e);
      CHECK(h <= 4.0 * previous * (1.0 + 1e-15));
      CHECK(h >= 0.2 * previous * (1.0 - 1e-15));
    }
    // With err = (h/h_star)^(p+1) the proposal is h * 0.9 * (h_star/h) = 0.9 h_star in one
    // step once inside the limits: the fixed point, reached to round-off.
    CHECK(h == doctest::Approx(0.9 * h_star).epsilon(1e-12));
    CHECK(StepSizeController::accept(err(h)));
    CHECK(rejections == 0);  // approached from below, never overshooting
  }
}

TEST_CASE("a step that fails the tolerance is rejected and retried smaller") {
  StepSizeController c({2.0, 0.9, 0.2, 4.0, 1e-15, 1.0});
  CHECK_FALSE(StepSizeController::accept(8.0));
  // err = 8 for order 2: factor 0.9 * 8^(-1/3) = 0.45.
  CHECK(c.propose(1e-8, 8.0) == doctest::Approx(0.45e-8).epsilon(1e-12));
  // A huge error is limited to the shrink limit.
  CHECK(c.propose(1e-8, 1e12) == doctest::Approx(0.2e-8).epsilon(1e-12));
  // Zero error grows by the growth limit.
  CHECK(c.propose(1e-8, 0.0) == doctest::Approx(4e-8).epsilon(1e-12));
}

TEST_CASE("steps stay within the floor and the ceiling") {
  StepSizeController c({2.0, 0.9, 0.2, 4.0, 1e-12, 1e-6});
  CHECK(c.propose(5e-7, 0.0) == 1e-6);
  CHECK(c.propose(2e-12, 1e12) == 1e-12);
  CHECK(c.at_floor(1e-12));
  CHECK_FALSE(c.at_floor(2e-12));
}
