// Replica-ensemble statistics of the breakage kinetics (dem/analysis/breakage_ensemble.hpp).
#include "dem/analysis/breakage_ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "dem/random.hpp"

namespace dem::analysis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRssFloorPerPoint = 1e-12;

double aic(double rss, std::size_t n, std::size_t parameters) {
  const double nd = static_cast<double>(n);
  return nd * std::log(std::max(rss, kRssFloorPerPoint * nd) / nd) + 2.0 * static_cast<double>(parameters);
}

// Sum of squared deviations from the mean of y[begin, end), two-pass.
double sum_squares(const std::vector<double>& y, std::size_t begin, std::size_t end) {
  double mean = 0.0;
  for (std::size_t i = begin; i < end; ++i) mean += y[i];
  mean /= static_cast<double>(end - begin);
  double ss = 0.0;
  for (std::size_t i = begin; i < end; ++i) ss += (y[i] - mean) * (y[i] - mean);
  return ss;
}

double mean_of(const std::vector<double>& y, std::size_t begin, std::size_t end) {
  double mean = 0.0;
  for (std::size_t i = begin; i < end; ++i) mean += y[i];
  return mean / static_cast<double>(end - begin);
}

// Quantile q of sorted v by linear interpolation between order statistics.
double quantile_of_sorted(const std::vector<double>& v, double q) {
  if (v.empty()) return kNaN;
  const double h = q * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(h));
  if (lo + 1 >= v.size()) return v.back();
  return v[lo] + (h - static_cast<double>(lo)) * (v[lo + 1] - v[lo]);
}

// The (1 -+ confidence)/2 quantiles of v (sorted here, through pointers: the bands sort T
// vectors of B values, which is slow through iterators in unoptimised builds).
std::pair<double, double> bounds(std::vector<double>& v, double confidence) {
  std::sort(v.data(), v.data() + v.size());
  return {quantile_of_sorted(v, 0.5 * (1.0 - confidence)), quantile_of_sorted(v, 0.5 * (1.0 + confidence))};
}

Interval interval(double estimate, std::vector<double>& resampled, double confidence) {
  Interval out;
  out.estimate = estimate;
  if (!std::isnan(estimate)) std::tie(out.low, out.high) = bounds(resampled, confidence);
  return out;
}

// The mean curve's window (header): the number of leading samples kept, that is up to the
// first sample at or after the fit start whose floor share exceeds the limit (included).
struct MeanWindow {
  std::size_t end = 0;
  bool reached_floor = false;
  double share_at_end = 0.0;
};
MeanWindow mean_curve_window(const std::vector<double>& t_star, const std::vector<double>& mean,
                             const std::vector<double>& floor_mean, double fit_from, double share_limit) {
  MeanWindow w;
  w.end = t_star.size();
  for (std::size_t i = 0; i < t_star.size(); ++i) {
    if (t_star[i] < fit_from * (1.0 - 1e-9)) continue;  // fit_breakage_rate's window start
    const double share = floor_mean[i] / mean[i];
    w.share_at_end = share;
    if (share > share_limit) {
      w.end = i + 1;
      w.reached_floor = true;
      break;
    }
  }
  return w;
}

struct PooledResult {
  BreakageFit fit;
  MeanWindow window;
};
PooledResult fit_mean_curve(const std::vector<double>& t_star, const std::vector<double>& mean,
                            const std::vector<double>& floor_mean, const EnsembleOptions& options,
                            ModelComparison* comparison) {
  PooledResult out;
  out.window = mean_curve_window(t_star, mean, floor_mean, options.fit.fit_from_t_star, options.mean_floor_share);
  const std::vector<double> t(t_star.begin(), t_star.begin() + static_cast<std::ptrdiff_t>(out.window.end));
  const std::vector<double> m(mean.begin(), mean.begin() + static_cast<std::ptrdiff_t>(out.window.end));
  BreakageFitOptions fit_options = options.fit;
  fit_options.broken_fraction = 0.0;  // the window's end is the truncation above
  out.fit = fit_breakage_rate(t, m, fit_options);
  out.fit.reached_broken = out.window.reached_floor;
  if (comparison) *comparison = compare_first_order_with_step(t, m, fit_options);
  return out;
}

}  // namespace

ModelComparison compare_first_order_with_step(const std::vector<double>& t_star, const std::vector<double>& fraction,
                                              const BreakageFitOptions& options) {
  const BreakageFit fit = fit_breakage_rate(t_star, fraction, options);  // validates the input
  ModelComparison c;
  c.points = fit.points;
  if (!fit.valid) {
    c.reason = fit.reason;
    return c;
  }
  // The same window as fit_breakage_rate's.
  std::vector<double> x, y;
  for (std::size_t i = 0; i < t_star.size(); ++i) {
    if (t_star[i] < options.fit_from_t_star * (1.0 - 1e-9)) continue;
    x.push_back(t_star[i]);
    y.push_back(std::log(fraction[i]));
    if (fraction[i] <= options.broken_fraction) break;
  }
  if (x.size() != fit.points || x.front() != fit.t_star_first || x.back() != fit.t_star_last)
    throw std::logic_error("compare_first_order_with_step: window differs from fit_breakage_rate's");
  const std::size_t n = x.size();
  c.valid = true;

  double rss_line = 0.0;
  if (!fit.constant)
    for (std::size_t i = 0; i < n; ++i) {
      const double r = y[i] - (fit.intercept - fit.k_d * x[i]);
      rss_line += r * r;
    }
  c.rss_first_order = rss_line;
  c.aic_first_order = aic(rss_line, n, 2);

  // Step: the split j (t_s = x[j], 1 <= j < n) with the least RSS, found with prefix sums
  // of y - y[0] (shifted against cancellation); its RSS then recomputed in two passes.
  std::vector<double> s1(n + 1, 0.0), s2(n + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double d = y[i] - y[0];
    s1[i + 1] = s1[i] + d;
    s2[i + 1] = s2[i] + d * d;
  }
  const auto ss_prefix = [&](std::size_t a, std::size_t b) {
    const double m = static_cast<double>(b - a), s = s1[b] - s1[a];
    return std::max(0.0, (s2[b] - s2[a]) - s * s / m);
  };
  std::size_t best = 0;
  double best_ss = std::numeric_limits<double>::infinity();
  for (std::size_t j = 1; j < n; ++j) {
    const double ss = ss_prefix(0, j) + ss_prefix(j, n);
    if (ss < best_ss) {
      best_ss = ss;
      best = j;
    }
  }
  const double rss_plateau = sum_squares(y, 0, n);
  const double aic_plateau = aic(rss_plateau, n, 1);
  const double rss_split = sum_squares(y, 0, best) + sum_squares(y, best, n);
  const double aic_split = aic(rss_split, n, 3);
  if (aic_plateau <= aic_split) {  // a tie goes to fewer parameters
    c.rss_step = rss_plateau;
    c.aic_step = aic_plateau;
    c.step_parameters = 1;
    c.step_t_star = x.front();
    c.plateau_fraction = std::exp(mean_of(y, 0, n));
  } else {
    c.rss_step = rss_split;
    c.aic_step = aic_split;
    c.step_parameters = 3;
    c.step_t_star = x[best];
    c.plateau_fraction = std::exp(mean_of(y, best, n));
  }
  c.first_order_wins = c.aic_first_order < c.aic_step;
  return c;
}

EnsembleFit fit_ensemble(const std::vector<std::vector<double>>& t_star_per_replica,
                         const std::vector<std::vector<double>>& fraction_per_replica, const EnsembleOptions& options) {
  const std::size_t R = t_star_per_replica.size();
  if (R == 0) throw std::invalid_argument("fit_ensemble: no replica");
  if (fraction_per_replica.size() != R) throw std::invalid_argument("fit_ensemble: t* and N/N0 differ in replica count");
  if (!(options.confidence > 0.0 && options.confidence < 1.0))
    throw std::invalid_argument("fit_ensemble: confidence must lie in (0, 1)");
  if (!(options.mean_floor_share > 0.0 && options.mean_floor_share <= 1.0))
    throw std::invalid_argument("fit_ensemble: mean_floor_share must lie in (0, 1]");
  const std::vector<double>& t = t_star_per_replica.front();
  const std::size_t T = t.size();
  if (T == 0) throw std::invalid_argument("fit_ensemble: a replica has no sample");
  // Before the comparison of grids: a NaN would make replica 0's grid differ from itself.
  for (std::size_t i = 0; i < T; ++i)
    if (!std::isfinite(t[i]) || (i > 0 && !(t[i] > t[i - 1])))
      throw std::invalid_argument("fit_ensemble: t* must be finite and increase");
  for (std::size_t r = 0; r < R; ++r) {
    if (t_star_per_replica[r] != t)
      throw std::invalid_argument("fit_ensemble: replica " + std::to_string(r) + " has another t* grid than replica 0");
    if (fraction_per_replica[r].size() != T)
      throw std::invalid_argument("fit_ensemble: replica " + std::to_string(r) + ": t* and N/N0 differ in length");
    for (double f : fraction_per_replica[r])
      if (!(f > 0.0) || !std::isfinite(f))
        throw std::invalid_argument("fit_ensemble: replica " + std::to_string(r) + ": N/N0 must be positive and finite");
  }

  EnsembleFit out;
  out.replicas = R;
  out.t_star = t;
  const double broken_floor = options.fit.broken_fraction;

  // Per replica.
  std::vector<double> k_d(R, kNaN);  // NaN: no valid fit
  for (std::size_t r = 0; r < R; ++r) {
    const std::vector<double>& f = fraction_per_replica[r];
    out.per_replica.push_back(fit_breakage_rate(t, f, options.fit));
    out.per_replica_comparison.push_back(compare_first_order_with_step(t, f, options.fit));
    const BreakageFit& fit = out.per_replica.back();
    const ModelComparison& cmp = out.per_replica_comparison.back();
    if (fit.valid) {
      ++out.valid_fits;
      k_d[r] = fit.k_d;  // 0 exactly for a constant series
    }
    if (cmp.valid) {
      ++out.comparisons;
      if (cmp.first_order_wins) ++out.first_order_wins;
    }
    out.final_fraction.push_back(f.back());
    if (std::any_of(f.begin(), f.end(), [&](double v) { return v <= broken_floor; })) ++out.broken_replicas;
  }

  // The statistics of one draw of replica indices (the sample itself: 0, 1, ..., R - 1).
  // The mean curve is the bootstrap's inner loop (R T per resample): raw pointers, so that
  // it stays fast in unoptimised, instrumented builds too.
  std::vector<double> mean(T), floor_mean(T);
  const auto mean_curve = [&](const std::vector<std::size_t>& draw) {
    double* const m = mean.data();
    double* const fm = floor_mean.data();
    std::fill(m, m + T, 0.0);
    std::fill(fm, fm + T, 0.0);
    for (std::size_t r : draw) {
      const double* const f = fraction_per_replica[r].data();
      for (std::size_t i = 0; i < T; ++i) {
        m[i] += f[i];
        fm[i] += f[i] <= broken_floor ? f[i] : 0.0;
      }
    }
    const double inv = 1.0 / static_cast<double>(draw.size());
    for (std::size_t i = 0; i < T; ++i) {
      m[i] *= inv;
      fm[i] *= inv;
    }
  };
  const auto mean_k = [&](const std::vector<std::size_t>& draw) {
    double sum = 0.0;
    std::size_t used = 0;
    for (std::size_t r : draw)
      if (!std::isnan(k_d[r])) {
        sum += k_d[r];
        ++used;
      }
    return used ? sum / static_cast<double>(used) : kNaN;
  };
  const auto mean_final = [&](const std::vector<std::size_t>& draw) {
    double sum = 0.0;
    for (std::size_t r : draw) sum += out.final_fraction[r];
    return sum / static_cast<double>(draw.size());
  };

  std::vector<std::size_t> draw(R);
  for (std::size_t r = 0; r < R; ++r) draw[r] = r;
  mean_curve(draw);
  out.mean = mean;
  const PooledResult pooled = fit_mean_curve(t, mean, floor_mean, options, &out.pooled_comparison);
  out.pooled = pooled.fit;
  out.pooled_floor_share = pooled.window.share_at_end;
  const double pooled_estimate = out.pooled.valid ? out.pooled.k_d : kNaN;
  const double mean_k_estimate = mean_k(draw);
  const double final_estimate = mean_final(draw);

  // Bootstrap over replicas; none with one replica (header).
  std::vector<double> boot_pooled, boot_mean_k, boot_final;
  std::vector<std::vector<double>> boot_mean(T);
  if (R >= 2 && options.bootstrap_samples > 0) {
    SplitMix64 rng(options.seed);
    const double Rd = static_cast<double>(R);
    out.bootstrap_samples = options.bootstrap_samples;
    for (auto& column : boot_mean) column.reserve(options.bootstrap_samples);
    for (std::size_t b = 0; b < options.bootstrap_samples; ++b) {
      for (std::size_t& index : draw) index = std::min(R - 1, static_cast<std::size_t>(rng.uniform() * Rd));
      mean_curve(draw);
      for (std::size_t i = 0; i < T; ++i) boot_mean[i].push_back(mean[i]);
      const PooledResult resampled = fit_mean_curve(t, mean, floor_mean, options, nullptr);
      if (resampled.fit.valid) boot_pooled.push_back(resampled.fit.k_d);
      const double mk = mean_k(draw);
      if (!std::isnan(mk)) boot_mean_k.push_back(mk);
      boot_final.push_back(mean_final(draw));
    }
  }
  out.mean_k_d_resamples = boot_mean_k.size();
  out.pooled_resamples = boot_pooled.size();
  out.pooled_k_d = interval(pooled_estimate, boot_pooled, options.confidence);
  out.mean_k_d = interval(mean_k_estimate, boot_mean_k, options.confidence);
  out.final_mean = interval(final_estimate, boot_final, options.confidence);
  out.band_low.resize(T);
  out.band_high.resize(T);
  for (std::size_t i = 0; i < T; ++i) std::tie(out.band_low[i], out.band_high[i]) = bounds(boot_mean[i], options.confidence);
  return out;
}

}  // namespace dem::analysis
