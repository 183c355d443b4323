// The wall's motion kinds (dem/forces/wall_motion.hpp): analytic values, finite-difference
// consistency, the interval bound the integrators certify free flight with, and a particle
// bouncing on a wall driven by a sum of sinusoids, every integrator against the ARKODE
// reference.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "dem/forces/wall_motion.hpp"
#include "dem/integrators/arkode_reference.hpp"
#include "dem/integrators/hybrid.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/system.hpp"
#include "scene_builders.hpp"

using namespace dem;
using namespace dem::test;

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kEps = std::numeric_limits<double>::epsilon();

// The paper's wall at phi = 17 (offset = A, phase -pi/2: at its lowest, z = 0, at t = 0).
SinusoidalMotion paper_wall() { return {6.5623e-4, 6.5623e-4, 100.0, -0.5 * std::numbers::pi}; }

// A fundamental and two further terms, one not a multiple of the fundamental.
SumOfSinusoids three_terms() {
  return SumOfSinusoids(1e-4, {{5e-5, 100.0, 0.3}, {-2e-5, 300.0, 1.1}, {7e-6, 1234.5, -2.0}});
}

// Bounds on |z'''| and on |z| of a sum of sinusoids, for the finite-difference tolerances.
double third_derivative_bound(const SumOfSinusoids& m) {
  double j = 0.0;
  for (const auto& term : m.terms()) j += std::abs(term.amplitude_m) * std::pow(kTwoPi * term.frequency_hz, 3);
  return j;
}
double fourth_derivative_bound(const SumOfSinusoids& m) {
  double j = 0.0;
  for (const auto& term : m.terms()) j += std::abs(term.amplitude_m) * std::pow(kTwoPi * term.frequency_hz, 4);
  return j;
}
double scale_of(const SumOfSinusoids& m) {
  double z = std::abs(m.offset());
  for (const auto& term : m.terms()) z += std::abs(term.amplitude_m);
  return z;
}

SumOfSinusoids as_sum(const SinusoidalMotion& s) {
  return SumOfSinusoids(s.offset(), {{s.amplitude(), s.frequency(), s.phase()}});
}

// The largest position and |velocity| sampled at `samples` + 1 evenly spaced times of [t0, t1].
struct Sampled {
  double highest = -std::numeric_limits<double>::infinity();
  double fastest = 0.0;
};
Sampled sample(const WallMotion& m, double t0, double t1, int samples) {
  Sampled s;
  for (int k = 0; k <= samples; ++k) {
    const double t = k == samples ? t1 : t0 + (t1 - t0) * k / samples;
    s.highest = std::max(s.highest, m.position(t));
    s.fastest = std::max(s.fastest, std::abs(m.velocity(t)));
  }
  return s;
}

}  // namespace

TEST_CASE("SinusoidalMotion: the paper's closed forms, bit for bit") {
  const SinusoidalMotion m = paper_wall();
  const double w = kTwoPi * 100.0;
  for (const double t : {0.0, 1.3e-3, 2.5e-3, 7.77e-3, 0.0123, 0.5}) {
    CAPTURE(t);
    // The same expressions as the sinusoid of docs/physics.md, evaluated in the same order:
    // equal to the last bit (the paper's event log depends on them).
    CHECK(m.position(t) == 6.5623e-4 + 6.5623e-4 * std::sin(w * t - 0.5 * std::numbers::pi));
    CHECK(m.velocity(t) == 6.5623e-4 * w * std::cos(w * t - 0.5 * std::numbers::pi));
    // Acceleration -A w^2 sin(w t + phase), to round-off: 4 eps of A w^2.
    CHECK(std::abs(m.acceleration(t) + 6.5623e-4 * w * w * std::sin(w * t - 0.5 * std::numbers::pi)) <
          4.0 * kEps * 6.5623e-4 * w * w);
  }
  CHECK(m.position(0.0) == 0.0);  // at its lowest at t = 0
  CHECK(m.highest_position() == 2.0 * 6.5623e-4);
  CHECK(m.top_speed() == std::abs(6.5623e-4 * w));
  MESSAGE(m.description());
  const SinusoidalMotion rest;
  CHECK(rest.position(0.37) == 0.0);
  CHECK(rest.velocity(0.37) == 0.0);
  CHECK(rest.acceleration(0.37) == 0.0);
  CHECK(rest.highest_position(0.1, 0.2) == 0.0);
  CHECK(rest.top_speed() == 0.0);
  MESSAGE(rest.description());
}

TEST_CASE("SumOfSinusoids: the closed forms, and a single term equals the sinusoid") {
  const SumOfSinusoids m = three_terms();
  for (const double t : {0.0, 1.3e-3, 2.5e-3, 7.77e-3, 0.0123}) {
    CAPTURE(t);
    double z = 1e-4, v = 0.0, a = 0.0;
    for (const auto& term : m.terms()) {
      const double w = kTwoPi * term.frequency_hz;
      z += term.amplitude_m * std::sin(w * t + term.phase_rad);
      v += term.amplitude_m * w * std::cos(w * t + term.phase_rad);
      a -= term.amplitude_m * w * w * std::sin(w * t + term.phase_rad);
    }
    // Round-off of a sum of 4 terms of size up to the scale: 8 eps of it.
    CHECK(std::abs(m.position(t) - z) < 8.0 * kEps * scale_of(m));
    CHECK(std::abs(m.velocity(t) - v) < 8.0 * kEps * m.top_speed());
    CHECK(std::abs(m.acceleration(t) - a) < 8.0 * kEps * fourth_derivative_bound(m) / (kTwoPi * 100.0));
  }
  CHECK(m.highest_position() >= 1e-4 + 5e-5 + 2e-5 + 7e-6);
  CHECK(m.highest_position() <= (1e-4 + 5e-5 + 2e-5 + 7e-6) * (1.0 + 8.0 * kEps));
  const double top = kTwoPi * (5e-5 * 100.0 + 2e-5 * 300.0 + 7e-6 * 1234.5);
  CHECK(m.top_speed() >= top);
  CHECK(m.top_speed() <= top * (1.0 + 8.0 * kEps));
  MESSAGE(m.description());

  // One term: the sinusoid's values to round-off (2 eps of the scale).
  const SinusoidalMotion s = paper_wall();
  const SumOfSinusoids one = as_sum(s);
  for (const double t : {0.0, 1.3e-3, 4.1e-3}) {
    CHECK(std::abs(one.position(t) - s.position(t)) < 2.0 * kEps * 2.0 * s.highest_position());
    CHECK(std::abs(one.velocity(t) - s.velocity(t)) < 2.0 * kEps * s.top_speed());
  }
}

TEST_CASE("wall motions: velocity and acceleration are the derivatives (central differences)") {
  // Central difference (f(t+h) - f(t-h)) / 2h of f = z: truncation error at most
  // h^2/6 max|z'''|, round-off at most 2 eps max|z| / (2h) x 2 (both values rounded, with
  // their sums). With h = 1e-7 s: truncation 2e-14 max|z'''|, round-off 2.2e-9 max|z|. The
  // same for f = v against a with |z''''| and max|v|. The check allows twice the sum.
  const double h = 1e-7;
  auto check = [&](const WallMotion& m, const SumOfSinusoids& as_terms) {
    const double j3 = third_derivative_bound(as_terms), j4 = fourth_derivative_bound(as_terms);
    const double z_max = scale_of(as_terms), v_max = m.top_speed();
    const double v_bound = 2.0 * (h * h / 6.0 * j3 + 2.0 * kEps * z_max / h);
    const double a_bound = 2.0 * (h * h / 6.0 * j4 + 2.0 * kEps * v_max / h);
    double worst_v = 0.0, worst_a = 0.0;
    for (int k = 0; k < 200; ++k) {
      const double t = 1.7e-4 * k;
      const double dz = (m.position(t + h) - m.position(t - h)) / (2.0 * h);
      const double dv = (m.velocity(t + h) - m.velocity(t - h)) / (2.0 * h);
      worst_v = std::max(worst_v, std::abs(dz - m.velocity(t)) / v_bound);
      worst_a = std::max(worst_a, std::abs(dv - m.acceleration(t)) / a_bound);
    }
    MESSAGE(m.description() << ": worst difference / bound: velocity " << worst_v << ", acceleration " << worst_a);
    CHECK(worst_v < 1.0);
    CHECK(worst_a < 1.0);
  };
  const SinusoidalMotion s = paper_wall();
  check(s, as_sum(s));
  const SumOfSinusoids m = three_terms();
  check(m, m);
}

TEST_CASE("wall motions: highest_position over an interval bounds the sampled maximum") {
  // 3000 random intervals from 1e-7 s (shorter than a hybrid interval) to 3e-2 s (three
  // fundamental periods), at random starts up to 1 s; each sampled at 400 points.
  std::mt19937_64 rng(20261215);
  std::uniform_real_distribution<double> start(0.0, 1.0), log_length(std::log(1e-7), std::log(3e-2));
  const SinusoidalMotion s = paper_wall();
  const SumOfSinusoids m = three_terms();
  int violations_sinusoid = 0, violations_sum = 0, not_tight = 0, above_global = 0, above_lipschitz = 0;
  double worst_sinusoid_gap = 0.0, mean_sum_gap = 0.0;
  constexpr int kIntervals = 3000, kSamples = 400;
  for (int k = 0; k < kIntervals; ++k) {
    const double t0 = start(rng);
    const double t1 = t0 + std::exp(log_length(rng));
    const double dt = (t1 - t0) / kSamples;

    const Sampled sampled_s = sample(s, t0, t1, kSamples);
    const double bound_s = s.highest_position(t0, t1);
    violations_sinusoid += bound_s < sampled_s.highest;
    // Exact for the sinusoid: above the samples by at most the sampling error of a crest,
    // A (w dt / 2)^2 / 2 (the nearest sample is within dt/2 of it), plus round-off.
    const double w = s.angular_frequency();
    const double sampling_error = 0.5 * s.amplitude() * std::pow(0.5 * w * dt, 2) + 4.0 * kEps * s.highest_position();
    not_tight += bound_s - sampled_s.highest > sampling_error;
    worst_sinusoid_gap = std::max(worst_sinusoid_gap, (bound_s - sampled_s.highest) / sampling_error);

    const Sampled sampled_m = sample(m, t0, t1, kSamples);
    const double bound_m = m.highest_position(t0, t1);
    violations_sum += bound_m < sampled_m.highest;
    above_global += bound_m > m.highest_position();
    // Never looser than the first-order bound min(z(t0), z(t1)) + V (t1 - t0) (each term
    // rises by at most |A_k w_k| (t1 - t0) from either end), beyond its round-off margin.
    const double lipschitz = std::min(m.position(t0), m.position(t1)) + m.top_speed() * (t1 - t0);
    above_lipschitz += bound_m > lipschitz + 16.0 * kEps * scale_of(m) * std::max(1.0, kTwoPi * 1234.5 * t1);
    mean_sum_gap += (bound_m - sampled_m.highest) / kIntervals;
  }
  MESSAGE("sinusoid: largest (bound - sampled max) / sampling error " << worst_sinusoid_gap
                                                                       << "; sum: mean bound - sampled max "
                                                                       << mean_sum_gap << " m");
  CHECK(violations_sinusoid == 0);
  CHECK(not_tight == 0);
  CHECK(violations_sum == 0);
  CHECK(above_global == 0);
  CHECK(above_lipschitz == 0);
  // Intervals that hit a crest exactly at an end, and empty intervals.
  CHECK(s.highest_position(0.0025, 0.0025) == s.position(0.0025));
  CHECK(m.highest_position(0.01, 0.01) >= m.position(0.01));
}

TEST_CASE("wall motions: top_speed bounds the sampled speed") {
  const SinusoidalMotion s = paper_wall();
  const SumOfSinusoids m = three_terms();
  // One second sampled every 1e-6 s (1e6 samples).
  const Sampled sampled_s = sample(s, 0.0, 1.0, 1000000);
  const Sampled sampled_m = sample(m, 0.0, 1.0, 1000000);
  CHECK(sampled_s.fastest <= s.top_speed());
  CHECK(sampled_m.fastest <= m.top_speed());
  // The sinusoid's is its maximum: the samples come within (w dt)^2 / 8 of it.
  CHECK(sampled_s.fastest >= s.top_speed() * (1.0 - std::pow(s.angular_frequency() * 1e-6, 2) / 8.0 - 4.0 * kEps));
  MESSAGE("sum of sinusoids: sampled max |v| " << sampled_m.fastest << " m/s, bound " << m.top_speed() << " m/s");
}

TEST_CASE("make_wall_motion: the kind the scene asks for") {
  Scene scene = empty_box();
  scene.bottom_wall = BottomWallSettings{.stiffness_n_per_m = paper_stiffness()};
  {
    const auto rest = make_wall_motion(scene);  // walls.bottom without [vibration]
    const auto* sinusoid = dynamic_cast<const SinusoidalMotion*>(rest.get());
    REQUIRE(sinusoid != nullptr);
    CHECK(rest->position(0.123) == 0.0);
    CHECK(rest->top_speed() == 0.0);
  }
  VibrationSettings v;
  v.frequency_hz = 100.0;
  v.amplitude_m = 6.5623e-4;
  v.offset_m = 6.5623e-4;
  v.phase_rad = -0.5 * std::numbers::pi;
  scene.vibration = v;
  {
    const auto paper = make_wall_motion(scene);
    const auto* sinusoid = dynamic_cast<const SinusoidalMotion*>(paper.get());
    REQUIRE(sinusoid != nullptr);
    CHECK(sinusoid->offset() == v.offset_m);
    CHECK(sinusoid->amplitude() == v.amplitude_m);
    CHECK(sinusoid->frequency() == v.frequency_hz);
    CHECK(sinusoid->phase() == v.phase_rad);
  }
  scene.vibration->harmonics = {{300.0, 1e-4, 0.5}, {50.0, 2e-5, 0.0}};
  {
    const auto sum = make_wall_motion(scene);
    const auto* terms = dynamic_cast<const SumOfSinusoids*>(sum.get());
    REQUIRE(terms != nullptr);
    CHECK(terms->offset() == v.offset_m);
    REQUIRE(terms->terms().size() == 3);
    CHECK(terms->terms()[0].frequency_hz == 100.0);
    CHECK(terms->terms()[1].frequency_hz == 300.0);
    CHECK(terms->terms()[1].amplitude_m == 1e-4);
    CHECK(terms->terms()[1].phase_rad == 0.5);
    CHECK(terms->terms()[2].frequency_hz == 50.0);
  }
}

namespace {

// One particle released at rest 1e-5 m above the highest point of a wall driven by a
// fundamental (100 Hz, 2e-5 m) and a third harmonic (300 Hz, 1e-5 m, phase 0.7): the
// harmonic lifts the wall up to 1e-5 m above the fundamental's crest. Elastic wall (no
// dashpot), gravity; no other particle.
// Three wall contacts in 0.021 s (the ARKODE reference's touches are counted below). The
// run stops there: a ball on a vibrating wall is chaotic, and a difference in a rebound
// velocity grows with each contact (measured: by 10x per contact after the third).
constexpr double kBounceEnd = 0.021;
constexpr double kSampleInterval = 1e-4;

Scene bounce_on_two_sinusoids() {
  Scene s = empty_box();
  s.gravity_m_per_s2 = 9.81;
  s.bottom_wall = BottomWallSettings{.stiffness_n_per_m = paper_stiffness()};
  VibrationSettings v;
  v.frequency_hz = 100.0;
  v.amplitude_m = 2e-5;
  v.offset_m = 3e-5;  // the wall stays above z = 0
  v.harmonics = {{300.0, 1e-5, 0.7}};
  s.vibration = v;
  const double wall_top = 3e-5 + 2e-5 + 1e-5;
  s.particles = {particle({1e-3, 1e-3, wall_top + kRadius + 1e-5})};
  s.end_time_s = kBounceEnd;
  return s;
}

struct Track {
  std::vector<double> z, vz;  // at k kSampleInterval, k = 1..
};

Track track_reference(const Scene& scene, std::size_t& wall_touches) {
  ArkodeReference ref(scene);
  Track track;
  for (int k = 1; k * kSampleInterval <= kBounceEnd * (1.0 + 1e-12); ++k) {
    ref.advance_to(k * kSampleInterval);
    track.z.push_back(ref.positions()[0].z);
    track.vz.push_back(ref.velocities()[0].z);
  }
  wall_touches = 0;
  for (const ContactEvent& e : ref.contact_events()) wall_touches += e.kind == ContactEventKind::wall_touch;
  return track;
}

Track track_engine(Scene scene, IntegratorKind kind, HybridStats* hybrid_stats = nullptr) {
  scene.integrator = kind;
  System system(scene);
  auto integrator = make_integrator(scene, system);
  Track track;
  for (int k = 1; k * kSampleInterval <= kBounceEnd * (1.0 + 1e-12); ++k) {
    while (integrator->advance_to(system, k * kSampleInterval, 1'000'000) > 0) {
    }
    track.z.push_back(system.particles().position[0].z);
    track.vz.push_back(system.particles().velocity[0].z);
  }
  if (hybrid_stats) *hybrid_stats = dynamic_cast<const Hybrid&>(*integrator).hybrid_stats();
  return track;
}

// The largest differences of two tracks: |z - z_ref| over all samples, and |v_z - v_ref| over
// the samples where the reference is in free flight (more than 1e-7 m above the wall: a
// contact lasts 2.2e-6 s, and inside it the velocity turns over at 2e4 m/s^2, so a timing
// difference of round-off size would show as a large velocity difference there).
struct TrackDifference {
  double z = 0.0, vz = 0.0;
};
TrackDifference difference(const Track& a, const Track& ref, const WallMotion& wall) {
  TrackDifference d;
  for (std::size_t k = 0; k < ref.z.size(); ++k) {
    d.z = std::max(d.z, std::abs(a.z[k] - ref.z[k]));
    const double t = static_cast<double>(k + 1) * kSampleInterval;
    if (ref.z[k] - kRadius - wall.position(t) > 1e-7) d.vz = std::max(d.vz, std::abs(a.vz[k] - ref.vz[k]));
  }
  return d;
}

}  // namespace

TEST_CASE("a particle bouncing on a wall driven by a sum of sinusoids: every integrator against ARKODE") {
  const Scene scene = bounce_on_two_sinusoids();
  const auto wall = make_wall_motion(scene);
  REQUIRE(dynamic_cast<const SumOfSinusoids*>(wall.get()) != nullptr);
  std::size_t touches = 0;
  const Track ref = track_reference(scene, touches);
  double fastest = 0.0;
  for (const double v : ref.vz) fastest = std::max(fastest, std::abs(v));
  const Track fixed = track_engine(scene, IntegratorKind::fixed);
  const Track multirate = track_engine(scene, IntegratorKind::multirate);
  HybridStats stats;
  const Track hybrid = track_engine(scene, IntegratorKind::hybrid, &stats);
  const TrackDifference d_fixed = difference(fixed, ref, *wall);
  const TrackDifference d_multirate = difference(multirate, ref, *wall);
  const TrackDifference d_hybrid = difference(hybrid, ref, *wall);
  const TrackDifference d_hybrid_fixed = difference(hybrid, fixed, *wall);
  MESSAGE(touches << " wall contacts, max |v_z| " << fastest << " m/s; against ARKODE: fixed |dz| " << d_fixed.z
                  << " m, |dv| " << d_fixed.vz << " m/s; multirate " << d_multirate.z << " m, " << d_multirate.vz
                  << " m/s; hybrid " << d_hybrid.z << " m, " << d_hybrid.vz << " m/s; hybrid against fixed "
                  << d_hybrid_fixed.z << " m, " << d_hybrid_fixed.vz << " m/s; hybrid: " << stats.intervals
                  << " event-driven intervals, " << stats.free_particle_steps << " ballistic particle-steps, "
                  << stats.certification_failures << " certification failures");
  CHECK(touches == 3);
  // Bounds: within a linear contact velocity Verlet's relative error is of order
  // (omega dt)^2 = (pi/50)^2 = 3.9e-3 (dt = t_c/50, the step of every integrator in a
  // contact), so |dv| < 3.9e-3 max |v_z| after the contacts, and the position drifts by at
  // most that velocity over the run, |dz| < 3.9e-3 max |v_z| t_end. (Measured: far below, see
  // the message.) A wall that lost its harmonic in the engine or in the reference would be
  // off by up to 1e-5 m in position at every contact, and a hybrid that certified a particle
  // free through a wall contact would let it fall through the wall: both far outside.
  const double velocity_bound = std::pow(std::numbers::pi / 50.0, 2) * fastest;
  const double position_bound = velocity_bound * kBounceEnd;
  for (const TrackDifference& d : {d_fixed, d_multirate, d_hybrid, d_hybrid_fixed}) {
    CHECK(d.vz < velocity_bound);
    CHECK(d.z < position_bound);
  }
  CHECK(stats.intervals > 0);  // the event-driven path was taken
  CHECK(stats.certification_failures == 0);
}
