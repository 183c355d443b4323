#pragma once
// A validated scene: everything a run needs, in SI units, with every default resolved.
// Produced by load_scene() from a TOML file (plus --set overrides); nothing downstream
// reads TOML. Optional parts are std::optional: an effect the scene does not list is
// absent here and is never built.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "dem/vec3.hpp"

namespace dem {

enum class RuptureCriterion { force_minimum, fixed_grip };
enum class JkrDamping { none, tsuji };
// standard: E* = 1/((1-nu1^2)/E1 + (1-nu2^2)/E2); paper_text: E* = E/(1-nu^2) as the
// paper's text writes it (equal materials only).
enum class ModulusMixing { standard, paper_text };
enum class IntegratorKind { fixed, multirate, hybrid };

struct Material {
  std::string name;
  double diameter_m = 0.0;
  double density_kg_per_m3 = 0.0;
  double youngs_modulus_pa = 0.0;
  double poisson_ratio = 0.0;
  bool cohesive = false;
  double surface_energy_j_per_m2 = 0.0;  // only meaningful when cohesive
  // Polydisperse material: each lattice particle of it draws its diameter uniformly from
  // [diameter_min, diameter_max] (materials.NAME.diameter_min / diameter_max, seeded by
  // particles.lattice.seed); unset: every particle has `diameter`. `diameter` is the
  // nominal size (the reference d of the scene's scales).
  std::optional<double> diameter_min_m;
  std::optional<double> diameter_max_m;

  double radius_m() const { return 0.5 * diameter_m; }
  double mass_kg() const;  // density * pi d^3 / 6, at the nominal diameter
  double mass_kg(double diameter) const;  // density * pi diameter^3 / 6
};

// [contact.linear]: linear spring-dashpot for every pair that is not agglomerate-agglomerate.
struct LinearContactSettings {
  double stiffness_n_per_m = 0.0;
  double restitution = 1.0;
};

// [contact.jkr]: Hertz-JKR between two cohesive particles. Present iff the scene lists it.
struct JkrContactSettings {
  RuptureCriterion rupture = RuptureCriterion::force_minimum;
  JkrDamping damping = JkrDamping::tsuji;
  double restitution = 0.9;  // target of the Tsuji damping
  ModulusMixing modulus_mixing = ModulusMixing::standard;
};

// The normal law of the pairs that are not JKR pairs ([contact] normal), and of the wall.
enum class NormalLawKind { linear_spring_dashpot, hertz };

// [contact.hertz]: Hertz normal contact with Tsuji damping (E*, R* from the materials).
struct HertzContactSettings {
  double restitution = 1.0;  // target of the Tsuji damping (1: undamped)
};

// A tangential or rolling sub-model chosen by name ([contact.tangential], [contact.rolling];
// docs/scene.md), with every parameter the model declares resolved (defaults filled), in SI
// units. model "none" has no parameters. The names and parameters come from the contact law
// registry (dem/contact/law_catalog.hpp), so the scene reader knows no law by name.
struct ContactModelChoice {
  std::string model = "none";
  std::vector<std::pair<std::string, double>> parameters;  // (key, value) in the model's declared order
  bool is_none() const { return model == "none"; }
  // The value of a declared parameter; throws std::out_of_range for a key it does not have.
  double parameter(std::string_view key) const;
};

// [walls.bottom]: smooth wall below the particles, normal law on R - (z - z_w).
struct BottomWallSettings {
  double stiffness_n_per_m = 0.0;  // linear: default contact.linear.stiffness
  NormalLawKind normal = NormalLawKind::linear_spring_dashpot;  // walls.bottom.normal
  double restitution = 1.0;        // the wall's normal restitution (1: the paper's elastic wall)
  // The wall's elastic constants, for a Hertz normal law or a Mindlin tangential law at the
  // wall (required then; an error otherwise).
  std::optional<double> youngs_modulus_pa{};
  std::optional<double> poisson_ratio{};
  // The tangential and rolling laws act at the wall too when true (default: true when
  // [contact.tangential] / [contact.rolling] name a model).
  bool friction = true;
};

// One sinusoidal term of the wall's motion.
struct Harmonic {
  double frequency_hz = 0.0;
  double amplitude_m = 0.0;
  double phase_rad = 0.0;
};

// [vibration]: z_w(t) = offset + A sin(2 pi f t + phase) + sum_k A_k sin(2 pi f_k t + phase_k).
// Needs [walls.bottom]. Without [[vibration.harmonics]] the waveform is the paper's sinusoid.
struct VibrationSettings {
  double frequency_hz = 0.0;
  double amplitude_m = 0.0;  // resolved from phi when phi is given
  double phase_rad = 0.0;
  double offset_m = 0.0;
  std::optional<double> phi;  // as given in the scene, if given
  std::vector<Harmonic> harmonics;  // [[vibration.harmonics]]: further terms (a sum of sinusoids)
};

// [walls.top]: reflective plane at z.
struct TopWallSettings {
  double z_m = 0.0;
};

struct ParticleSpec {
  Vec3 position_m;
  Vec3 velocity_m_per_s;
  std::uint32_t material = 0;  // index into Scene::materials
  bool prescribed = false;     // moves at its initial velocity whatever the forces (infinite mass)
  // The particle's own diameter: the material's `diameter`, a draw from the material's
  // diameter distribution, or the list entry's `diameter` (polydisperse scenes). 0 (a
  // particle built in code) means the material's diameter.
  double diameter_m = 0.0;
  Vec3 angular_velocity_rad_per_s{};  // [[particles.list]] angular_velocity; used only when a law rotates
  double radius_m() const { return 0.5 * diameter_m; }
};

struct Scene {
  std::string source_path;    // the file it was read from
  std::string resolved_toml;  // the fully resolved scene as TOML text (stored in the output)
  // The dotted keys written by --set overrides (and the tables they created): an error
  // about one of them names the file as "SCENE.toml (--set)", see file_of().
  std::vector<std::string> overridden_keys;
  // The file an error about `key` names: source_path, or "source_path (--set)" when the key
  // (or a table it is in) came from --set.
  std::string file_of(std::string_view key) const;
  // The key an error of a check comparing `key` with `others` names: `key`, unless `key` is
  // not from --set and one of `others` is (docs/scene.md, "--set overrides").
  std::string blamed_key(const std::string& key, const std::vector<std::string>& others) const;

  // [domain]: periodic in x and y.
  double x_length_m = 0.0;
  double y_length_m = 0.0;

  std::optional<double> gravity_m_per_s2;  // [gravity] acceleration, along -z

  std::vector<Material> materials;
  NormalLawKind normal_law = NormalLawKind::linear_spring_dashpot;  // [contact] normal
  LinearContactSettings linear;
  HertzContactSettings hertz;  // used when normal_law is hertz (or the wall's normal is)
  std::optional<JkrContactSettings> jkr;
  ContactModelChoice tangential;  // [contact.tangential]: every pair (and the wall); "none" by default
  ContactModelChoice rolling;     // [contact.rolling]

  std::optional<BottomWallSettings> bottom_wall;
  std::optional<VibrationSettings> vibration;
  std::optional<TopWallSettings> top_wall;

  // [particles]: lattice and/or explicit list, expanded; the agglomerate selection has
  // already switched the selected lattice particles to the agglomerate material.
  std::vector<ParticleSpec> particles;
  // particles.from_run: an earlier run's file (as written in the scene). load_scene_file
  // then replaces every particle's position and velocity by the file's latest checkpoint
  // and fills initial_bonds with its JKR bonds (dem/scene/initial_state.hpp).
  std::optional<std::string> initial_state_path;
  bool initial_velocities_zero = false;  // particles.from_run_velocity = "zero"
  struct InitialBond {
    std::uint32_t i = 0, j = 0;   // particle ids, i < j
    double max_overlap_m = 0.0;   // JKR loading history carried over
  };
  std::vector<InitialBond> initial_bonds;  // bonded at t = 0 whatever their overlap
  // The file of particles.from_run held JKR bonds (a cohesive earlier run): the bonds at t = 0
  // are exactly those carried over. Otherwise every cohesive pair within the bond's range at
  // t = 0 starts bonded (System: "initial bonds").
  bool bonds_carried_over = false;
  // particles.agglomerate.select = "nearest": the agglomerate is the `count` particles nearest
  // particle `centre_id` (minimum image) in the initial state; the others of the lattice take
  // `other_material`. Applied by select_nearest_agglomerate (dem/scene/initial_state.hpp).
  struct NearestAgglomerate {
    std::uint32_t centre_id = 0;
    std::size_t count = 0;
    std::uint32_t material = 0, other_material = 0;
  };
  std::optional<NearestAgglomerate> agglomerate_nearest;

  // [integrator]
  IntegratorKind integrator = IntegratorKind::fixed;
  std::optional<double> dt_s;      // fixed: the step; adaptive: the macro step near linear contacts.
                                   // Default: t_c/50 of the stiffest linear pair
  std::optional<double> max_dt_s;  // adaptive: the largest macro step (default: chosen by the integrator)
  double tolerance = 1e-6;         // adaptive: local error target of the JKR sub-steps
  double min_dt_s = 1e-15;         // adaptive: the step floor; reaching it stops the run

  // [neighbor]
  double skin_m = 0.0;  // default: 0.1 * smallest diameter
  // neighbor.reorder: the engine's particle order (dem/particle_order.hpp). "none": the scene's
  // order throughout; "cells": at every reorder_every-th neighbour build (the first included)
  // the arrays are permuted into the order of the cells the build bins into.
  enum class ParticleReorder { none, cells };
  ParticleReorder reorder = ParticleReorder::none;
  std::uint32_t reorder_every = 10;  // neighbour builds per reordering (neighbor.reorder_every)

  // [run]: end time in seconds (from run.time, or run.periods * 1/frequency).
  double end_time_s = 0.0;
  // run.threads: threads of the process (default: all cores). Not part of the run: results do
  // not depend on it, and the resolved scene omits it (docs/performance.md, "Threads").
  std::optional<int> threads;

  // [output]
  double series_interval_s = 0.0;
  std::optional<double> snapshot_interval_s;
  double checkpoint_interval_s = 0.0;  // default: 100 series intervals

  // Derived helpers.
  bool has_cohesion() const { return jkr.has_value(); }
  const Material* cohesive_material() const;  // first cohesive material, or nullptr
};

}  // namespace dem
