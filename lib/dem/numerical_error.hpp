#pragma once
// Numerical trouble found during a run: a non-finite value, an overlap beyond the stated
// bound, a speed beyond the stated bound. The message names the particles and the time.
#include <stdexcept>
#include <string>

namespace dem {

class NumericalError : public std::runtime_error {
 public:
  NumericalError(const std::string& message, double time_s) : std::runtime_error(message), time_s_(time_s) {}
  double time_s() const { return time_s_; }

 private:
  double time_s_;
};

}  // namespace dem
