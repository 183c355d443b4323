#include "dem/integrators/multirate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace dem {

Multirate::Multirate(System& system, MultirateSettings settings)
    : settings_(settings), substepper_(settings.substeps), onsets_(system) {
  onsets_enabled_ = settings_.locate_dashpot_events && onsets_.any_damped();
  system.compute_forces(ForceGroup::slow);
  next_step_s_ = choose_macro_step(system);
}

double Multirate::choose_macro_step(const System& system) const {
  const double base = settings_.base_step_s;
  if (system.linear_contacts_active() || settings_.max_step_s <= base) return base;
  const ParticleArrays& p = system.particles();
  const double g = system.has_gravity() ? norm(system.gravity()) : 0.0;
  const double h_max = settings_.max_step_s;
  double free_time = std::numeric_limits<double>::infinity();
  // Linear pairs: the gap closes at most at the relative speed (uniform gravity cancels).
  for (const auto& term : system.pair_terms()) {
    if (term->bonding()) continue;
    const double cd = term->contact_distance();
    for_each_listed_pair(*term->pair_list(), p.position.data(), system.images(), [&](const ListedPair& pair) {
      const double closing = norm(p.velocity[pair.i] - p.velocity[pair.j]);
      if (closing > 0.0) free_time = std::min(free_time, (norm(pair.d) - cd) / closing);
    });
  }
  // The wall: the particle falls at most at |v_z| + g h_max, the wall rises at most at its top speed.
  if (const BottomWall* wall = system.bottom_wall()) {
    const double wall_speed = wall->motion().top_speed();
    const double highest = wall->motion().highest_position();
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double gap = p.position[i].z - p.radius[i] - highest;
      free_time = std::min(free_time, std::max(gap, 0.0) / (std::abs(p.velocity[i].z) + g * h_max + wall_speed + 1e-300));
    }
  }
  // The neighbour list: at most a quarter skin per step.
  double fastest = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) fastest = std::max(fastest, norm(p.velocity[i]));
  fastest += g * h_max;
  const double skin_time = fastest > 0.0 ? 0.25 * system.scene().skin_m / fastest : h_max;
  return std::clamp(std::min(0.5 * free_time, skin_time), base, h_max);
}

void Multirate::macro_step(System& system, double opening_kick, double h, double t_end) {
  ParticleArrays& p = system.particles();
  const auto& cohesive = system.cohesive_particles();
  const double t0 = system.time();
  // The step's start: the slow accelerations (for the velocity predictor) and the positions
  // (for the located dashpot onsets).
  // (In restricted mode, the hybrid's, only the active particles' entries: the others do
  // not move within the step, and nothing below reads their entries.)
  auto copy_stepped = [&](const std::vector<Vec3>& from, std::vector<Vec3>& to) {
    if (!system.restricted()) {
      to = from;
      return;
    }
    to.resize(from.size());
    system.for_each_stepped_particle([&](std::size_t i) { to[i] = from[i]; });
  };
  if (settings_.predict_dashpot_velocity) copy_stepped(p.force, step_start_force_);
  if (onsets_enabled_) copy_stepped(p.position, step_start_position_);
  cohesive_start_.resize(cohesive.size());
  for (std::size_t c = 0; c < cohesive.size(); ++c) cohesive_start_[c] = p.position[cohesive[c]];
  bool rebuild_due = system.kick_drift(opening_kick, h);  // slow kick for all; drift all
  if (!cohesive.empty()) {
    // The cohesive particles move under the JKR forces instead of drifting.
    for (std::size_t c = 0; c < cohesive.size(); ++c) p.position[cohesive[c]] = cohesive_start_[c];
    substepper_.integrate(system, t0, h, t_end);
    for (const std::uint32_t i : cohesive) rebuild_due = rebuild_due || system.displaced_beyond_skin(i);
  }
  system.set_time(t_end);
  system.finish_drift(rebuild_due);
  // The slow forces at the step's end, at the velocities predicted there (the dashpots'
  // v_n): v(t + h) = v(t + h/2) + (h/2) a(t) + O(h^2). With the half-step velocity instead,
  // as plain velocity Verlet has it, every dashpot lags by h/2 and the scheme is first order
  // (docs/performance.md, "Multirate: located contact onsets").
  // In restricted mode the same per active particle, by copies instead of swaps (the other
  // particles' velocities stay as they are).
  const bool restricted = system.restricted();
  if (settings_.predict_dashpot_velocity) {
    const Vec3 g = system.gravity();
    if (!restricted) {
      half_step_velocity_ = p.velocity;
    } else {
      half_step_velocity_.resize(p.size());
      predicted_velocity_.resize(p.size());
    }
    system.for_each_stepped_particle([&](std::size_t i) {
      if (restricted) half_step_velocity_[i] = p.velocity[i];
      p.velocity[i] += (step_start_force_[i] * p.inverse_mass[i] + g) * (0.5 * h);
    });
  }
  system.compute_forces(ForceGroup::slow);
  if (settings_.predict_dashpot_velocity) {
    if (!restricted) {
      predicted_velocity_.swap(p.velocity);
      p.velocity.swap(half_step_velocity_);  // back to v(t + h/2); half_step_velocity_ is scratch now
    } else {
      system.for_each_stepped_particle([&](std::size_t i) {
        predicted_velocity_[i] = p.velocity[i];
        p.velocity[i] = half_step_velocity_[i];
      });
    }
  }
  // The dashpot jumps of the linear contacts that began or ended inside the step, located.
  if (onsets_enabled_)
    onsets_located_ += onsets_.correct(system, step_start_position_, t0, h,
                                       settings_.predict_dashpot_velocity ? predicted_velocity_ : p.velocity, p.velocity);
  ++stats_.macro_steps;
  ++stats_.force_evaluations;
  stats_.particle_steps += system.stepped_particle_count();
  if (h > settings_.base_step_s) ++grown_steps_;
}

void Multirate::save_state(StateRecord& r) const {
  Integrator::save_state(r);
  r.set("base_step", settings_.base_step_s, "s");
  r.set("next_step", next_step_s_, "s");
  r.set("grown_steps", grown_steps_);
  r.set("dashpot_events_located", onsets_located_);
  r.set("resume_step", resume_step_s_, "s", "the rest of the macro step a landing cut short, taken next (0: none)");
  substepper_.save_state(r);
}

void Multirate::load_state(const StateRecord& r) {
  Integrator::load_state(r);
  if (r.real("base_step") != settings_.base_step_s)
    throw std::runtime_error("checkpoint: the base step differs from the scene's");
  next_step_s_ = r.real("next_step");
  grown_steps_ = r.count("grown_steps");
  onsets_located_ = r.has("dashpot_events_located") ? r.count("dashpot_events_located") : 0;  // absent: an older dem
  resume_step_s_ = r.has("resume_step") ? r.real("resume_step") : 0.0;  // absent: a dem that did not land
  substepper_.load_state(r);
}

std::vector<std::pair<std::string, double>> Multirate::report() const {
  auto r = Integrator::report();
  const JkrSubstepperStats& s = substepper_.stats();
  r.insert(r.end(), {{"macro_steps_grown", static_cast<double>(grown_steps_)},
                     {"dashpot_events_located", static_cast<double>(onsets_located_)},
                     {"jkr_intervals", static_cast<double>(s.intervals)},
                     {"jkr_substeps", static_cast<double>(s.substeps)},
                     {"jkr_substeps_rejected", static_cast<double>(s.rejected)},
                     {"jkr_events_located", static_cast<double>(s.events)},
                     {"jkr_particle_substeps", static_cast<double>(s.particle_substeps)}});
  return r;
}

double Multirate::step(System& system) {
  const double h = planned_step();
  return advance_to(system, INFINITY, 1) ? h : 0.0;
}

double Multirate::planned_step() const {
  return resume_step_s_ > 0.0 ? std::min(resume_step_s_, next_step_s_) : next_step_s_;
}

void Multirate::note_landing(double planned, double taken) {
  resume_step_s_ = planned - taken > kLandingAbsorption * settings_.base_step_s ? planned - taken : 0.0;
}

std::uint64_t Multirate::advance_to(System& system, double t_target, std::uint64_t max_steps) {
  // The step that would end within this of the target (or past it) lands on the target.
  const double landing_from = t_target - kLandingAbsorption * settings_.base_step_s;
  std::uint64_t steps = 0;
  double closing_kick = 0.0;  // the previous step's closing half kick, merged into the next opening one
  while (steps < max_steps && system.time() < t_target) {
    const double t = system.time();
    const double planned = planned_step();
    const bool lands = t + planned >= landing_from;
    const double h = lands ? t_target - t : planned;
    macro_step(system, closing_kick + 0.5 * h, h, lands ? t_target : t + h);
    ++steps;
    if (lands)
      note_landing(planned, h);
    else
      resume_step_s_ = 0.0;
    next_step_s_ = choose_macro_step(system);  // from the state, not from h
    closing_kick = 0.5 * h;
  }
  if (steps > 0) system.kick(closing_kick);  // the block's closing half kick
  return steps;
}

}  // namespace dem
