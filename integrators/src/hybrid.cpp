#include "dem/integrators/hybrid.hpp"

#include <algorithm>
#include <cmath>

namespace dem {

Hybrid::Hybrid(System& system, MultirateSettings settings, HybridSettings hybrid)
    : Multirate(system, settings), hybrid_(hybrid) {}

double Hybrid::saved_fraction() const {
  const double total = static_cast<double>(stats_.particle_steps + hybrid_stats_.free_particle_steps);
  return total > 0.0 ? static_cast<double>(hybrid_stats_.free_particle_steps) / total : 0.0;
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
  r.set("hybrid_was_free", was_free_, "1", "1 for each particle certified free for the last interval (engine order)");
}

void Hybrid::load_state(const StateRecord& r) {
  Multirate::load_state(r);
  hybrid_stats_.intervals = r.count("hybrid_intervals");
  hybrid_stats_.free_particle_steps = r.count("hybrid_free_particle_steps");
  hybrid_stats_.certification_failures = r.count("hybrid_certification_failures");
  was_free_ = r.get<std::vector<std::uint8_t>>("hybrid_was_free");
}

void Hybrid::classify(const System& system, double d_interval) {
  const ParticleArrays& p = system.particles();
  const std::size_t n = p.size();
  const double g = system.has_gravity() ? norm(system.gravity()) : 0.0;
  const BottomWall* wall = system.bottom_wall();
  const double wall_speed = wall ? wall->motion().top_speed() : 0.0;
  double fastest = 0.0;
  for (std::size_t i = 0; i < n; ++i) fastest = std::max(fastest, norm(p.velocity[i]));
  // S: a wall bounce adds at most 2 U0; an oblique collision of equal masses can raise a
  // speed by up to sqrt(2) (|v1'|^2 <= |v1|^2 + |v2|^2); the factor 2 allows two of them
  // within the interval (an interval is shorter than two contact durations).
  const double speed_bound = 2.0 * (fastest + 2.0 * wall_speed) + g * d_interval;
  const double wall_top = wall ? wall->motion().highest_position(system.time(), system.time() + d_interval) : 0.0;
  const TopWall* top = system.top_wall();
  const auto& reference = system.neighbor_search().reference_positions();
  const double half_skin = 0.5 * system.scene().skin_m;

  // A particle certified free for the last interval must not be in contact now.
  bool check = was_free_.size() == n;
  if (check && wall) {  // nor below the wall's surface (the interval bound was too low)
    const double z_wall = wall->motion().position(system.time());
    for (std::size_t i = 0; i < n; ++i)
      if (was_free_[i] && p.position[i].z - p.radius[i] < z_wall) ++hybrid_stats_.certification_failures;
  }
  free_.assign(n, 1);
  for (const std::uint32_t i : system.cohesive_particles()) free_[i] = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!free_[i]) continue;
    const double own = norm(p.velocity[i]) + g * d_interval;  // s_i
    const double travel = own * d_interval;
    bool is_free = norm(p.position[i] - reference[i]) + travel < half_skin;
    if (wall) is_free = is_free && p.position[i].z - p.radius[i] - wall_top > travel;
    if (top) is_free = is_free && top->z() - (p.position[i].z + p.radius[i]) > travel;
    free_[i] = is_free;
  }
  // Pairs. Two free particles move ballistically under the same gravity, so their gap
  // closes at most at |v_i - v_j|; a pair with an active partner closes at most at s_i + S.
  // A particle found active can spoil its neighbours' certificates: repeat until nothing
  // changes (a few passes; the first one also finds the contacts).
  for (bool changed = true; changed;) {
    changed = false;
    for (const auto& term : system.pair_terms()) {
      const double cd = term->contact_distance();
      for_each_listed_pair(*term->pair_list(), p.position.data(), system.images(), [&](const ListedPair& pair) {
        const std::uint32_t i = pair.i, j = pair.j;
        const bool checked = check && (was_free_[i] || was_free_[j]);
        if (!free_[i] && !free_[j] && !checked) return;
        const double gap = norm(pair.d) - cd;
        if (checked && gap < 0.0) ++hybrid_stats_.certification_failures;
        bool keep_i = free_[i], keep_j = free_[j];
        if (gap <= 0.0) {
          keep_i = keep_j = false;
        } else if (free_[i] && free_[j]) {
          keep_i = keep_j = gap > norm(p.velocity[i] - p.velocity[j]) * d_interval;
        } else {
          if (free_[i]) keep_i = gap > (norm(p.velocity[i]) + g * d_interval + speed_bound) * d_interval;
          if (free_[j]) keep_j = gap > (norm(p.velocity[j]) + g * d_interval + speed_bound) * d_interval;
        }
        if (keep_i != static_cast<bool>(free_[i]) || keep_j != static_cast<bool>(free_[j])) changed = true;
        free_[i] = keep_i;
        free_[j] = keep_j;
      });
    }
    check = false;  // count failures once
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
    classify(system, d);
    if (static_cast<double>(free_list_.size()) < hybrid_.min_free_fraction * static_cast<double>(free_.size())) {
      was_free_.clear();
      steps += Multirate::advance_to(system, t_target, limit);
      continue;
    }
    // Step the active particles over the interval (velocity Verlet macro steps with merged
    // kicks, JKR sub-stepping inside), the free ones wait.
    system.restrict_to(active_);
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
