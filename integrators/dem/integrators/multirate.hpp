#pragma once
// Adaptive multirate stepping (integrator.kind = "multirate"): impulse multiple time
// stepping (r-RESPA; Tuckerman, Berne & Martyna 1992) with a velocity-Verlet macro step.
//
//   slow forces  gravity, the wall, every linear contact: half kicks at the macro step H
//   fast forces  the JKR pairs of the agglomerate: integrated alone between the half kicks
//                by the JkrSubstepper (adaptive sub-steps, touch and rupture located)
//
// One macro step: v += (H/2)(F_slow/m + g) for all particles; the cohesive particles move
// under the JKR forces over [t, t + H] (sub-stepped), every other particle drifts
// x += H v; F_slow at the new positions; v += (H/2)(F_slow/m + g). Consecutive half kicks
// are merged as in velocity Verlet. The macro step that reaches a target of advance_to (a
// sample time, the end) is cut to end on it, and the rest of it is the next macro step
// (unless the step chosen then is shorter), so that the macro steps keep their grid through
// a sample as the fixed step does (velocity_verlet.hpp says why).
//
// Macro step: the base step (integrator.dt, default t_c/50) while any linear contact is
// active; when none is, the step grows up to integrator.max_dt but stays below half the
// predicted time of the first possible linear contact (gap / relative speed, pairs and
// wall) and below a quarter skin per step for the fastest particle, so the base step is
// back before a contact starts. The base step is within the Verlet stability bound of the
// linear contacts (make_integrator refuses one that is not).
//
// Second order across damped linear contacts (docs/performance.md, "Multirate: located
// contact onsets"): the slow forces at a step's end are evaluated at the velocities
// predicted there, v(t + h/2) + (h/2) a(t), not at v(t + h/2) (the dashpots' lag made the
// scheme first order), and the dashpot jumps where a contact with a cohesive particle
// begins or ends inside the step are located and integrated (DashpotOnsets).
#include <vector>

#include "dem/integrators/dashpot_onsets.hpp"
#include "dem/integrators/integrator.hpp"
#include "dem/integrators/jkr_substepper.hpp"

namespace dem {

struct MultirateSettings {
  double base_step_s = 0.0;
  double max_step_s = 0.0;
  JkrSubstepperSettings substeps;
  // The two corrections that make the scheme second order across damped linear contacts
  // (docs/performance.md, "Multirate: located contact onsets"); off only to measure what
  // each one does (tests, the work-precision study).
  bool predict_dashpot_velocity = true;  // slow forces at the predicted end-of-step velocity
  bool locate_dashpot_events = true;     // located dashpot jumps at touch and separation
};

class Multirate : public Integrator, public ParticleOrderListener {
 public:
  // Replaces the system's forces by the slow forces (the cohesive terms are integrated here).
  // Listens to the system's particle order (System::add_order_listener) while it lives.
  Multirate(System& system, MultirateSettings settings);
  ~Multirate() override;
  Multirate(const Multirate&) = delete;
  Multirate& operator=(const Multirate&) = delete;
  // The per-particle working data of a macro step follows a reordering rebuild inside it.
  void particles_reordered(const ParticleOrder& order) override;
  std::string kind() const override { return "multirate"; }
  double step(System& system) override;
  std::uint64_t advance_to(System& system, double t_target, std::uint64_t max_steps) override;
  double next_step_size() const override { return next_step_s_; }
  std::vector<std::pair<std::string, double>> report() const override;
  void save_state(StateRecord& record) const override;
  void load_state(const StateRecord& record) override;

  const MultirateSettings& settings() const { return settings_; }
  const JkrSubstepperStats& substep_stats() const { return substepper_.stats(); }
  std::uint64_t grown_steps() const { return grown_steps_; }  // macro steps above the base step
  double rest_of_cut_step() const { return resume_step_s_; }  // taken next; 0: none

 protected:
  // The macro step to take from the system's current state.
  double choose_macro_step(const System& system) const;
  // The next macro step: the rest of one a landing cut short, else the chosen one.
  double planned_step() const;
  // After a step of `taken` that landed on a target where `planned` was planned: the rest
  // is taken next (none when it is within the landing absorption).
  void note_landing(double planned, double taken);
  // One macro step of length h with opening kick `opening_kick`, forces recomputed at the
  // end, where the system's time is set to t_end (t + h, or the target a shortened step
  // lands on, exactly).
  void macro_step(System& system, double opening_kick, double h, double t_end);

  System* system_;  // listened to
  MultirateSettings settings_;
  JkrSubstepper substepper_;
  std::vector<Vec3> cohesive_start_;
  DashpotOnsets onsets_;
  bool onsets_enabled_ = true;  // locate_dashpot_events and some linear law is damped
  std::uint64_t onsets_located_ = 0;
  // Working data of a macro step.
  std::vector<Vec3> predicted_velocity_;           // by particle: v(t + h) predicted
  // The particles whose v(t + h/2) changes after the opening kick (the cohesive particles,
  // then the top wall's candidates, which it may reflect): their slow a(t).
  struct KeptStart {
    std::uint32_t i;
    Vec3 acceleration;
  };
  std::vector<KeptStart> kept_start_;
  double next_step_s_ = 0.0;
  double resume_step_s_ = 0.0;  // the rest of the macro step the last landing cut short (0: none)
  std::uint64_t grown_steps_ = 0;
};

}  // namespace dem
