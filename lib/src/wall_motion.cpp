#include "dem/forces/wall_motion.hpp"

#include <algorithm>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "dem/scene/scene.hpp"

namespace dem {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// The term's phase at t, rounded exactly as SumOfSinusoids::position rounds it.
double phase_at(const SinusoidTerm& term, double t) { return kTwoPi * term.frequency_hz * t + term.phase_rad; }

// The largest value of A sin(theta) for theta in [theta0, theta1], theta0 <= theta1: |A| if a
// crest (theta = pi/2 + 2 pi k for A > 0, 3 pi/2 + 2 pi k for A < 0) lies inside, else the
// larger end.
double highest_of_term(double amplitude, double theta0, double theta1) {
  const double at_ends = std::max(amplitude * std::sin(theta0), amplitude * std::sin(theta1));
  if (amplitude == 0.0) return at_ends;
  const double crest = amplitude > 0.0 ? 0.5 * std::numbers::pi : 1.5 * std::numbers::pi;
  const double k = std::ceil((theta0 - crest) / kTwoPi);
  return crest + k * kTwoPi <= theta1 ? std::abs(amplitude) : at_ends;
}

std::string number(double x) {
  std::ostringstream out;
  out.precision(6);
  out << x;
  return out.str();
}

std::string term_text(double amplitude, double frequency, double phase) {
  return number(amplitude) + " sin(2 pi " + number(frequency) + " t + " + number(phase) + ")";
}

}  // namespace

std::string SinusoidalMotion::description() const {
  if (amplitude_m_ == 0.0 || frequency_hz_ == 0.0) return "at rest at z = " + number(position(0.0)) + " m";
  return "sinusoid: z = " + number(offset_m_) + " + " + term_text(amplitude_m_, frequency_hz_, phase_rad_) + " m";
}

SumOfSinusoids::SumOfSinusoids(double offset_m, std::vector<SinusoidTerm> terms)
    : offset_m_(offset_m), terms_(std::move(terms)) {
  if (terms_.empty()) throw std::invalid_argument("SumOfSinusoids: at least one term");
  double scale = std::abs(offset_m_);
  double highest = offset_m_;
  for (const SinusoidTerm& term : terms_) {
    scale += std::abs(term.amplitude_m);
    highest += std::abs(term.amplitude_m);
    top_speed_ += std::abs(term.amplitude_m * kTwoPi * term.frequency_hz);
  }
  margin_m_ = static_cast<double>(terms_.size() + 2) * std::numeric_limits<double>::epsilon() * scale;
  highest_ = highest + margin_m_;
  // The velocity bound is used as a speed, not compared with computed velocities at the
  // round-off level; a relative eps per term keeps it above every computed |velocity(t)|.
  top_speed_ *= 1.0 + static_cast<double>(terms_.size() + 1) * std::numeric_limits<double>::epsilon();
}

double SumOfSinusoids::position(double t) const {
  double z = offset_m_;
  for (const SinusoidTerm& term : terms_) z += term.amplitude_m * std::sin(phase_at(term, t));
  return z;
}

double SumOfSinusoids::velocity(double t) const {
  double v = 0.0;
  for (const SinusoidTerm& term : terms_) v += term.amplitude_m * kTwoPi * term.frequency_hz * std::cos(phase_at(term, t));
  return v;
}

double SumOfSinusoids::acceleration(double t) const {
  double a = 0.0;
  for (const SinusoidTerm& term : terms_) {
    const double w = kTwoPi * term.frequency_hz;
    a -= term.amplitude_m * w * w * std::sin(phase_at(term, t));
  }
  return a;
}

double SumOfSinusoids::highest_position(double t0, double t1) const {
  double bound = offset_m_;
  for (const SinusoidTerm& term : terms_) {
    double theta0 = phase_at(term, t0), theta1 = phase_at(term, t1);
    if (theta1 < theta0) std::swap(theta0, theta1);  // a negative frequency runs the phase backwards
    bound += highest_of_term(term.amplitude_m, theta0, theta1);
    // position() may round the phase differently by an ulp or two (contracted into an FMA
    // in one place and not in another): a slope of at most |A_k| over 4 ulps of the phase.
    bound += std::abs(term.amplitude_m) * 4.0 * std::numeric_limits<double>::epsilon() *
             std::max({std::abs(theta0), std::abs(theta1), 1.0});
  }
  return std::min(bound + margin_m_, highest_);
}

std::string SumOfSinusoids::description() const {
  std::string text = "sum of " + std::to_string(terms_.size()) + " sinusoids: z = " + number(offset_m_);
  for (const SinusoidTerm& term : terms_) text += " + " + term_text(term.amplitude_m, term.frequency_hz, term.phase_rad);
  return text + " m";
}

std::unique_ptr<const WallMotion> make_wall_motion(const Scene& scene) {
  if (!scene.vibration) return std::make_unique<SinusoidalMotion>();  // at rest at z = 0
  const VibrationSettings& v = *scene.vibration;
  if (v.harmonics.empty()) return std::make_unique<SinusoidalMotion>(v.offset_m, v.amplitude_m, v.frequency_hz, v.phase_rad);
  std::vector<SinusoidTerm> terms{{v.amplitude_m, v.frequency_hz, v.phase_rad}};
  for (const Harmonic& h : v.harmonics) terms.push_back({h.amplitude_m, h.frequency_hz, h.phase_rad});
  return std::make_unique<SumOfSinusoids>(v.offset_m, std::move(terms));
}

}  // namespace dem
