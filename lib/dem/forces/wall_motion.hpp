#pragma once
// The bottom wall's prescribed vertical motion z_w(t), as an interface: the wall's contact
// force, the integrators' free-flight certificates and step limits, the speed limit of the
// blow-up check and the observables ask it, and assume no particular waveform
// (docs/physics.md, "The wall's motion").
#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

namespace dem {

struct Scene;

class WallMotion {
 public:
  virtual ~WallMotion() = default;

  virtual double position(double t) const = 0;      // z_w(t) (m)
  virtual double velocity(double t) const = 0;      // dz_w/dt (m/s)
  virtual double acceleration(double t) const = 0;  // d2z_w/dt2 (m/s^2)
  // An upper bound on z_w over all time (never below any position(t)).
  virtual double highest_position() const = 0;
  // An upper bound on z_w over [t0, t1], t0 <= t1: never below position(t) for any t in the
  // interval (the integrators certify free flight with it), and never above
  // highest_position().
  virtual double highest_position(double t0, double t1) const = 0;
  // An upper bound on |velocity(t)| over all time (the maximum where it is known exactly).
  virtual double top_speed() const = 0;
  // One line for reports and logs, e.g. "z = 0.00065623 + 0.00065623 sin(2 pi 100 t + -1.5708) m".
  virtual std::string description() const = 0;
};

// z_w(t) = offset + A sin(2 pi f t + phase): the paper's wall; with A = f = 0 a wall at rest
// at z = offset.
class SinusoidalMotion final : public WallMotion {
 public:
  SinusoidalMotion() = default;
  SinusoidalMotion(double offset_m, double amplitude_m, double frequency_hz, double phase_rad)
      : offset_m_(offset_m), amplitude_m_(amplitude_m), frequency_hz_(frequency_hz), phase_rad_(phase_rad) {}

  double offset() const { return offset_m_; }
  double amplitude() const { return amplitude_m_; }
  double frequency() const { return frequency_hz_; }
  double phase() const { return phase_rad_; }
  double angular_frequency() const { return 2.0 * std::numbers::pi * frequency_hz_; }

  double position(double t) const override {
    return offset_m_ + amplitude_m_ * std::sin(angular_frequency() * t + phase_rad_);
  }
  double velocity(double t) const override {
    const double w = angular_frequency();
    return amplitude_m_ * w * std::cos(w * t + phase_rad_);
  }
  double acceleration(double t) const override {
    const double w = angular_frequency();
    return -amplitude_m_ * w * w * std::sin(w * t + phase_rad_);
  }
  double highest_position() const override { return offset_m_ + std::abs(amplitude_m_); }
  // Exact: the larger end, or the crest if one lies inside.
  double highest_position(double t0, double t1) const override {
    const double w = angular_frequency();
    double highest = std::max(position(t0), position(t1));
    if (amplitude_m_ == 0.0 || w == 0.0) return highest;
    // Crests where w t + phase = pi/2 + 2 pi k (A > 0) or 3 pi/2 + 2 pi k (A < 0).
    const double crest_phase = amplitude_m_ > 0.0 ? 0.5 * std::numbers::pi : 1.5 * std::numbers::pi;
    const double period = 2.0 * std::numbers::pi / w;
    const double first = (crest_phase - phase_rad_) / w;
    const double k = std::ceil((t0 - first) / period);
    if (first + k * period <= t1) highest = highest_position();
    return highest;
  }
  double top_speed() const override { return std::abs(amplitude_m_ * angular_frequency()); }
  std::string description() const override;

 private:
  double offset_m_ = 0.0;
  double amplitude_m_ = 0.0;
  double frequency_hz_ = 0.0;
  double phase_rad_ = 0.0;
};

// One sinusoidal term A sin(2 pi f t + phase) of a SumOfSinusoids.
struct SinusoidTerm {
  double amplitude_m = 0.0;
  double frequency_hz = 0.0;
  double phase_rad = 0.0;
};

// z_w(t) = offset + sum_k A_k sin(2 pi f_k t + phase_k): the fundamental of [vibration]
// followed by the terms of [[vibration.harmonics]] (any frequencies, not only multiples).
class SumOfSinusoids final : public WallMotion {
 public:
  SumOfSinusoids(double offset_m, std::vector<SinusoidTerm> terms);

  double offset() const { return offset_m_; }
  const std::vector<SinusoidTerm>& terms() const { return terms_; }

  double position(double t) const override;
  double velocity(double t) const override;
  double acceleration(double t) const override;
  // offset + sum_k |A_k| (+ the round-off margin below).
  double highest_position() const override { return highest_; }
  // offset + the sum of each term's own exact maximum over [t0, t1] (the larger of its two
  // ends, or |A_k| if its phase 2 pi f_k t + phase_k passes a crest inside): the maximum of
  // a sum is at most the sum of the maxima, and for a single term it is exact. Then the
  // least of that and highest_position(). docs/physics.md ("The wall's motion") shows it is
  // never looser than the Lipschitz bound (z(t0) + z(t1) + top_speed() (t1 - t0)) / 2 for
  // short intervals, the ones the integrators ask about.
  // Round-off: a margin of (n + 2) eps (|offset| + sum_k |A_k|) for n terms is added, so
  // that the bound stays above every computed position(t) though both are sums of n + 1
  // rounded numbers, and 4 eps |A_k| max(|phase_k|, 1) per term, for a phase rounded by an
  // ulp or two otherwise than position() rounds it.
  double highest_position(double t0, double t1) const override;
  // sum_k |A_k 2 pi f_k|: a bound, reached only when the terms' velocity crests coincide.
  double top_speed() const override { return top_speed_; }
  std::string description() const override;

 private:
  double offset_m_;
  std::vector<SinusoidTerm> terms_;
  double margin_m_ = 0.0;
  double highest_ = 0.0;
  double top_speed_ = 0.0;
};

// The wall motion a scene asks for: at rest at z = 0 without [vibration]; the paper's
// SinusoidalMotion when [vibration] has no harmonics; a SumOfSinusoids otherwise.
std::unique_ptr<const WallMotion> make_wall_motion(const Scene& scene);

}  // namespace dem
