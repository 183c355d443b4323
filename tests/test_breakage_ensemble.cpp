// Replica-ensemble statistics of the breakage kinetics (dem/analysis/breakage_ensemble.hpp)
// on synthetic ensembles whose truth is known: first-order death of 33 particles, a single
// step to a plateau, hand-checkable series, and the coverage of the bootstrap interval.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "dem/analysis/breakage_ensemble.hpp"
#include "dem/random.hpp"

using dem::SplitMix64;
using dem::analysis::compare_first_order_with_step;
using dem::analysis::EnsembleFit;
using dem::analysis::EnsembleOptions;
using dem::analysis::fit_ensemble;
using dem::analysis::ModelComparison;

namespace {

constexpr int kN0 = 33;

std::vector<double> grid(int samples, double step) {
  std::vector<double> t;
  for (int i = 0; i < samples; ++i) t.push_back(step * i);
  return t;
}

struct Ensemble {
  std::vector<std::vector<double>> t, fraction;
};

// First-order breakage with the binomial noise of 33 particles: each particle lives an
// exponential time of rate k; N(t*) = max(1, particles alive), sampled every 0.005 on [0, 1].
Ensemble first_order_ensemble(std::size_t replicas, double k, std::uint64_t seed) {
  SplitMix64 rng(seed);
  const std::vector<double> t = grid(201, 0.005);
  Ensemble e;
  for (std::size_t r = 0; r < replicas; ++r) {
    std::vector<double> life(kN0);
    for (double& l : life) l = -std::log1p(-rng.uniform()) / k;  // 1 - u in (0, 1]
    std::vector<double> f;
    for (double ti : t) {
      int alive = 0;
      for (double l : life) alive += l > ti;
      f.push_back(std::max(1, alive) / double(kN0));
    }
    e.t.push_back(t);
    e.fraction.push_back(f);
  }
  return e;
}

EnsembleOptions options_33(std::size_t bootstrap, std::uint64_t seed) {
  EnsembleOptions o;
  o.fit.broken_fraction = 1.0 / kN0;
  o.bootstrap_samples = bootstrap;
  o.seed = seed;
  return o;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The step model's least RSS by brute force, every split and the plateau, two-pass sums:
// an implementation independent of the prefix sums of breakage_ensemble.cpp.
double brute_force_step_rss(const std::vector<double>& y) {
  const auto ss = [&](std::size_t a, std::size_t b) {
    double m = 0.0;
    for (std::size_t i = a; i < b; ++i) m += y[i] / static_cast<double>(b - a);
    double s = 0.0;
    for (std::size_t i = a; i < b; ++i) s += (y[i] - m) * (y[i] - m);
    return s;
  };
  double best = ss(0, y.size());
  for (std::size_t j = 1; j < y.size(); ++j) best = std::min(best, ss(0, j) + ss(j, y.size()));
  return best;
}

}  // namespace

TEST_CASE("first-order ensemble of 33 particles: the rate, its interval, the model comparison") {
  // Replica count: the rate from 33 R exponential lifetimes has a relative standard error
  // 1/sqrt(33 R) at best (maximum likelihood); least squares on ln N is less efficient. A
  // prototype of this construction (200 ensembles of 400 replicas) measured relative
  // standard deviations of 1.3 % (pooled) and 1.4 % (mean of per-replica k_d), against
  // 1/sqrt(33 * 400) = 0.87 %, and biases below 0.3 %. R = 2000 makes them ~0.6 %: the 2 %
  // tolerance is over 3 standard deviations, so a correct implementation passes for any
  // seed, while a window running into the floor (k_d ~ 3) fails. A smaller bias, such as the
  // -1.7 % of ending the mean curve's window at m <= 2/N0, is caught here (if at all) by the
  // interval, which is ~1 % wide on either side.
  const double k = 8.0;
  const std::size_t R = 2000, B = 200;
  const Ensemble e = first_order_ensemble(R, k, 20240611);
  const EnsembleFit fit = fit_ensemble(e.t, e.fraction, options_33(B, 1));

  REQUIRE(fit.replicas == R);
  // A fit has fewer than 3 points only if at most one particle is left at t* = 0.025:
  // probability ~5e-23 per replica.
  CHECK(fit.valid_fits == R);
  REQUIRE(fit.pooled.valid);
  MESSAGE("pooled k_d = " << fit.pooled_k_d.estimate << " [" << fit.pooled_k_d.low << ", " << fit.pooled_k_d.high
                          << "] from " << fit.pooled_resamples << " resamples, window " << fit.pooled.t_star_first
                          << ".." << fit.pooled.t_star_last << " (" << fit.pooled.points << " points, floor share "
                          << fit.pooled_floor_share << "); mean k_d = " << fit.mean_k_d.estimate << " ["
                          << fit.mean_k_d.low << ", " << fit.mean_k_d.high << "]");
  CHECK(fit.pooled_k_d.estimate == fit.pooled.k_d);
  CHECK(fit.pooled_k_d.estimate == doctest::Approx(k).epsilon(0.02));
  CHECK(fit.mean_k_d.estimate == doctest::Approx(k).epsilon(0.02));
  // A 95 % interval: it misses k for 1 seed in 20 by design; the coverage case below checks
  // the rate of misses.
  CHECK(fit.pooled_k_d.low <= k);
  CHECK(fit.pooled_k_d.high >= k);
  CHECK(fit.mean_k_d.low <= k);
  CHECK(fit.mean_k_d.high >= k);
  CHECK(fit.pooled_resamples == B);  // every resampled mean curve has a long window
  CHECK(fit.mean_k_d_resamples == B);
  CHECK(fit.pooled.reached_broken);  // the window ended at the floor share, not at t* = 1
  CHECK(fit.pooled_floor_share > 0.02);
  CHECK(fit.pooled_floor_share < 0.05);  // 2000 replicas: the share grows smoothly past 2 %

  // Per-replica fits of 33 particles: ln N falls in steps of ln(N/(N-1)), large near the
  // end, so R^2 is high but not 1. Measured here: median 0.95, minimum 0.68 over the 2000
  // replicas. The median of 2000 hardly moves with the seed (0.9 is a wide margin); the
  // minimum is an extreme value and moves more (0.5). First order won on 97.6 %: the
  // losers are replicas whose decline pauses or comes in a burst, which a step fits nearly
  // as well with one more parameter; 90 % leaves room for that rate to vary with the seed
  // (the binomial sd of 2.4 % of 2000 is 0.3 %).
  std::vector<double> r2;
  for (const auto& f : fit.per_replica)
    if (f.valid && !f.constant) r2.push_back(f.r_squared);
  const double r2_median = median(r2);
  const double r2_min = *std::min_element(r2.begin(), r2.end());
  MESSAGE("per-replica R^2: median " << r2_median << ", min " << r2_min << "; first order wins " << fit.first_order_wins
                                     << " of " << fit.comparisons);
  CHECK(r2.size() == R);
  CHECK(r2_median > 0.9);
  CHECK(r2_min > 0.5);
  CHECK(fit.comparisons == R);
  CHECK(static_cast<double>(fit.first_order_wins) >= 0.9 * static_cast<double>(fit.comparisons));
  REQUIRE(fit.pooled_comparison.valid);
  CHECK(fit.pooled_comparison.first_order_wins);
  MESSAGE("mean curve: AIC first order " << fit.pooled_comparison.aic_first_order << ", step "
                                         << fit.pooled_comparison.aic_step);

  // The band at t* = 0.1 (sample 20): its half-width should be 1.96 sd of the mean of R
  // binomial fractions, sd = sqrt(p (1 - p) / (N0 R)) with p = exp(-0.8) (the max(1, .)
  // floor has weight (1 - p)^33 ~ 3e-9 there). 25 %: a 2.5 % quantile of 200 resamples is
  // uncertain by sqrt(0.025 0.975 / 200) / phi(1.96) = 0.19 sd, so the half-width by ~7 %.
  const double p = std::exp(-k * 0.1);
  const double half_width = 1.959964 * std::sqrt(p * (1.0 - p) / (kN0 * static_cast<double>(R)));
  MESSAGE("band at t* = 0.1: [" << fit.band_low[20] << ", " << fit.band_high[20] << "], half-width "
                                << 0.5 * (fit.band_high[20] - fit.band_low[20]) << " vs " << half_width);
  CHECK(0.5 * (fit.band_high[20] - fit.band_low[20]) == doctest::Approx(half_width).epsilon(0.25));
  CHECK(fit.mean[20] == doctest::Approx(p).epsilon(4.0 * half_width / 1.96 / p));  // 4 sd
  for (std::size_t i = 0; i < fit.mean.size(); ++i) {
    CHECK(fit.band_low[i] <= fit.mean[i]);
    CHECK(fit.band_high[i] >= fit.mean[i]);
  }
  CHECK(fit.band_low[0] == 1.0);  // all 33 alive at t* = 0 in every replica
  CHECK(fit.band_high[0] == 1.0);

  // At t* = 1 a particle survives with probability exp(-8) = 3.4e-4: nearly every replica
  // is down to one particle, the floor.
  CHECK(static_cast<double>(fit.broken_replicas) >= 0.99 * static_cast<double>(R));
  CHECK(fit.final_mean.estimate == doctest::Approx(1.0 / kN0).epsilon(0.01));
  CHECK(fit.final_fraction.size() == R);
}

TEST_CASE("step ensemble: one drop near t* = 0.01 to a plateau; the step model wins and k_d is ~0") {
  // Each replica drops from 33 to a plateau of 8..14 particles at a time uniform in
  // [0.005, 0.03) (so before or inside the window, which starts at 0.02), and half of them
  // lose one more particle at a time uniform in [0.3, 0.9).
  const std::size_t R = 200;
  SplitMix64 rng(77);
  const std::vector<double> t = grid(201, 0.005);
  Ensemble e;
  std::size_t expected_constant = 0;
  double expected_plateau_sum = 0.0;
  for (std::size_t r = 0; r < R; ++r) {
    const double t_drop = rng.uniform(0.005, 0.03);
    const int plateau = 8 + static_cast<int>(rng.uniform() * 7.0);
    const bool second = rng.uniform() < 0.5;
    const double t_second = rng.uniform(0.3, 0.9);
    if (t_drop <= 0.02 && !second) ++expected_constant;
    expected_plateau_sum += plateau;
    std::vector<double> f;
    for (double ti : t)
      f.push_back((ti < t_drop ? kN0 : (second && ti >= t_second ? plateau - 1 : plateau)) / double(kN0));
    e.t.push_back(t);
    e.fraction.push_back(f);
  }
  const EnsembleFit fit = fit_ensemble(e.t, e.fraction, options_33(200, 3));

  // Every replica is a step in the window: an exact step (the drop inside the window, or the
  // second change after a drop before it), a plateau (constant), or a big drop in the
  // window's first 2 samples plus a 1-particle change, which the step fits up to the small
  // change and a line fits badly. So the step model wins on every replica, not most.
  CHECK(fit.comparisons == R);
  CHECK(fit.first_order_wins == 0);
  std::size_t constant = 0;
  double worst_k_d = 0.0;
  for (std::size_t r = 0; r < R; ++r) {
    const auto& f = fit.per_replica[r];
    REQUIRE(f.valid);
    if (f.constant) {
      ++constant;
      CHECK(f.k_d == 0.0);
      CHECK(fit.per_replica_comparison[r].step_parameters == 1);  // the plateau, 1 parameter
    }
    CHECK(f.k_d >= 0.0);  // every change is a decrease
    worst_k_d = std::max(worst_k_d, f.k_d);
  }
  CHECK(constant == expected_constant);
  // Bound on k_d: over the window [0.02, 1] (197 samples, S_xx = 0.005^2 197 (197^2 - 1) / 12
  // = 15.9) a drop of Delta after the j-th sample moves the slope by Delta sum_{i >= j}
  // (x_i - mean x) / S_xx. The drop ln(33/8) = 1.42 leaves at most 2 samples before it
  // (sum <= 2 * 0.49): 0.087; the later change ln(8/7) = 0.134 at worst at the centre
  // (sum <= 98.5 * 0.245): 0.21. So 0 <= k_d <= 0.3, 1/27 of the first-order case's rate.
  MESSAGE("step ensemble: largest per-replica k_d " << worst_k_d << ", pooled k_d " << fit.pooled_k_d.estimate << " ["
                                                    << fit.pooled_k_d.low << ", " << fit.pooled_k_d.high << "], "
                                                    << constant << " constant replicas");
  CHECK(worst_k_d <= 0.3);
  REQUIRE(fit.pooled.valid);
  CHECK(fit.pooled.k_d >= 0.0);
  CHECK(fit.pooled.k_d <= 0.3);
  CHECK(fit.mean_k_d.estimate <= 0.3);

  // The mean curve: every drop has happened by the sample at t* = 0.03, so the step sits at
  // or before it, not in the later slow decline. Its plateau: the mean plateau less half a
  // particle times the chance that the second change has happened, averaged over [0.03, 1]:
  // (0.3 + 0.1) / 0.97 = 0.41 (the drawn plateaus' own mean is used). 1 %: the count of
  // second changes (Bin(200, 1/2), sd 7) moves it by 0.015 particles (0.14 %), a step at
  // 0.025 instead of 0.03 adds one point 0.36 above the plateau in ln (0.18 %), and the
  // geometric mean over time differs from the arithmetic one by ~(1.5 %)^2 / 2.
  REQUIRE(fit.pooled_comparison.valid);
  CHECK_FALSE(fit.pooled_comparison.first_order_wins);
  CHECK(fit.pooled_comparison.step_parameters == 3);
  CHECK(fit.pooled_comparison.step_t_star <= 0.03 + 1e-12);
  const double plateau = (expected_plateau_sum / R - 0.5 * 0.4 / 0.97) / kN0;
  MESSAGE("mean-curve step at t* = " << fit.pooled_comparison.step_t_star << ", plateau "
                                     << fit.pooled_comparison.plateau_fraction << " vs " << plateau << "; AIC first order "
                                     << fit.pooled_comparison.aic_first_order << ", step " << fit.pooled_comparison.aic_step);
  CHECK(fit.pooled_comparison.plateau_fraction == doctest::Approx(plateau).epsilon(0.01));
  CHECK(fit.broken_replicas == 0);
  CHECK_FALSE(fit.pooled.reached_broken);
}

TEST_CASE("compare_first_order_with_step on exact series") {
  const double floor_aic_per_point = std::log(1e-12);  // ln(max(RSS, 1e-12 n) / n) for an exact fit

  // An exact exponential: the line fits to round-off, the step does not.
  const std::vector<double> t = grid(31, 0.01);
  std::vector<double> f, y;
  for (double ti : t) f.push_back(0.9 * std::exp(-10.0 * ti));
  for (std::size_t i = 2; i < t.size(); ++i) y.push_back(std::log(f[i]));
  const ModelComparison exp_cmp = compare_first_order_with_step(t, f, {});
  REQUIRE(exp_cmp.valid);
  CHECK(exp_cmp.points == 29);  // 0.02 .. 0.30
  CHECK(exp_cmp.first_order_wins);
  CHECK(exp_cmp.rss_first_order < 1e-20);  // round-off of ln(), squared
  CHECK(exp_cmp.aic_first_order == doctest::Approx(29 * floor_aic_per_point + 4).epsilon(1e-12));
  CHECK(exp_cmp.step_parameters == 3);
  CHECK(exp_cmp.rss_step == doctest::Approx(brute_force_step_rss(y)).epsilon(1e-12));
  CHECK(exp_cmp.aic_step == doctest::Approx(29 * std::log(exp_cmp.rss_step / 29) + 6).epsilon(1e-12));

  // An exact step at t* = 0.06, 0.5 -> 0.25; window 0.02 .. 0.10 (9 points: 4 before, 5
  // after). The line's residual: S_yy - S_xy^2 / S_xx with Delta = ln 2, indices j = 0..8:
  // S_yy = Delta^2 4 5 / 9, S_xy = -Delta 0.01 (0+1+2+3+4), S_xx = 1e-4 60, so
  // RSS = Delta^2 (20/9 - 5/3) = (5/9) ln^2 2.
  const std::vector<double> ts = grid(11, 0.01);
  std::vector<double> fs;
  for (double ti : ts) fs.push_back(ti < 0.055 ? 0.5 : 0.25);
  const ModelComparison step_cmp = compare_first_order_with_step(ts, fs, {});
  REQUIRE(step_cmp.valid);
  CHECK(step_cmp.points == 9);
  CHECK_FALSE(step_cmp.first_order_wins);
  CHECK(step_cmp.step_parameters == 3);
  CHECK(step_cmp.step_t_star == ts[6]);
  CHECK(step_cmp.plateau_fraction == doctest::Approx(0.25).epsilon(1e-14));
  CHECK(step_cmp.rss_step == 0.0);  // two constant segments: exact
  CHECK(step_cmp.aic_step == doctest::Approx(9 * floor_aic_per_point + 6).epsilon(1e-12));
  const double rss_line = 5.0 / 9.0 * std::log(2.0) * std::log(2.0);
  CHECK(step_cmp.rss_first_order == doctest::Approx(rss_line).epsilon(1e-12));
  CHECK(step_cmp.aic_first_order == doctest::Approx(9 * std::log(rss_line / 9) + 4).epsilon(1e-12));

  // A constant series: both fit exactly; the plateau has 1 parameter to the line's 2.
  const ModelComparison flat = compare_first_order_with_step(ts, std::vector<double>(11, 8.0 / 33.0), {});
  REQUIRE(flat.valid);
  CHECK_FALSE(flat.first_order_wins);
  CHECK(flat.step_parameters == 1);
  CHECK(flat.step_t_star == ts[2]);
  CHECK(flat.plateau_fraction == doctest::Approx(8.0 / 33.0).epsilon(1e-14));
  CHECK(flat.aic_step == doctest::Approx(9 * floor_aic_per_point + 2).epsilon(1e-12));
  CHECK(flat.aic_first_order == doctest::Approx(9 * floor_aic_per_point + 4).epsilon(1e-12));

  // Too few points: no comparison, fit_breakage_rate's reason.
  const ModelComparison few = compare_first_order_with_step({0.0, 0.02, 0.03}, {1.0, 0.5, 0.4}, {});
  CHECK_FALSE(few.valid);
  CHECK(few.reason == "only 2 samples in the fit window");
}

TEST_CASE("fit_ensemble: identical replicas, one replica, invalid fits, a constant mean, bad input") {
  const Ensemble one = first_order_ensemble(1, 8.0, 5);
  const EnsembleOptions options = options_33(100, 9);

  // Identical replicas: every resample is the sample, so every interval has zero width.
  const std::vector<std::vector<double>> t5(5, one.t[0]), f5(5, one.fraction[0]);
  const EnsembleFit same = fit_ensemble(t5, f5, options);
  REQUIRE(same.pooled.valid);
  CHECK(same.pooled_resamples == 100);
  CHECK(same.pooled_k_d.low == same.pooled_k_d.estimate);
  CHECK(same.pooled_k_d.high == same.pooled_k_d.estimate);
  CHECK(same.mean_k_d.low == same.mean_k_d.estimate);
  CHECK(same.mean_k_d.high == same.mean_k_d.estimate);
  CHECK(same.final_mean.low == same.final_mean.high);
  CHECK(same.band_low == same.mean);
  CHECK(same.band_high == same.mean);
  // The pooled fit of identical replicas is the replica's fit (the floor share jumps from 0
  // to 1 where the replica reaches the floor, so the window is the replica's); the mean of
  // 5 equal values may differ from the value by an ulp.
  CHECK(same.pooled.k_d == doctest::Approx(same.per_replica[0].k_d).epsilon(1e-12));
  CHECK(same.pooled.t_star_last == same.per_replica[0].t_star_last);

  // One replica: estimates, no intervals (NaN, documented), no bootstrap drawn.
  const EnsembleFit single = fit_ensemble(one.t, one.fraction, options);
  CHECK(single.bootstrap_samples == 0);
  CHECK(single.pooled.k_d == single.per_replica[0].k_d);  // the mean of one is the value
  CHECK(single.pooled.points == single.per_replica[0].points);
  CHECK(single.pooled_k_d.estimate == single.pooled.k_d);
  CHECK(std::isnan(single.pooled_k_d.low));
  CHECK(std::isnan(single.pooled_k_d.high));
  CHECK(single.mean_k_d.estimate == single.per_replica[0].k_d);
  CHECK(std::isnan(single.mean_k_d.low));
  CHECK(std::isnan(single.band_low[10]));
  CHECK(single.final_mean.estimate == one.fraction[0].back());

  // A replica broken by t* = 0.02 has one sample in its window: invalid, left out of the
  // mean k_d, still in the mean curve.
  const std::vector<double> t = grid(21, 0.01);
  std::vector<double> a, b, broken(21, 1.0 / kN0);
  for (double ti : t) {
    a.push_back(std::max(1.0 / kN0, std::exp(-10.0 * ti)));
    b.push_back(std::max(1.0 / kN0, std::exp(-20.0 * ti)));
  }
  EnsembleOptions more = options;
  more.bootstrap_samples = 300;
  const EnsembleFit mixed = fit_ensemble({t, t, t}, {a, b, broken}, more);
  CHECK(mixed.valid_fits == 2);
  CHECK_FALSE(mixed.per_replica[2].valid);
  CHECK(mixed.per_replica[2].reason == "only 1 samples in the fit window");
  CHECK(mixed.comparisons == 2);
  CHECK(mixed.first_order_wins == 2);
  CHECK(mixed.broken_replicas == 2);  // b and broken; a ends at exp(-2) = 0.14
  // a is an exact exponential in its window; b's window ends on the floor sample (t* = 0.18,
  // 1/33 above exp(-3.6)), so its k_d is a little under 20.
  CHECK(mixed.per_replica[0].k_d == doctest::Approx(10.0).epsilon(1e-12));
  CHECK(mixed.mean_k_d.estimate == (mixed.per_replica[0].k_d + mixed.per_replica[1].k_d) / 2);
  CHECK(mixed.mean[4] == doctest::Approx((a[4] + b[4] + broken[4]) / 3).epsilon(1e-15));
  // A resample of the broken replica alone has no valid fit: probability (1/3)^3, so
  // ~Bin(300, 1/27): mean 11, sd 3.3; none in 300 has probability 1e-5, 30 is 6 sd out.
  CHECK(mixed.mean_k_d_resamples < 300);
  CHECK(mixed.mean_k_d_resamples > 270);
  CHECK(mixed.bootstrap_samples == 300);

  // Nothing to fit: every replica broken from the start. No estimate, so no interval.
  const EnsembleFit none = fit_ensemble({t, t}, {broken, broken}, options);
  CHECK(none.valid_fits == 0);
  CHECK(none.comparisons == 0);
  CHECK(std::isnan(none.mean_k_d.estimate));
  CHECK(std::isnan(none.mean_k_d.low));
  CHECK_FALSE(none.pooled.valid);  // the floor carries the whole mean from t* = 0.02: 1 point
  CHECK(std::isnan(none.pooled_k_d.estimate));
  CHECK(std::isnan(none.pooled_k_d.high));
  CHECK(none.bootstrap_samples == 100);
  CHECK(none.pooled_resamples == 0);
  CHECK(none.mean_k_d_resamples == 0);
  CHECK(none.final_mean.estimate == doctest::Approx(1.0 / kN0).epsilon(1e-15));

  // Replicas that do not change in the window (different plateaus): a constant mean curve,
  // k_d = 0 with the interval [0, 0].
  std::vector<std::vector<double>> tc, fc;
  for (int plateau : {9, 11, 12, 14}) {
    std::vector<double> f;
    for (double ti : t) f.push_back((ti < 0.015 ? 33.0 : plateau) / kN0);
    tc.push_back(t);
    fc.push_back(f);
  }
  const EnsembleFit flat = fit_ensemble(tc, fc, options);
  REQUIRE(flat.pooled.valid);
  CHECK(flat.pooled.constant);
  CHECK(flat.pooled_k_d.estimate == 0.0);
  CHECK(flat.pooled_k_d.low == 0.0);
  CHECK(flat.pooled_k_d.high == 0.0);
  CHECK(flat.mean_k_d.estimate == 0.0);
  CHECK(flat.pooled_comparison.step_parameters == 1);

  // Bad input.
  std::vector<double> t_other = t;
  t_other[5] += 1e-9;
  CHECK_THROWS_AS(fit_ensemble({t, t_other}, {a, b}, options), std::invalid_argument);  // unequal grids
  CHECK_THROWS_AS(fit_ensemble({t, t}, {a}, options), std::invalid_argument);
  CHECK_THROWS_AS(fit_ensemble({}, {}, options), std::invalid_argument);
  CHECK_THROWS_AS(fit_ensemble({{}}, {{}}, options), std::invalid_argument);
  std::vector<double> zero_late = b;
  zero_late.back() = 0.0;  // after b's broken sample (t* = 0.18), where fit_breakage_rate stops reading
  CHECK_THROWS_AS(fit_ensemble({t}, {zero_late}, options), std::invalid_argument);
  EnsembleOptions bad = options;
  bad.confidence = 1.0;
  CHECK_THROWS_AS(fit_ensemble({t}, {a}, bad), std::invalid_argument);
}

TEST_CASE("coverage of the pooled interval over independent small ensembles") {
  // 100 ensembles of 20 replicas, 200 resamples each. A percentile bootstrap over 20
  // replicas under-covers somewhat (its variance is (n-1)/n of the truth, and the tails are
  // coarse): a prototype measured 91 % over 150 ensembles. Covered ensembles ~ Bin(100, p):
  // with p = 0.91 the mean is 91 and sd 2.9, with p = 0.95 95 and 2.2, so at least 85
  // fails a correct implementation with probability ~1 % (p = 0.91) or < 1e-4 (p = 0.95),
  // while an interval too narrow by a third (p ~ 0.75: mean 75, sd 4.3) passes with ~1 %.
  // An interval too wide would cover everything: its half-width is checked against the
  // spread of the 100 estimates (1.96 sd; the sd of 100 values is uncertain by 7 %).
  const double k = 8.0;
  const int ensembles = 100;
  int covered = 0;
  double half_width_sum = 0.0, sum = 0.0, sum2 = 0.0;
  for (int m = 0; m < ensembles; ++m) {
    const Ensemble e = first_order_ensemble(20, k, 1000 + static_cast<std::uint64_t>(m));
    const EnsembleFit fit = fit_ensemble(e.t, e.fraction, options_33(200, 500 + static_cast<std::uint64_t>(m)));
    REQUIRE(fit.pooled.valid);
    if (fit.pooled_k_d.low <= k && k <= fit.pooled_k_d.high) ++covered;
    half_width_sum += 0.5 * (fit.pooled_k_d.high - fit.pooled_k_d.low);
    sum += fit.pooled.k_d;
    sum2 += fit.pooled.k_d * fit.pooled.k_d;
  }
  const double mean = sum / ensembles;
  const double sd = std::sqrt((sum2 - sum * sum / ensembles) / (ensembles - 1));
  const double half_width = half_width_sum / ensembles;
  MESSAGE("coverage " << covered << " / " << ensembles << "; mean pooled k_d " << mean << ", sd " << sd
                      << ", mean half-width " << half_width << " = " << half_width / (1.959964 * sd) << " x 1.96 sd");
  CHECK(covered >= 85);
  CHECK(half_width / (1.959964 * sd) > 0.75);
  CHECK(half_width / (1.959964 * sd) < 1.25);
  // 20 replicas: the relative sd ~ 1.3 % sqrt(400 / 20) = 5.8 %; the mean of 100 is within
  // 3 standard errors (1.7 %) of k.
  CHECK(mean == doctest::Approx(k).epsilon(0.02));
}
