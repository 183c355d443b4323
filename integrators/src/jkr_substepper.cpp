#include "dem/integrators/jkr_substepper.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <limits>
#include <optional>

#include "dem/integrators/orbit_step_size.hpp"
#include "dem/numerical_error.hpp"

namespace dem {

namespace {

// Bracket width at which an event time counts as located: 1e-21 s, or a few units of
// round-off of the sub-step when that is larger.
double event_bracket(double h) { return std::max(1e-21, 8.0 * std::numeric_limits<double>::epsilon() * h); }

}  // namespace

JkrSubstepper::JkrSubstepper(JkrSubstepperSettings settings)
    : settings_(settings),
      controller_(StepSizeControllerSettings{2.0, 0.9, 0.2, 4.0, settings.min_step_s, settings.max_step_s}) {}

void JkrSubstepper::save_state(StateRecord& r) const {
  r.set("jkr_step", step_s_, "s", "");
  r.set("jkr_intervals_since_rejection", intervals_since_rejection_);
  r.set("jkr_intervals", stats_.intervals);
  r.set("jkr_substeps", stats_.substeps);
  r.set("jkr_rejected", stats_.rejected);
  r.set("jkr_events", stats_.events);
  r.set("jkr_particle_substeps", stats_.particle_substeps);
}

void JkrSubstepper::load_state(const StateRecord& r) {
  step_s_ = r.real("jkr_step");
  intervals_since_rejection_ = r.has("jkr_intervals_since_rejection") ? r.count("jkr_intervals_since_rejection") : 0;
  stats_.intervals = r.count("jkr_intervals");
  stats_.substeps = r.count("jkr_substeps");
  stats_.rejected = r.count("jkr_rejected");
  stats_.events = r.count("jkr_events");
  stats_.particle_substeps = r.count("jkr_particle_substeps");
}

void JkrSubstepper::permute(const ParticleOrder& order) {
  if (slot_of_.size() == order.size()) order.permute(slot_of_);
  order.remap(moved_);
}

void JkrSubstepper::collect_active_pairs(System& system, double interval_s) {
  const ParticleArrays& particles = system.particles();
  for (const std::uint32_t i : moved_) slot_of_[i] = -1;
  slot_of_.resize(particles.size(), -1);
  previous_moved_.swap(moved_);
  previous_pairs_.swap(pairs_);
  moved_.clear();
  pairs_.clear();
  jkr_range_m_ = std::numeric_limits<double>::infinity();
  auto slot = [&](std::uint32_t i) {
    if (slot_of_[i] < 0) {
      slot_of_[i] = static_cast<std::int32_t>(moved_.size());
      moved_.push_back(i);
    }
    return static_cast<std::uint32_t>(slot_of_[i]);
  };
  laws_.clear();
  for (BondingPairTerm* term : system.fast_group()) {
    auto& states = term->bond_states();
    // A term of uniform sizes has one law for all its pairs: one entry of laws_, looked up once.
    const HertzJkr* uniform = term->uniform_normal_law();
    const auto uniform_index = static_cast<std::uint32_t>(laws_.size());
    if (uniform != nullptr) laws_.push_back(*uniform);
    for_each_listed_pair(*term->list(), particles.position.data(), system.images(), [&](const ListedPair& pair) {
      std::optional<HertzJkr> own_law;  // a pair's rescaled law (sizes not uniform)
      if (uniform == nullptr) own_law.emplace(term->normal_law_of(pair.i, pair.j, particles));
      const HertzJkr& pair_law = uniform != nullptr ? *uniform : *own_law;
      const double range = pair_law.zero_load_overlap() - pair_law.rupture_overlap();
      bool active = states[pair.k].bonded;
      if (!active) {
        // Able to touch within the interval: the gap closes at most at the relative speed
        // (the JKR accelerations change it by far less than the range L over one macro
        // step: F_c/m * H^2 ~ 1e-13 m), with the range as margin.
        const double gap = norm(pair.d) - pair_law.contact_distance() - pair_law.touch_tolerance();
        const double closing = norm(particles.velocity[pair.i] - particles.velocity[pair.j]);
        active = gap <= 2.0 * closing * interval_s + range;
      }
      if (active) {
        std::uint32_t law_index = uniform_index;
        if (uniform == nullptr) {
          law_index = static_cast<std::uint32_t>(laws_.size());
          laws_.push_back(*own_law);
        }
        pairs_.push_back({law_index, slot(pair.i), slot(pair.j), &states[pair.k], system.images().shift[pair.image]});
        jkr_range_m_ = std::min(jkr_range_m_, range);
      }
    });
  }
}

// The distance's square root and the unit vector's division, once per pair and position set:
// the trial sub-step's events, its accelerations and the orbit bounds all read them.
void JkrSubstepper::pair_geometry(const std::vector<Vec3>& x, std::vector<Vec3>& unit,
                                  std::vector<double>& overlap) const {
  const std::size_t count = pairs_.size();
  unit.resize(count);
  overlap.resize(count);
  const ActivePair* pairs = pairs_.data();
  const Vec3* position = x.data();
  Vec3* unit_vector = unit.data();
  double* delta = overlap.data();
  // Vectorised over the pairs (omp simd), as the stages of accelerations() are.
  auto stage = [&](const auto& contact_distance_of) {
#pragma omp simd
    for (std::size_t q = 0; q < count; ++q) {
      const Vec3 d = position[pairs[q].slot_i] - (position[pairs[q].slot_j] + pairs[q].image);
      const double r = norm(d);
      unit_vector[q] = d * (1.0 / r);
      delta[q] = contact_distance_of(q) - r;
    }
  };
  if (laws_.size() == 1) {
    const double contact_distance = laws_.front().contact_distance();
    stage([&](std::size_t) { return contact_distance; });
  } else {
    stage([&](std::size_t q) { return law(pairs[q]).contact_distance(); });
  }
}

// In stages over all active pairs (an unbonded one is evaluated too and its force dropped):
// each pair's chain of square roots and divisions no longer waits behind the previous pair's
// sums, so the core runs several pairs' chains at once (docs/performance.md, "Multirate at the
// finest fixed accuracy, fourth round"). The same operations on the same values as
// HertzJkr::bonded_force, so the same results.
void JkrSubstepper::accelerations(const std::vector<Vec3>& unit, const std::vector<double>& overlap,
                                  const std::vector<Vec3>& v, std::vector<Vec3>& a, bool parts_current) {
  const std::size_t count = pairs_.size();
  pair_rate_.resize(count);
  for (std::size_t q = 0; q < count; ++q) {
    const ActivePair& p = pairs_[q];
    pair_rate_[q] = dot(v[p.slot_i] - v[p.slot_j], unit[q]);
  }
  if (!parts_current) {
    root_.resize(count);
    pair_parts_.resize(count);
    double* root = root_.data();
    const double* delta = overlap.data();
    HertzJkr::BondedForceParts* parts = pair_parts_.data();
    // The two stages of square roots and divisions vectorised over the pairs (omp simd), the
    // cube root between them scalar (std::cbrt). IEEE square roots and divisions are correctly
    // rounded in a vector lane as in a scalar, and no multiply-add is contracted, so the bits
    // are those of HertzJkr::bonded_force. One law for all pairs (a term of uniform sizes) is
    // held in a local copy: its constants stay in registers.
    auto stages = [&](const auto& law_of) {
#pragma omp simd
      for (std::size_t q = 0; q < count; ++q) root[q] = law_of(q).cube_of_resolvent_root(delta[q]);
      for (std::size_t q = 0; q < count; ++q) root[q] = std::cbrt(root[q]);
#pragma omp simd
      for (std::size_t q = 0; q < count; ++q) parts[q] = law_of(q).bonded_force_parts_from_root(delta[q], root[q]);
    };
    if (laws_.size() == 1) {
      const HertzJkr uniform = laws_.front();
      stages([&](std::size_t) -> const HertzJkr& { return uniform; });
    } else {
      stages([&](std::size_t q) -> const HertzJkr& { return law(pairs_[q]); });
    }
  }
  std::fill(a.begin(), a.end(), Vec3{});
  for (std::size_t q = 0; q < count; ++q) {
    const ActivePair& p = pairs_[q];
    if (!p.state->bonded) continue;
    const double force = pair_parts_[q].at(pair_rate_[q]);
    a[p.slot_i] += unit[q] * (force * inverse_mass_[p.slot_i]);
    a[p.slot_j] -= unit[q] * (force * inverse_mass_[p.slot_j]);
  }
}

bool JkrSubstepper::same_as_last_interval() const {
  if (pairs_.size() != previous_pairs_.size() || moved_ != previous_moved_ || x_.size() != previous_x_.size())
    return false;
  // Bit patterns, not values (a -0.0 is not a 0.0 here).
  if (std::memcmp(x_.data(), previous_x_.data(), x_.size() * sizeof(Vec3)) != 0) return false;
  for (std::size_t q = 0; q < pairs_.size(); ++q) {
    const ActivePair& a = pairs_[q];
    const ActivePair& b = previous_pairs_[q];
    if (a.law != b.law || a.slot_i != b.slot_i || a.slot_j != b.slot_j || a.state != b.state ||
        std::memcmp(&a.image, &b.image, sizeof(Vec3)) != 0)
      return false;
  }
  return true;
}

JkrSubstepper::EventKind JkrSubstepper::event_between(const ActivePair& p, double overlap_before,
                                                      double overlap_after) const {
  const HertzJkr& law = this->law(p);
  if (p.state->bonded)
    return overlap_before >= law.rupture_overlap() && overlap_after < law.rupture_overlap() ? EventKind::rupture
                                                                                              : EventKind::none;
  return !law.touches(overlap_before) && law.touches(overlap_after) ? EventKind::touch : EventKind::none;
}

// The event time within a sub-step of length h: the root of overlap(s) - overlap_event on
// the sub-step's position polynomial, by the Illinois variant of regula falsi (bracketed,
// superlinear) down to event_bracket(h). Returns the bracket end past the event.
double JkrSubstepper::locate_event(const ActivePair& p, EventKind kind, double h) const {
  const HertzJkr& law = this->law(p);
  const double target = kind == EventKind::touch ? -law.touch_tolerance() : law.rupture_overlap();
  const Vec3 xi = x_[p.slot_i], xj = x_[p.slot_j] + p.image;
  const Vec3 vi = v_[p.slot_i], vj = v_[p.slot_j];
  const Vec3 ai = a_[p.slot_i], aj = a_[p.slot_j];
  const double contact_distance = law.contact_distance();
  auto g = [&](double s) {
    const Vec3 d = (xi + vi * s + ai * (0.5 * s * s)) - (xj + vj * s + aj * (0.5 * s * s));
    return (contact_distance - norm(d)) - target;
  };
  // Orient so that the event has happened where sign * g is past zero: touch is
  // overlap >= target (g >= 0), rupture is overlap < target (-g > 0).
  const double sign = kind == EventKind::touch ? 1.0 : -1.0;
  auto is_after = [&](double oriented) { return kind == EventKind::touch ? oriented >= 0.0 : oriented > 0.0; };
  double lo = 0.0, hi = h;
  double g_lo = sign * g(lo), g_hi = sign * g(hi);
  if (is_after(g_lo)) return 0.0;
  int side = 0;
  for (int iteration = 0; iteration < 200 && hi - lo > event_bracket(h); ++iteration) {
    double s = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
    if (!(s > lo && s < hi)) s = 0.5 * (lo + hi);
    const double g_s = sign * g(s);
    if (is_after(g_s)) {
      hi = s;
      g_hi = g_s;
      if (side == 1) g_lo *= 0.5;  // Illinois: halve the weight of the end that stayed
      side = 1;
    } else {
      lo = s;
      g_lo = g_s;
      if (side == -1) g_hi *= 0.5;
      side = -1;
    }
  }
  return hi;
}

// The planned sub-step from the orbit bounds (orbit_step_size.hpp): 0.4 of the step at
// which the local error (h^3/6) J_i reaches the tolerance, and the resolution h v_max at 0.9
// of its limit (the controller's safety factor), over every particle in an active pair; an
// unbonded pair's resolution at its present closing speed (free flight).
// Why 0.4: a constant step's error is a phase lag, Verlet's frequency error (omega h)^2/24,
// of one sign all along the orbit, where the local controller's varying steps partly
// cancelled theirs; at the local-error step (0.9) the ARKODE-referenced rebound errors of
// sticking pairs (docs/work_precision.md (a), worst at 0.5 v_stick) were up to 3.9 times the
// controller's (8.29e-3 against 2.12e-3 at tolerance 1e-4); at 0.45 they equal it (2.11e-3);
// at 0.4 they are below it at every tolerance from 1e-2 to 1e-7 (docs/performance.md,
// "Reversible JKR sub-step").
double JkrSubstepper::predicted_step() {
  constexpr double kLocalErrorFraction = 0.4;
  jerk_bound_.assign(moved_.size(), 0.0);
  double step = settings_.max_step_s;
  const double resolution_limit = 0.9 * 0.25 * jkr_range_m_;
  for (std::size_t q = 0; q < pairs_.size(); ++q) {
    const ActivePair& p = pairs_[q];
    const double rate = -dot(v_[p.slot_i] - v_[p.slot_j], unit_now_[q]);  // d overlap / dt
    if (!p.state->bonded) {
      if (rate > 0.0) step = std::min(step, resolution_limit / rate);
      continue;
    }
    const double m_star = 1.0 / (inverse_mass_[p.slot_i] + inverse_mass_[p.slot_j]);
    const BondedOrbitBound bound = bonded_orbit_bound(law(p), overlap_now_[q], rate, m_star);
    if (bound.max_speed_m_per_s > 0.0) step = std::min(step, resolution_limit / bound.max_speed_m_per_s);
    const double k_v = bound.max_stiffness_n_per_m * bound.max_speed_m_per_s;
    jerk_bound_[p.slot_i] += k_v * inverse_mass_[p.slot_i];
    jerk_bound_[p.slot_j] += k_v * inverse_mass_[p.slot_j];
  }
  const double jerk = jerk_bound_.empty() ? 0.0 : *std::max_element(jerk_bound_.begin(), jerk_bound_.end());
  if (jerk > 0.0) step = std::min(step, kLocalErrorFraction * std::cbrt(6.0 * settings_.tolerance * jkr_range_m_ / jerk));
  return std::clamp(step, settings_.min_step_s, settings_.max_step_s);
}

void JkrSubstepper::integrate(System& system, double t0_s, double interval_s, double t_end_s) {
  ParticleArrays& particles = system.particles();
  collect_active_pairs(system, interval_s);
  graph::BondNetwork& bonds = *system.bonds();

  // Cohesive particles in no active pair drift (no JKR force acts on them).
  for (const std::uint32_t i : system.cohesive_particles())
    if (slot_of_[i] < 0) particles.position[i] += particles.velocity[i] * interval_s;
  previous_x_.swap(x_);  // the last interval's final positions, for same_as_last_interval()
  if (pairs_.empty()) {
    x_.clear();
    return;
  }
  ++stats_.intervals;

  const std::size_t slots = moved_.size();
  x_.resize(slots);
  v_.resize(slots);
  a_.resize(slots);
  x_trial_.resize(slots);
  v_half_.resize(slots);
  a_trial_.resize(slots);
  inverse_mass_.resize(slots);
  for (std::size_t s = 0; s < slots; ++s) {
    x_[s] = particles.position[moved_[s]];
    v_[s] = particles.velocity[moved_[s]];
    inverse_mass_[s] = particles.inverse_mass[moved_[s]];
  }
  // The same pairs at the same positions as at the last interval's end: its geometry and law
  // parts still hold (unit_now_, overlap_now_, pair_parts_ were last evaluated there).
  const bool same_positions = same_as_last_interval();
  if (!same_positions) pair_geometry(x_, unit_now_, overlap_now_);
  overlap_grew_.assign(pairs_.size(), 0);

  // Apply the bond transitions that hold at time t (state conditions, not crossings). At the
  // present positions x_, whose geometry is unit_now_, overlap_now_.
  auto record = [&](std::size_t q, double t, graph::BondEventKind kind) {
    const ActivePair& p = pairs_[q];
    auto& state = *p.state;
    overlap_grew_[q] = 0;  // a new bond starts its own history; a ruptured one has none
    const double overlap_m = overlap_now_[q];
    state.bonded = kind == graph::BondEventKind::formed;
    state.max_overlap_m = std::max(0.0, overlap_m);
    bonds.record_transition(t, particles.id[moved_[p.slot_i]], particles.id[moved_[p.slot_j]], kind, overlap_m,
                            dot(v_[p.slot_i] - v_[p.slot_j], unit_now_[q]));
    ++stats_.events;
  };
  auto apply_state_conditions = [&](double t) {
    bool changed = false;
    for (std::size_t q = 0; q < pairs_.size(); ++q) {
      const ActivePair& p = pairs_[q];
      const HertzJkr& law = this->law(p);
      const bool bonded = p.state->bonded;
      if (!bonded && law.touches(overlap_now_[q])) {
        record(q, t, graph::BondEventKind::formed);
        changed = true;
      } else if (bonded && overlap_now_[q] < law.rupture_overlap()) {
        record(q, t, graph::BondEventKind::ruptured);
        changed = true;
      }
    }
    return changed;
  };
  const bool formed_at_start = apply_state_conditions(t0_s);
  accelerations(unit_now_, overlap_now_, v_, a_, same_positions);

  const double range = jkr_range_m_;
  const double error_scale = settings_.tolerance * range;
  if (step_s_ <= 0.0 || formed_at_start) {
    const double predicted = predicted_step();
    step_s_ = step_s_ <= 0.0 ? predicted : std::min(step_s_, predicted);
  }
  double t = 0.0;
  // The time of a point t in the interval; its end is t_end (what the macro step sets the
  // system's time to), so that an event there is not an ulp past it.
  auto at = [&](double t_in) { return t_in == interval_s ? t_end_s : t0_s + t_in; };
  std::vector<std::size_t>& event_pairs = event_pairs_;
  // A segment: what is left of the interval, in n equal sub-steps of at most h_plan (the last
  // ends on the interval's end exactly). An event, a failed trial or a new plan starts another.
  double segment_start = 0.0, segment_step = 0.0;
  std::uint64_t segment_substeps = 1, segment_index = 0;
  auto begin_segment = [&] {
    const double left = interval_s - t;
    segment_start = t;
    segment_substeps = static_cast<std::uint64_t>(std::max(1.0, std::ceil(left / step_s_ * (1.0 - 1e-12))));
    segment_step = left / static_cast<double>(segment_substeps);
    segment_index = 0;
  };
  begin_segment();
  bool failed_trial = false;
  while (interval_s - t > 0.0) {
    double h = segment_index + 1 >= segment_substeps
                   ? interval_s - t
                   : segment_start + static_cast<double>(segment_index + 1) * segment_step - t;

    auto trial = [&](double step) {
      for (std::size_t s = 0; s < slots; ++s) {
        v_half_[s] = v_[s] + a_[s] * (0.5 * step);
        x_trial_[s] = x_[s] + v_half_[s] * step;
      }
      pair_geometry(x_trial_, unit_trial_, overlap_trial_);
    };
    trial(h);

    // The earliest event in the trial step, located, cuts the step.
    event_pairs.clear();
    double event_step = h;
    located_.clear();
    for (std::size_t q = 0; q < pairs_.size(); ++q) {
      const EventKind kind = event_between(pairs_[q], overlap_now_[q], overlap_trial_[q]);
      if (kind == EventKind::none) continue;
      const double s = locate_event(pairs_[q], kind, h);
      located_.emplace_back(q, s);
      event_step = std::min(event_step, s);
    }
    const bool cut = !located_.empty();
    if (cut) {
      for (const auto& [q, s] : located_)
        if (s <= event_step + event_bracket(h)) event_pairs.push_back(q);
      h = event_step;
      trial(h);
    }

    // The JKR dashpot at the velocity predicted at the sub-step's end, v(t + h/2) + (h/2) a(t),
    // not at the half-step one: that lag makes the damping first order in the sub-step
    // (docs/performance.md, "Multirate: located contact onsets").
    v_end_.resize(slots);
    for (std::size_t s = 0; s < slots; ++s) v_end_[s] = v_half_[s] + a_[s] * (0.5 * h);
    accelerations(unit_trial_, overlap_trial_, v_end_, a_trial_, false);
    // The largest |a(t+h) - a(t)|: one square root, of the largest square (the same value,
    // the square root being monotonic and correctly rounded).
    double largest_change_squared = 0.0;
    for (std::size_t s = 0; s < slots; ++s)
      largest_change_squared = std::max(largest_change_squared, norm_squared(a_trial_[s] - a_[s]));
    double local_error = std::sqrt(largest_change_squared);
    local_error *= h * h / 6.0 / error_scale;
    // The largest overlap change, then one division (the same value: the division by a
    // positive number is monotonic and correctly rounded).
    double largest_overlap_change = 0.0;
    for (std::size_t q = 0; q < pairs_.size(); ++q)
      largest_overlap_change = std::max(largest_overlap_change, std::abs(overlap_trial_[q] - overlap_now_[q]));
    const double resolution = largest_overlap_change / (0.25 * range);
    const double error_norm = std::max(local_error, resolution * resolution * resolution);

    if (!StepSizeController::accept(error_norm)) {
      ++stats_.rejected;
      if (controller_.at_floor(h)) {
        std::size_t worst = 0;
        for (std::size_t q = 1; q < pairs_.size(); ++q)
          if (std::abs(overlap_trial_[q] - overlap_now_[q]) > std::abs(overlap_trial_[worst] - overlap_now_[worst]))
            worst = q;
        const ActivePair& p = pairs_[worst];
        throw NumericalError(fmt::format("step floor reached: the JKR sub-step of particles {} and {} would have to "
                                         "be below integrator.min_dt = {:.3g} s at t = {:.12g} s (error norm {:.3g})",
                                         particles.id[moved_[p.slot_i]], particles.id[moved_[p.slot_j]],
                                         settings_.min_step_s, t0_s + t, error_norm),
                             t0_s + t);
      }
      step_s_ = std::min(step_s_, controller_.propose(h, error_norm));
      failed_trial = true;
      begin_segment();
      continue;
    }

    // Accept.
    for (std::size_t s = 0; s < slots; ++s) {
      x_[s] = x_trial_[s];
      v_[s] = v_half_[s] + a_trial_[s] * (0.5 * h);
      a_[s] = a_trial_[s];
    }
    overlap_now_.swap(overlap_trial_);
    unit_now_.swap(unit_trial_);
    t = (interval_s - t - h <= 0.0) ? interval_s : t + h;
    ++stats_.substeps;
    ++segment_index;
    stats_.particle_substeps += slots;

    bool changed = false;
    for (const std::size_t q : event_pairs) {  // the located events, applied as found
      const ActivePair& p = pairs_[q];
      record(q, at(t), p.state->bonded ? graph::BondEventKind::ruptured : graph::BondEventKind::formed);
      changed = true;
    }
    changed |= apply_state_conditions(at(t));
    if (changed) {
      accelerations(unit_now_, overlap_now_, v_, a_, true);  // at the positions the trial evaluated
      // A new bond may need a finer sub-step (a rupture never does); the grid restarts here.
      step_s_ = std::min(step_s_, predicted_step());
    }
    if (cut || changed) begin_segment();

    // Loading history of the bonds, and the overlap bound.
    for (std::size_t q = 0; q < pairs_.size(); ++q) {
      const ActivePair& p = pairs_[q];
      auto& state = *p.state;
      const double cd = law(p).contact_distance();
      if (overlap_now_[q] > System::kOverlapLimitFraction * cd) {
        throw NumericalError(fmt::format("overlap of particles {} and {} reached {:.4g} m ({:.3g} of the contact "
                                         "distance; the bound is {}) at t = {:.12g} s",
                                         particles.id[moved_[p.slot_i]], particles.id[moved_[p.slot_j]],
                                         overlap_now_[q], overlap_now_[q] / cd, System::kOverlapLimitFraction,
                                         t0_s + t),
                             t0_s + t);
      }
      if (state.bonded && overlap_now_[q] > state.max_overlap_m) {
        state.max_overlap_m = overlap_now_[q];
        overlap_grew_[q] = 1;
      }
    }
  }
  for (std::size_t q = 0; q < pairs_.size(); ++q) {
    const ActivePair& p = pairs_[q];
    if (overlap_grew_[q])
      bonds.note_overlap(particles.id[moved_[p.slot_i]], particles.id[moved_[p.slot_j]], p.state->max_overlap_m);
  }
  for (std::size_t s = 0; s < slots; ++s) {
    particles.position[moved_[s]] = x_[s];
    particles.velocity[moved_[s]] = v_[s];
  }
  // Raising the plan: to the prediction from the orbits' energies, every fourth interval
  // after four without a failed trial, when it exceeds the plan by more than the dead band.
  intervals_since_rejection_ = failed_trial ? 0 : intervals_since_rejection_ + 1;
  if (step_s_ < interval_s && intervals_since_rejection_ >= 4 && intervals_since_rejection_ % 4 == 0) {
    const double predicted = predicted_step();
    if (predicted > 1.25 * step_s_) step_s_ = predicted;
  }
}

}  // namespace dem
