#pragma once
// Replica-ensemble statistics of the agglomerate's breakage kinetics. R replicas (the same
// physics, different perturbation seeds) each give f_r(t*_i) = N_r/N0 on one common grid.
//
// Models, over a run's fit window (dem/analysis/breakage_rate.hpp: from fit_from_t_star
// until the first sample at or below the broken floor, included), y = ln(N/N0):
//   first order   y = c - k_d t*                                   p = 2 parameters
//   step          y = c1 for t* < t_s,  y = c2 for t* >= t_s       p = 3 (c1, c2, t_s)
//                 (t_s = the window's first point: the pure plateau y = c2, p = 1)
// t_s runs over the window's sample times; the split with the least RSS is the step fit,
// and the pure plateau replaces it when its AIC is lower. Both are compared by
//   AIC = n ln(max(RSS, 1e-12 n) / n) + 2 p,
// the floor making exact fits comparable (it is far below any physical residual of ln N).
//
// Statistics:
//   per replica    fit_breakage_rate (k_d, R^2) and the model comparison;
//   mean k_d       (1/R_v) sum_r k_d,r over the R_v valid fits (a constant series: k_d = 0);
//   mean curve     m_i = (1/R) sum_r f_r(t*_i);
//   pooled k_d     fit_breakage_rate on m. Its window ends at the first sample (included)
//                  where the replicas at the broken floor (f_r <= broken_fraction: N = 1)
//                  carry more than mean_floor_share of the mean,
//                    s_i = sum_{r: f_r <= floor} f_r / sum_r f_r > mean_floor_share.
//                  Why: a replica at the floor would have kept shrinking had N not been held
//                  at 1, so the mean the kinetics describe lies in [m_i (1 - s_i), m_i]: at
//                  every window point but the last, ln m_i is off by at most
//                  -ln(1 - s_i) ~ s_i (2 % by default). A floor on m itself (m <= 2/N0, say)
//                  has no such bound: on synthetic first-order data of 33 particles with
//                  k = 8 per period it biases k_d by about -1.7 %. The last sample is kept,
//                  as fit_breakage_rate keeps the first broken one: for one replica s_i jumps
//                  from 0 to 1 at its broken sample, so the pooled window is the replica's
//                  own. broken_fraction = 0: s = 0 and the window runs to the end.
//   intervals      percentile bootstrap over replicas: B resamples of R replica indices
//                  drawn with replacement (dem::SplitMix64, seeded: deterministic); one
//                  draw serves every statistic. Each statistic is recomputed on the resample
//                  (the pooled one with its own window); resamples where it is undefined
//                  (no valid fit drawn, pooled fit invalid) are skipped and counted. The
//                  bounds are the (1 -+ confidence)/2 quantiles (linear interpolation
//                  between order statistics) of the kept values; NaN when the estimate
//                  itself is NaN (no valid fit on the whole ensemble).
//   one replica    the interval's estimate is set, low and high are NaN (so are the
//                  bands): one replica says nothing about the spread between replicas,
//                  and a zero-width interval would claim it does. Identical replicas
//                  (R >= 2) give zero-width intervals: every resample is the sample.
//   constant mean  when no replica changes in the window, every resampled mean curve is
//                  constant to the bit as well, so pooled k_d = 0 with the interval [0, 0].
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "dem/analysis/breakage_rate.hpp"

namespace dem::analysis {

struct EnsembleOptions {
  BreakageFitOptions fit;             // window start and broken floor, as for one run
  // The mean curve's window ends where the replicas at the floor carry more than this
  // fraction of the mean (see above); in (0, 1].
  double mean_floor_share = 0.02;
  std::size_t bootstrap_samples = 2000;  // 0: no intervals (NaN bounds)
  std::uint64_t seed = 1;             // of the bootstrap resampling
  double confidence = 0.95;           // of the percentile intervals and bands; in (0, 1)
};

struct ModelComparison {
  bool valid = false;           // the window holds enough points for a first-order fit
  std::string reason;           // why not, when !valid
  std::size_t points = 0;
  double aic_first_order = 0.0, aic_step = 0.0;
  double rss_first_order = 0.0, rss_step = 0.0;
  bool first_order_wins = false;  // aic_first_order < aic_step
  std::size_t step_parameters = 0;  // 1: pure plateau, 3: a step inside the window
  double step_t_star = 0.0;       // t_s
  double plateau_fraction = 0.0;  // exp(c2)
};
// The window is fit_breakage_rate's (same options). Throws as fit_breakage_rate does.
ModelComparison compare_first_order_with_step(const std::vector<double>& t_star, const std::vector<double>& fraction,
                                              const BreakageFitOptions& options);

struct Interval {
  double estimate = std::numeric_limits<double>::quiet_NaN();
  double low = std::numeric_limits<double>::quiet_NaN();
  double high = std::numeric_limits<double>::quiet_NaN();
};

struct EnsembleFit {
  std::size_t replicas = 0;
  std::vector<BreakageFit> per_replica;          // fit_breakage_rate of each replica
  std::vector<ModelComparison> per_replica_comparison;
  std::size_t valid_fits = 0;                    // per-replica fits with valid set
  std::size_t first_order_wins = 0;              // replicas where first order beats the step (valid comparisons)
  std::size_t comparisons = 0;                   // valid per-replica comparisons
  Interval mean_k_d;          // mean of the valid per-replica k_d; NaN estimate when none is valid
  BreakageFit pooled;         // fit_breakage_rate on the mean curve, window as above
  double pooled_floor_share = 0.0;  // s at the pooled window's last sample
  Interval pooled_k_d;        // pooled.k_d with its interval; all NaN when pooled is invalid
  ModelComparison pooled_comparison;  // on the mean curve, over the pooled window
  std::vector<double> t_star, mean, band_low, band_high;  // mean N/N0 per sample and its band
  std::vector<double> final_fraction;  // per replica, last sample
  Interval final_mean;        // mean final N/N0
  std::size_t broken_replicas = 0;  // replicas with some sample at or below the broken floor
  std::size_t bootstrap_samples = 0;    // resamples drawn (0 with one replica)
  std::size_t mean_k_d_resamples = 0;   // of them, those with a valid fit drawn
  std::size_t pooled_resamples = 0;     // of them, those whose pooled fit was valid
};

// One t* vector and one N/N0 vector per replica; every replica must have the same t*
// vector (increasing, finite, not empty) and positive finite N/N0 of its length.
// Throws std::invalid_argument otherwise, for no replica, or for options out of range.
EnsembleFit fit_ensemble(const std::vector<std::vector<double>>& t_star_per_replica,
                         const std::vector<std::vector<double>>& fraction_per_replica, const EnsembleOptions& options);

}  // namespace dem::analysis
