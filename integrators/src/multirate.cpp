#include "dem/integrators/multirate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "dem/forces/walls.hpp"

namespace dem {

Multirate::Multirate(System& system, MultirateSettings settings)
    : system_(&system), settings_(settings), substepper_(settings.substeps), onsets_(system) {
  system.add_order_listener(this);
  onsets_enabled_ = settings_.locate_dashpot_events && onsets_.any_damped();
  system.compute_forces(ForceGroup::slow);
  next_step_s_ = choose_macro_step(system);
}

Multirate::~Multirate() { system_->remove_order_listener(this); }

void Multirate::particles_reordered(const ParticleOrder& order) {
  if (predicted_velocity_.size() == order.size()) order.permute(predicted_velocity_);
  for (KeptStart& kept : kept_start_) kept.i = order.new_index(kept.i);
  onsets_.permute(order);
  substepper_.permute(order);
  // cohesive_start_ is by slot of System::cohesive_particles(), whose order is kept.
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
  const Vec3 g = system.gravity();
  // The slow forces at the step's end are taken at the velocities predicted there (the
  // dashpots' v_n): v(t + h) = v(t + h/2) + (h/2) a(t) + O(h^2). With the half-step velocity
  // instead, as plain velocity Verlet has it, every dashpot lags by h/2 and the scheme is
  // first order (docs/performance.md, "Multirate: located contact onsets"). For the
  // particles that drift, v(t + h/2) is the opening kick's, so the kick-drift pass makes the
  // prediction from the kick's own acceleration (System::kick_drift, VelocityPrediction; in
  // restricted mode, the hybrid's, for the active particles); the cohesive particles'
  // follows their sub-steps, from their slow accelerations a(t), kept.
  VelocityPrediction prediction;
  if (settings_.predict_dashpot_velocity) {
    predicted_velocity_.resize(p.size());
    prediction = {predicted_velocity_.data(), 0.5 * h};
    // The particles whose v(t + h/2) changes after the kick: the cohesive ones (sub-steps)
    // and those the top wall may reflect; their a(t), kept.
    kept_start_.clear();
    for (const std::uint32_t i : cohesive) kept_start_.push_back({i, p.force[i] * p.inverse_mass[i] + g});
    if (const TopWall* top = system.top_wall())
      for (const std::uint32_t i : top->candidates()) kept_start_.push_back({i, p.force[i] * p.inverse_mass[i] + g});
  }
  if (onsets_enabled_) onsets_.begin_step(system);  // the start positions it locates events from
  cohesive_start_.resize(cohesive.size());
  for (std::size_t c = 0; c < cohesive.size(); ++c) cohesive_start_[c] = p.position[cohesive[c]];
  // slow kick for all; drift all
  bool rebuild_due = system.kick_drift(opening_kick, h, settings_.predict_dashpot_velocity ? &prediction : nullptr);
  if (!cohesive.empty()) {
    // The cohesive particles move under the JKR forces instead of drifting.
    for (std::size_t c = 0; c < cohesive.size(); ++c) p.position[cohesive[c]] = cohesive_start_[c];
    substepper_.integrate(system, t0, h, t_end);
    for (const std::uint32_t i : cohesive) rebuild_due = rebuild_due || system.displaced_beyond_skin(i);
  }
  system.set_time(t_end);
  system.finish_drift(rebuild_due);
  if (settings_.predict_dashpot_velocity) {
    for (const KeptStart& kept : kept_start_)
      predicted_velocity_[kept.i] = p.velocity[kept.i] + kept.acceleration * (0.5 * h);
  }
  // The slow forces at the predicted velocities; then back to v(t + h/2) for the closing kick.
  // The two arrays are swapped whole. In restricted mode only the stepped particles'
  // predictions are current, and the forces read only theirs: the restricted lists hold the
  // pairs of two stepped particles, the bonding terms those of cohesive ones (always
  // stepped), the walls' candidates are stepped ones (System::restrict_to).
  if (settings_.predict_dashpot_velocity) p.velocity.swap(predicted_velocity_);
  system.compute_forces(ForceGroup::slow);
  if (settings_.predict_dashpot_velocity) p.velocity.swap(predicted_velocity_);
  // The dashpot jumps of the linear contacts that began or ended inside the step, located.
  if (onsets_enabled_)
    onsets_located_ += onsets_.correct(system, t0, h, settings_.predict_dashpot_velocity ? predicted_velocity_ : p.velocity,
                                       p.velocity);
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
