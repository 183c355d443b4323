#include "dem/integrators/hybrid.hpp"

#include <algorithm>
#include <cmath>

namespace dem {

namespace {
Vec3 component_min(const Vec3& a, const Vec3& b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
Vec3 component_max(const Vec3& a, const Vec3& b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }
}  // namespace

Hybrid::Hybrid(System& system, MultirateSettings settings, HybridSettings hybrid)
    : Multirate(system, settings), hybrid_(hybrid) {
  if (hybrid_.incremental_neighbors) {
    system.use_incremental_neighbor_updates();
    system.compute_forces(ForceGroup::slow);  // as Multirate's constructor, over the new lists' order
  }
}

double Hybrid::saved_fraction() const {
  const double total = static_cast<double>(stats_.particle_steps + hybrid_stats_.free_particle_steps);
  return total > 0.0 ? static_cast<double>(hybrid_stats_.free_particle_steps) / total : 0.0;
}

void Hybrid::particles_reordered(const ParticleOrder& order) {
  Multirate::particles_reordered(order);
  if (free_.size() == order.size()) order.permute(free_);
  if (was_free_.size() == order.size()) order.permute(was_free_);
  order.remap(active_);
  order.remap(free_list_);
}

std::vector<std::pair<std::string, double>> Hybrid::report() const {
  auto r = Multirate::report();
  r.insert(r.end(), {{"event_driven_intervals", static_cast<double>(hybrid_stats_.intervals)},
                     {"ballistic_particle_steps", static_cast<double>(hybrid_stats_.free_particle_steps)},
                     {"certification_failures", static_cast<double>(hybrid_stats_.certification_failures)},
                     {"saved_fraction", saved_fraction()}});
  return r;
}

// was_free_ (the certificates of the last interval) only feeds the certification check,
// but is restored so that the resumed run counts exactly as an uninterrupted one.
void Hybrid::save_state(StateRecord& r) const {
  Multirate::save_state(r);
  r.set("hybrid_intervals", hybrid_stats_.intervals);
  r.set("hybrid_free_particle_steps", hybrid_stats_.free_particle_steps);
  r.set("hybrid_certification_failures", hybrid_stats_.certification_failures);
  r.set("hybrid_skipped_intervals_left", skipped_intervals_left_, "1",
        "intervals still to step without classification (after too few free particles)");
  r.set("hybrid_skip_after_failure", skip_after_failure_, "1", "intervals skipped after the next failed classification");
  r.set("hybrid_was_free", was_free_, "1", "1 for each particle certified free for the last interval (engine order)");
}

void Hybrid::load_state(const StateRecord& r) {
  Multirate::load_state(r);
  hybrid_stats_.intervals = r.count("hybrid_intervals");
  hybrid_stats_.free_particle_steps = r.count("hybrid_free_particle_steps");
  hybrid_stats_.certification_failures = r.count("hybrid_certification_failures");
  was_free_ = r.get<std::vector<std::uint8_t>>("hybrid_was_free");
  // Files from before the skipping (issue 11) hold no counters: none to skip.
  skipped_intervals_left_ = r.has("hybrid_skipped_intervals_left") ? r.count("hybrid_skipped_intervals_left") : 0;
  skip_after_failure_ = r.has("hybrid_skip_after_failure") ? r.count("hybrid_skip_after_failure") : 0;
}

void Hybrid::classify(const System& system, double d_interval) {
  const ParticleArrays& p = system.particles();
  const std::size_t n = p.size();
  const double g = system.has_gravity() ? norm(system.gravity()) : 0.0;
  const BottomWall* wall = system.bottom_wall();
  const double wall_speed = wall ? wall->motion().top_speed() : 0.0;
  const double wall_top = wall ? wall->motion().highest_position(system.time(), system.time() + d_interval) : 0.0;
  const TopWall* top = system.top_wall();
  const auto& reference = system.neighbor_search().reference_positions();
  const double skin = system.scene().skin_m;
  const double half_skin = 0.5 * skin;
  const double margin = hybrid_.certificate_margin;

  // The listed pairs once, as compact arrays (i, j, gap): every later pass reads these only.
  pair_i_.clear();
  pair_j_.clear();
  pair_gap_.clear();
  for (const auto& term : system.pair_terms()) {
    const double cd = term->contact_distance();
    for_each_listed_pair(*term->pair_list(), p.position.data(), system.images(), [&](const ListedPair& pair) {
      pair_i_.push_back(pair.i);
      pair_j_.push_back(pair.j);
      pair_gap_.push_back(norm(pair.d) - cd);
    });
  }
  const std::size_t pairs = pair_gap_.size();

  // The local speed bound (hybrid.hpp): the largest speed, any wall and the box of velocities
  // within two hops of the neighbour lists. Needed only for the active partners of free
  // candidates (a few percent of the particles in a gas), so found on demand from an
  // adjacency of the listed pairs (both directions) and kept for the interval: the maximum
  // (minimum) over j, its partners and theirs, the same values as passes over all pairs would
  // give (a maximum does not depend on the order).
  own_speed_.resize(n);
  for (std::size_t i = 0; i < n; ++i) own_speed_[i] = norm(p.velocity[i]);
  adjacency_begin_.assign(n + 1, 0);
  for (std::size_t k = 0; k < pairs; ++k) {
    ++adjacency_begin_[pair_i_[k] + 1];
    ++adjacency_begin_[pair_j_[k] + 1];
  }
  for (std::size_t i = 0; i < n; ++i) adjacency_begin_[i + 1] += adjacency_begin_[i];
  adjacency_.resize(2 * pairs);
  adjacency_fill_.assign(adjacency_begin_.begin(), adjacency_begin_.end() - 1);
  for (std::size_t k = 0; k < pairs; ++k) {
    adjacency_[adjacency_fill_[pair_i_[k]]++] = pair_j_[k];
    adjacency_[adjacency_fill_[pair_j_[k]]++] = pair_i_[k];
  }
  two_hop_.resize(n);
  two_hop_known_.assign(n, 0);
  auto near_wall = [&](std::uint32_t k) { return wall && p.position[k].z - p.radius[k] - wall_top <= skin; };
  auto two_hop = [&](std::uint32_t j) -> const TwoHopBound& {
    TwoHopBound& b = two_hop_[j];
    if (two_hop_known_[j]) return b;
    b.speed = own_speed_[j];
    b.wall = near_wall(j);
    b.low = b.high = p.velocity[j];
    auto fold = [&](std::uint32_t l) {
      b.speed = std::max(b.speed, own_speed_[l]);
      b.wall = b.wall || near_wall(l);
      b.low = component_min(b.low, p.velocity[l]);
      b.high = component_max(b.high, p.velocity[l]);
    };
    for (std::uint32_t q = adjacency_begin_[j]; q < adjacency_begin_[j + 1]; ++q) {
      const std::uint32_t k = adjacency_[q];
      fold(k);
      for (std::uint32_t r = adjacency_begin_[k]; r < adjacency_begin_[k + 1]; ++r) fold(adjacency_[r]);
    }
    // The bound S_j of the particle:
    b.reach = margin * (2.0 * (b.speed + (b.wall ? 2.0 * wall_speed : 0.0)) + g * d_interval);
    two_hop_known_[j] = 1;
    return b;
  };

  // A particle certified free for the last interval must not be in contact now.
  const bool check = was_free_.size() == n;
  if (check && wall) {  // nor below the wall's surface (the interval bound was too low)
    const double z_wall = wall->motion().position(system.time());
    for (std::size_t i = 0; i < n; ++i)
      if (was_free_[i] && p.position[i].z - p.radius[i] < z_wall) ++hybrid_stats_.certification_failures;
  }
  if (check)
    for (std::size_t k = 0; k < pairs; ++k)
      if ((was_free_[pair_i_[k]] || was_free_[pair_j_[k]]) && pair_gap_[k] < 0.0) ++hybrid_stats_.certification_failures;

  free_.assign(n, 1);
  for (const std::uint32_t i : system.cohesive_particles()) free_[i] = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!free_[i]) continue;
    const double own = own_speed_[i] + g * d_interval;  // s_i
    const double travel = margin * own * d_interval;
    bool is_free = norm(p.position[i] - reference[i]) + travel < half_skin;
    if (wall) is_free = is_free && p.position[i].z - p.radius[i] - wall_top > travel;
    if (top) is_free = is_free && top->z() - (p.position[i].z + p.radius[i]) > travel;
    free_[i] = is_free;
  }
  // Pairs. Two free particles move ballistically under the same gravity, so their gap
  // closes at most at |v_i - v_j|; a pair with an active partner j closes at most at
  // s_i + S_j (or the bound in i's own frame). A particle found active can spoil its
  // partners' certificates: passes over the pair arrays until nothing changes (a few).
  auto pair_keeps = [&](std::uint32_t i, std::uint32_t j, double gap) {  // may i stay free, given the pair (i, j)?
    if (gap <= 0.0) return false;
    if (free_[j])  // |v_i - v_j| <= |v_i| + |v_j| first: most pairs pass without the exact norm
      return gap > margin * (own_speed_[i] + own_speed_[j]) * d_interval ||
             gap > margin * norm(p.velocity[i] - p.velocity[j]) * d_interval;
    const TwoHopBound& bound = two_hop(j);
    if (gap > (margin * (own_speed_[i] + g * d_interval) + bound.reach) * d_interval) return true;  // lab frame
    // The frame moving at v_i (inertial; collisions and bounds alike hold in it): i moves at
    // most g D in it, the partners' speeds there are within |c_j - v_i| + rho_j (the centre
    // and half-diagonal of their velocity box) and the wall moves at up to U0 + |v_i|.
    const Vec3 centre = 0.5 * (bound.low + bound.high);
    const double rho = 0.5 * norm(bound.high - bound.low);
    const double relative = 2.0 * g * d_interval + 2.0 * (norm(centre - p.velocity[i]) + rho) +
                            (bound.wall ? 4.0 * (wall_speed + own_speed_[i]) : 0.0);
    return gap > margin * relative * d_interval;
  };
  for (bool changed = true; changed;) {
    changed = false;
    for (std::size_t k = 0; k < pairs; ++k) {
      const std::uint32_t i = pair_i_[k], j = pair_j_[k];
      if (!free_[i] && !free_[j]) continue;
      const double gap = pair_gap_[k];
      const bool keep_i = free_[i] && pair_keeps(i, j, gap);
      const bool keep_j = free_[j] && pair_keeps(j, i, gap);
      if (keep_i != static_cast<bool>(free_[i]) || keep_j != static_cast<bool>(free_[j])) changed = true;
      free_[i] = keep_i;
      free_[j] = keep_j;
    }
  }
  active_.clear();
  free_list_.clear();
  for (std::size_t i = 0; i < n; ++i) (free_[i] ? free_list_ : active_).push_back(static_cast<std::uint32_t>(i));
}

std::uint64_t Hybrid::advance_to(System& system, double t_target, std::uint64_t max_steps) {
  const double base = settings_.base_step_s;
  const double absorption = kLandingAbsorption * base;
  std::uint64_t steps = 0;
  while (steps < max_steps && system.time() < t_target) {
    const double t_start = system.time();
    const std::uint64_t limit =
        std::min<std::uint64_t>(static_cast<std::uint64_t>(hybrid_.max_interval_steps), max_steps - steps);
    // The first step: the rest of one a landing cut short (the steps keep their grid), else base.
    const double first = resume_step_s_ > 0.0 ? std::min(resume_step_s_, base) : base;
    const double longest = first + static_cast<double>(limit - 1) * base;
    // The interval: `limit` steps, or up to the target when that is nearer (its last step
    // cut to land there; the certificates are for the interval's actual length).
    const bool lands = t_target - t_start <= longest + absorption;
    const double d = lands ? t_target - t_start : longest;
    if (d < 2.0 * base) {  // too short for an interval: ordinary multirate steps
      steps += Multirate::advance_to(system, t_target, max_steps - steps);
      continue;
    }
    // After an interval with too few free particles the next ones are ordinary multirate
    // steps without a classification (1, 3, 7, 15 intervals after 1, 2, 3, 4 failures in a
    // row, at most kMaxSkippedIntervals): a bed where nothing flies does not pay for
    // certificates it never uses. The steps are exactly those of a classification that
    // found too few, so where nothing is free the run is the same either way.
    if (skipped_intervals_left_ > 0) {
      --skipped_intervals_left_;
      was_free_.clear();
      steps += Multirate::advance_to(system, t_target, limit);
      continue;
    }
    classify(system, d);
    if (static_cast<double>(free_list_.size()) < hybrid_.min_free_fraction * static_cast<double>(free_.size())) {
      was_free_.clear();
      skip_after_failure_ = std::min<std::uint64_t>(2 * skip_after_failure_ + 1, kMaxSkippedIntervals);
      skipped_intervals_left_ = skip_after_failure_;
      steps += Multirate::advance_to(system, t_target, limit);
      continue;
    }
    skip_after_failure_ = 0;
    // Step the active particles over the interval (velocity Verlet macro steps with merged
    // kicks, JKR sub-stepping inside), the free ones wait.
    system.restrict_to(active_);
    if (hybrid_.observer) hybrid_.observer(system, free_, t_start);
    std::uint64_t taken = 0;
    double closing_kick = 0.0;
    for (;;) {
      const double t = system.time();
      const double planned = taken == 0 ? first : base;
      const bool last = lands && t + planned >= t_target - absorption;
      const double h = last ? t_target - t : planned;
      macro_step(system, closing_kick + 0.5 * h, h, last ? t_target : t + h);
      ++taken;
      if (last)
        note_landing(planned, h);
      else
        resume_step_s_ = 0.0;
      closing_kick = 0.5 * h;
      if (hybrid_.observer) hybrid_.observer(system, free_, t_start);
      if (last || taken == limit || system.rebuild_pending()) break;
    }
    system.kick(closing_kick);
    // The free particles: the exact ballistic solution over the elapsed time (to the target
    // exactly when the interval landed on it).
    const double elapsed = system.time() - t_start;
    ParticleArrays& p = system.particles();
    const Vec3 g = system.gravity();
    for (const std::uint32_t i : free_list_) {
      p.position[i] += p.velocity[i] * elapsed + g * (0.5 * elapsed * elapsed);
      p.velocity[i] += g * elapsed;
    }
    system.unrestrict();
    was_free_ = free_;
    hybrid_stats_.free_particle_steps += free_list_.size() * taken;
    ++hybrid_stats_.intervals;
    steps += taken;
  }
  next_step_s_ = choose_macro_step(system);
  return steps;
}

}  // namespace dem
