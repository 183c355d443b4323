#include "dem/system.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <fmt/format.h>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/forces/contact_terms.hpp"
#include "dem/numerical_error.hpp"
#include "dem/parallel/parallel_for.hpp"
#include "dem/periodic_box.hpp"
#include "dem/scene/scene_loader.hpp"

namespace dem {


System::System(const Scene& scene) : scene_(scene) {
  const std::size_t n = scene.particles.size();
  const std::size_t m = scene.materials.size();
  if (n == 0) throw SceneError(scene.source_path, "particles", "the scene has no particles");
  if (n > kMaxParticles) throw SceneError(scene.source_path, "particles", "too many particles");

  // Particle arrays, in scene order.
  std::vector<std::size_t> count_of_material(m, 0);
  particles_.id.resize(n);
  particles_.material.resize(n);
  particles_.position.resize(n);
  particles_.velocity.resize(n);
  particles_.force.assign(n, Vec3{});
  particles_.inverse_mass.resize(n);
  particles_.radius.resize(n);
  // A material is uniform when every particle of it has the material's diameter: its pairs
  // then use the laws at the nominal sizes, computed once (docs/architecture.md).
  std::vector<bool> uniform_material(m, true);
  const bool rotation = scene_needs_rotation(scene);
  if (rotation) {
    particles_.angular_velocity.resize(n);
    particles_.torque.assign(n, Vec3{});
    particles_.inverse_moment_of_inertia.resize(n);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const ParticleSpec& p = scene.particles[i];
    const Material& mat = scene.materials[p.material];
    particles_.id[i] = static_cast<ParticleId>(i);
    particles_.material[i] = p.material;
    particles_.position[i] = p.position_m;
    particles_.velocity[i] = p.velocity_m_per_s;
    particles_.inverse_mass[i] = inverse_mass(scene, p);
    const double diameter = particle_diameter(scene, p);
    particles_.radius[i] = 0.5 * diameter;
    if (diameter != mat.diameter_m) uniform_material[p.material] = false;
    if (rotation) {
      particles_.angular_velocity[i] = p.angular_velocity_rad_per_s;
      // Solid sphere: I = (2/5) m R^2.
      const double radius = particles_.radius[i];
      particles_.inverse_moment_of_inertia[i] = particles_.inverse_mass[i] / (0.4 * radius * radius);
    }
    ++count_of_material[p.material];
    if (mat.cohesive && scene.jkr) cohesive_particles_.push_back(static_cast<std::uint32_t>(i));
  }
  if (scene.gravity_m_per_s2) gravity_ = Vec3{0.0, 0.0, -*scene.gravity_m_per_s2};

  // Reference speed for the blow-up check: the fastest of the wall, the initial particles
  // and a free fall over the initial height range; at least 1 mm/s.
  const double highest_wall_speed = scene.bottom_wall ? make_wall_motion(scene)->top_speed() : 0.0;
  double reference_speed = std::max(1e-3, highest_wall_speed);
  double z_low = std::numeric_limits<double>::infinity(), z_high = -z_low;
  for (std::size_t i = 0; i < n; ++i) {
    reference_speed = std::max(reference_speed, norm(particles_.velocity[i]));
    z_low = std::min(z_low, particles_.position[i].z);
    z_high = std::max(z_high, particles_.position[i].z);
  }
  if (gravity_) {
    const double drop = (scene.top_wall ? scene.top_wall->z_m : z_high) - std::min(z_low, 0.0);
    reference_speed = std::max(reference_speed, std::sqrt(2.0 * *scene.gravity_m_per_s2 * std::max(drop, 0.0)));
  }
  speed_limit_m_per_s_ = 100.0 * reference_speed;

  const Material* cohesive = scene.cohesive_material();
  reference_diameter_m_ = cohesive ? cohesive->diameter_m : scene.materials.front().diameter_m;

  if (!cohesive_particles_.empty()) {
    std::vector<ParticleId> members;
    for (std::uint32_t i : cohesive_particles_) members.push_back(particles_.id[i]);
    bonds_ = std::make_unique<graph::BondNetwork>(std::move(members), n);
  }

  // Pair classes: one per unordered pair of materials that can meet; JKR between two
  // cohesive materials when the scene has [contact.jkr], the linear law otherwise.
  NeighborSearchConfig config;
  config.x_length_m = scene.x_length_m;
  config.y_length_m = scene.y_length_m;
  config.skin_m = scene.skin_m;
  config.material_count = static_cast<std::uint32_t>(m);
  config.class_of_materials.assign(m * m, -1);
  shortest_contact_time_s_ = std::numeric_limits<double>::infinity();
  stability_limit_s_ = std::numeric_limits<double>::infinity();
  double jkr_contact_time = std::numeric_limits<double>::infinity();
  // Per material: the largest and smallest particle diameters and the smallest mass.
  // (A uniform material's are its own, bit for bit: the paper's step is t_c/50 of its mass.)
  std::vector<double> largest_diameter(m, 0.0), smallest_diameter(m, INFINITY), smallest_mass(m, INFINITY);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t a = particles_.material[i];
    const double diameter = 2.0 * particles_.radius[i];
    largest_diameter[a] = std::max(largest_diameter[a], diameter);
    smallest_diameter[a] = std::min(smallest_diameter[a], diameter);
    smallest_mass[a] = std::min(smallest_mass[a], scene.materials[a].mass_kg(diameter));
  }
  for (std::size_t a = 0; a < m; ++a)
    if (uniform_material[a]) smallest_mass[a] = scene.materials[a].mass_kg();
  auto largest_contact_distance = [&](std::size_t a, std::size_t b) {
    return uniform_material[a] && uniform_material[b] ? scene.materials[a].radius_m() + scene.materials[b].radius_m()
                                                      : 0.5 * (largest_diameter[a] + largest_diameter[b]);
  };
  auto smallest_radius_of = [&](std::size_t a, std::size_t b) {
    return reduced(0.5 * smallest_diameter[a], 0.5 * smallest_diameter[b]);
  };
  // A Hertz contact's time scale at the reference speed (it depends on the speed), and its
  // stability bound 2 sqrt(m*/k) at the stiffness of the peak overlap at that speed.
  auto note_hertz_contact = [&](const Hertz& law, double reduced_mass) {
    const HertzParams& hp = law.params();
    shortest_contact_time_s_ = std::min(shortest_contact_time_s_, law.contact_time(reference_speed));
    const double peak_overlap = std::pow(15.0 * reduced_mass * reference_speed * reference_speed /
                                             (16.0 * hp.effective_modulus_pa * std::sqrt(hp.effective_radius_m)),
                                         0.4);
    const double peak_stiffness = 2.0 * hp.effective_modulus_pa * std::sqrt(hp.effective_radius_m * peak_overlap);
    stability_limit_s_ = std::min(stability_limit_s_, 2.0 * std::sqrt(reduced_mass / peak_stiffness));
  };
  for (std::size_t a = 0; a < m; ++a) {
    for (std::size_t b = a; b < m; ++b) {
      const bool can_meet = a == b ? count_of_material[a] >= 2 : count_of_material[a] >= 1 && count_of_material[b] >= 1;
      if (!can_meet) continue;
      const Material& ma = scene.materials[a];
      const Material& mb = scene.materials[b];
      const int c = static_cast<int>(pair_terms_.size());
      config.class_of_materials[a * m + b] = c;
      config.class_of_materials[b * m + a] = c;
      const double contact_distance = ma.radius_m() + mb.radius_m();
      const bool uniform = uniform_material[a] && uniform_material[b];
      // The smallest particles of the two materials bound the contact times from below.
      const double smallest_reduced_mass = reduced(smallest_mass[a], smallest_mass[b]);
      const PairModel model = pair_model(scene, static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b));
      pair_terms_.push_back(
          make_pair_term(scene, static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b), uniform, bonds_.get()));
      if (model.jkr) {
        HertzJkr law(*model.jkr);
        // Bonded pairs interact down to the rupture overlap; the list must hold them.
        config.class_range_m.push_back(largest_contact_distance(a, b) - law.rupture_overlap() + law.touch_tolerance());
        if (scene.skin_m < 10.0 * std::abs(law.rupture_overlap())) {
          // The rupture overlap comes from the pair's materials: blame an override of those.
          std::vector<std::string> others;
          for (const char* k : {"surface_energy", "youngs_modulus", "poisson_ratio", "diameter"})
            for (const Material* x : {&ma, &mb}) others.push_back("materials." + x->name + "." + k);
          const std::string key = scene.blamed_key("neighbor.skin", others);
          throw SceneError(scene.file_of(key), key, "must exceed 10 JKR rupture overlaps");
        }
        // Its time scale at the reference speed enters the default step only for scenes
        // without linear contacts (the JKR pairs' own stiffness is far below k_n).
        jkr_contact_time = std::min(jkr_contact_time, law.contact_time(reference_speed));
      } else if (model.hertz) {
        config.class_range_m.push_back(largest_contact_distance(a, b));
        const Hertz law = Hertz(*model.hertz).rescaled({contact_distance, smallest_radius_of(a, b), smallest_reduced_mass});
        note_hertz_contact(law, smallest_reduced_mass);
      } else {
        const LinearSpringDashpot law = LinearSpringDashpot(*model.linear).rescaled(
            {contact_distance, model.scales.effective_radius_m, smallest_reduced_mass});
        config.class_range_m.push_back(largest_contact_distance(a, b));
        shortest_contact_time_s_ = std::min(shortest_contact_time_s_, law.contact_time(smallest_reduced_mass));
        stability_limit_s_ = std::min(stability_limit_s_, law.stability_limit(smallest_reduced_mass));
      }
      class_contact_distance_m_.push_back(contact_distance);
    }
  }
  pair_lists_.resize(pair_terms_.size());

  if (scene.bottom_wall) {
    bottom_wall_ = make_bottom_wall(scene, make_wall_motion(scene), count_of_material, uniform_material, n);
    for (std::size_t a = 0; a < m; ++a) {
      if (count_of_material[a] == 0) continue;
      const PairModel model = wall_model(scene, static_cast<std::uint32_t>(a));
      const double mass = smallest_mass[a];
      if (model.hertz) {
        note_hertz_contact(Hertz(*model.hertz).rescaled({0.5 * smallest_diameter[a], 0.5 * smallest_diameter[a], mass}),
                           mass);
      } else {
        const LinearSpringDashpot law = LinearSpringDashpot(*model.linear).rescaled({0.0, 0.0, mass});
        shortest_contact_time_s_ = std::min(shortest_contact_time_s_, law.contact_time(mass));
        stability_limit_s_ = std::min(stability_limit_s_, law.stability_limit(mass));
      }
    }
  }
  if (scene.top_wall) top_wall_.emplace(scene.top_wall->z_m);
  if (!std::isfinite(shortest_contact_time_s_)) shortest_contact_time_s_ = jkr_contact_time;
  if (!std::isfinite(shortest_contact_time_s_)) {  // nothing ever touches: a free-flight scene
    shortest_contact_time_s_ = scene.end_time_s;
  }
  if (!std::isfinite(stability_limit_s_)) stability_limit_s_ = 2.0 / std::numbers::pi * shortest_contact_time_s_;

  if (config.class_range_m.empty()) {  // a single particle, or nothing that interacts
    config.class_range_m.push_back(2.0 * particles_.radius.front());
  }
  try {
    neighbors_ = NeighborSearch(std::move(config));
  } catch (const std::invalid_argument& e) {
    throw SceneError(scene.file_of("domain.x_length"), "domain.x_length", e.what());
  }

  record_initial_bonds(scene);
  rebuild_neighbors();
  compute_forces();
  initial_energy_j_ = mechanical_energy();
}

// Bonds carried over from an earlier run (particles.from_run) are formed at t = 0 before the
// first force evaluation, so that a bond in tension (overlap < 0) stays a bond; the event
// records the overlap and normal velocity then, as for the pairs found touching.
//
// Without carried-over bonds, every pair of cohesive particles within the bond's range at
// t = 0 (overlap above the rupture overlap) starts bonded, with the loading history a bond
// at that overlap has (its largest overlap so far: the overlap itself, or 0 for a pair in
// tension): the agglomerate is taken as formed before t = 0, so that a perturbation far below
// the JKR range (a lattice jittered by 1e-12 m) keeps every bond of the lattice (docs/scene.md).
void System::record_initial_bonds(const Scene& scene) {
  if (!bonds_) {
    if (!scene.initial_bonds.empty())
      throw SceneError(scene.file_of("particles.from_run"), "particles.from_run",
                       "bonds given, but the scene has no cohesive particles");
    return;
  }
  std::vector<std::size_t> index_of(particles_.size());
  for (std::size_t k = 0; k < particles_.size(); ++k) index_of[particles_.id[k]] = k;
  auto form = [&](std::size_t i, std::size_t j, std::optional<double> max_overlap) {
    const Vec3 r = minimum_image(particles_.position[i] - particles_.position[j], scene.x_length_m, scene.y_length_m);
    const double distance = norm(r);
    const Vec3 normal = r * (1.0 / distance);
    const double overlap = particles_.radius[i] + particles_.radius[j] - distance;
    bonds_->record_transition(0.0, particles_.id[i], particles_.id[j], graph::BondEventKind::formed, overlap,
                              dot(particles_.velocity[i] - particles_.velocity[j], normal));
    bonds_->note_overlap(particles_.id[i], particles_.id[j], max_overlap ? *max_overlap : std::max(overlap, 0.0));
  };
  for (const Scene::InitialBond& b : scene.initial_bonds) form(index_of[b.i], index_of[b.j], b.max_overlap_m);
  if (scene.bonds_carried_over) return;
  // All cohesive pairs: the agglomerate is small (33 particles, 528 pairs), once per run.
  for (std::size_t a = 0; a < cohesive_particles_.size(); ++a) {
    for (std::size_t b = a + 1; b < cohesive_particles_.size(); ++b) {
      std::size_t i = cohesive_particles_[a], j = cohesive_particles_[b];
      if (particles_.id[i] > particles_.id[j]) std::swap(i, j);
      const PairModel model = pair_model(scene, particles_.material[i], particles_.material[j]);
      if (!model.jkr) continue;
      HertzJkr law(*model.jkr);
      if (particles_.radius[i] + particles_.radius[j] != model.scales.contact_distance_m)  // polydisperse
        law = law.rescaled(pair_scales(particles_.radius[i], particles_.radius[j], 1.0 / particles_.inverse_mass[i],
                                       1.0 / particles_.inverse_mass[j]));
      const Vec3 r = minimum_image(particles_.position[i] - particles_.position[j], scene.x_length_m, scene.y_length_m);
      const double overlap = particles_.radius[i] + particles_.radius[j] - norm(r);
      if (overlap > law.rupture_overlap() && !bonds_->bonded(particles_.id[i], particles_.id[j])) form(i, j, std::nullopt);
    }
  }
}

System::~System() = default;

double System::mechanical_energy() const {
  const double g = gravity_ ? -gravity_->z : 0.0;
  // A blocked sum (dem/parallel/parallel_for.hpp): the same bits on any number of threads.
  double energy = blocked_sum<double>(particles_.size(), [&](std::size_t i) {
    if (particles_.inverse_mass[i] == 0.0) return 0.0;  // prescribed: no finite energy
    const double m = 1.0 / particles_.inverse_mass[i];
    double e = 0.5 * m * norm_squared(particles_.velocity[i]) + m * g * particles_.position[i].z;
    if (particles_.rotates())
      e += 0.5 * norm_squared(particles_.angular_velocity[i]) / particles_.inverse_moment_of_inertia[i];
    return e;
  });
  for (const auto& term : pair_terms_) energy += term->potential_energy(particles_, neighbors_.images());
  if (bottom_wall_) energy += bottom_wall_->potential_energy(particles_, time_s_);
  return energy;
}

void System::rebuild_neighbors() {
  check_finite();
  build_neighbor_lists();
}

// After a drift: the reference positions moved with the bed when that keeps every particle
// near its own (NeighborSearch::recentre; the lists stay complete), else a rebuild. With
// incremental updates the argument holds for their per-particle references as well (the
// shift changes no difference r_a - r_b); their cells are those of the unshifted
// references, so after a re-centring the next rebuild re-bins every particle.
void System::refresh_neighbors() {
  check_displacements();
  if (neighbors_.recentre(particles_)) {
    // The walls' candidates anew, at the new reference positions (as after a build, where
    // they are the positions): a particle stays within skin/2 of its reference until the
    // next refresh, inside the candidates' margin of a skin. At the references, a resumed
    // run selects the same ones (System::load_state).
    const std::vector<Vec3>& at = neighbors_.reference_positions();
    if (bottom_wall_) bottom_wall_->select_candidates(particles_, scene_.skin_m, nullptr, &at);
    if (top_wall_) top_wall_->select_candidates(particles_, scene_.skin_m, nullptr, &at);
    return;
  }
  build_neighbor_lists();
}

void System::check_displacements() const {
  check_finite();
  // A rebuild is due once a displacement from the reference positions exceeds skin/2; if one
  // is beyond the whole skin, the particle moved more than skin/2 within a single step (the
  // references stay put between refreshes), and could have passed a neighbour outside the
  // list unseen: the trajectory cannot be trusted.
  const auto& reference = neighbors_.reference_positions();
  if (reference.size() != particles_.size()) return;
  const double skin = scene_.skin_m;
  for (std::size_t i = 0; i < particles_.size(); ++i) {
    const double moved = norm(particles_.position[i] - reference[i]);
    if (moved > skin) {
      throw NumericalError(fmt::format("particle {} moved {:.4g} m from its neighbour-list reference position, more "
                                       "than the skin {:.4g} m: it crossed more than half the skin in one step "
                                       "(speed {:.4g} m/s), so a contact may have been missed, at t = {:.9g} s",
                                       particles_.id[i], moved, skin, norm(particles_.velocity[i]), time_s_),
                           time_s_);
    }
  }
}

void System::check_finite() const {
  const std::int64_t bad = NeighborSearch::first_non_finite(particles_);
  if (bad >= 0) {
    const auto i = static_cast<std::size_t>(bad);
    const Vec3 x = particles_.position[i], v = particles_.velocity[i];
    throw NumericalError(fmt::format("non-finite state of particle {} at t = {:.9g} s: position ({}, {}, {}) m, "
                                     "velocity ({}, {}, {}) m/s",
                                     particles_.id[i], time_s_, x.x, x.y, x.z, v.x, v.y, v.z),
                         time_s_);
  }
}

void System::build_neighbor_lists() {
  for (const auto& term : pair_terms_) term->stash_history(particles_);  // by particle id
  const bool reorder = reorder_due();
  if (reorder) reorder_particles(ParticleOrder::from_old_of_new(neighbors_.cell_order(particles_)));
  if (incremental_ && (reorder || neighbors_.reference_shift()))
    incremental_->rebuild_all(particles_, neighbors_, pair_lists_);  // all indices changed, or the cells stale
  else if (incremental_)
    incremental_->update(particles_, neighbors_, pair_lists_);
  else
    neighbors_.build(particles_, pair_lists_);
  for (std::size_t c = 0; c < pair_terms_.size(); ++c) pair_terms_[c]->attach(pair_lists_[c], particles_);
  if (bottom_wall_) bottom_wall_->select_candidates(particles_, scene_.skin_m);
  if (top_wall_) top_wall_->select_candidates(particles_, scene_.skin_m);
}

bool System::reorder_due() const {
  return scene_.reorder == Scene::ParticleReorder::cells && neighbors_.build_count() % scene_.reorder_every == 0;
}

void System::reorder_particles(const ParticleOrder& order) {
  ParticleArrays& p = particles_;
  order.permute(p.id);
  order.permute(p.material);
  order.permute(p.position);
  order.permute(p.velocity);
  order.permute(p.force);
  order.permute(p.inverse_mass);
  order.permute(p.radius);
  order.permute(p.angular_velocity);  // (empty without rotation: stays empty)
  order.permute(p.torque);
  order.permute(p.inverse_moment_of_inertia);
  // In id order before and after: remapped in place, the list keeps its order.
  order.remap(cohesive_particles_);
  if (bottom_wall_) bottom_wall_->permute(order);
  active_.clear();  // (restricted mode only, and restrict_to sets it)
  for (ParticleOrderListener* listener : order_listeners_) listener->particles_reordered(order);
  ++reorders_;
}

void System::add_order_listener(ParticleOrderListener* listener) { order_listeners_.push_back(listener); }

void System::remove_order_listener(ParticleOrderListener* listener) {
  order_listeners_.erase(std::remove(order_listeners_.begin(), order_listeners_.end(), listener),
                         order_listeners_.end());
}

void System::use_incremental_neighbor_updates() {
  if (restricted_) throw std::logic_error("System::use_incremental_neighbor_updates: restricted mode");
  if (incremental_) return;
  incremental_ = std::make_unique<NeighborUpdate>(neighbors_.config());
  for (const auto& term : pair_terms_) term->stash_history(particles_);
  // A full build like any other: it reorders when one is due (neighbor.reorder_every).
  if (reorder_due()) reorder_particles(ParticleOrder::from_old_of_new(neighbors_.cell_order(particles_)));
  incremental_->rebuild_all(particles_, neighbors_, pair_lists_);
  for (std::size_t c = 0; c < pair_terms_.size(); ++c) pair_terms_[c]->attach(pair_lists_[c], particles_);
  if (bottom_wall_) bottom_wall_->select_candidates(particles_, scene_.skin_m);
  if (top_wall_) top_wall_->select_candidates(particles_, scene_.skin_m);
}

void System::set_particle_state(const std::vector<Vec3>& positions, const std::vector<Vec3>& velocities,
                                double time_s) {
  if (positions.size() != particles_.size() || velocities.size() != particles_.size())
    throw std::invalid_argument("set_particle_state: expected one position and one velocity per particle");
  particles_.position = positions;
  particles_.velocity = velocities;
  time_s_ = time_s;
  rebuild_neighbors();
  compute_forces();
}

void System::compute_forces(ForceGroup group) {
  auto clear = [&](std::vector<Vec3>& a) {
    if (restricted_)
      parallel_for(active_.size(), [&](std::size_t k) { a[active_[k]] = Vec3{}; });
    else
      parallel_for(a.size(), [&](std::size_t i) { a[i] = Vec3{}; });
  };
  if (!forces_cleared_) clear(particles_.force);
  if (particles_.rotates()) clear(particles_.torque);  // the torques are cleared here, not in kick_drift
  forces_cleared_ = false;
  bool linear_contact = false;
  for (std::size_t c = 0; c < pair_terms_.size(); ++c) {
    PairTermBase& term = *pair_terms_[c];
    if (group == ForceGroup::slow && !term.has_slow_part()) continue;
    OverlapWatch watch;
    term.accumulate(particles_, neighbors_.images(), time_s_, watch, group);
    if (watch.worst_fraction > kOverlapLimitFraction)
      report_overlap(watch.i, watch.j, watch.worst_overlap_m, watch.contact_distance_m);
    if (!term.bonding() && watch.worst_overlap_m > 0.0) linear_contact = true;
    // The tangential and rolling springs of bonded pairs are slow-group forces as stiff as
    // a linear contact can be: while any bond exists the macro step must resolve them too.
    if (term.bonding() && term.needs_rotation() && bonds_ && bonds_->bond_count() > 0) linear_contact = true;
  }
  if (bottom_wall_) {
    bottom_wall_->accumulate(particles_, time_s_);
    const std::uint32_t i = bottom_wall_->worst_particle();
    if (bottom_wall_->worst_overlap() > kOverlapLimitFraction * particles_.radius[i]) {
      throw NumericalError(fmt::format("overlap of particle {} with the bottom wall reached {:.4g} m ({:.3g} of its "
                                       "radius; the bound is {}) at t = {:.9g} s",
                                       particles_.id[i], bottom_wall_->worst_overlap(),
                                       bottom_wall_->worst_overlap() / particles_.radius[i], kOverlapLimitFraction,
                                       time_s_),
                           time_s_);
    }
    if (bottom_wall_->worst_overlap() > 0.0) linear_contact = true;  // the wall's law has no bond
    // Trapezoid rule over the evaluation times (an evaluation at the same time replaces).
    const double power = bottom_wall_->power();
    if (time_s_ > wall_power_time_s_) wall_work_j_ += 0.5 * (wall_power_w_ + power) * (time_s_ - wall_power_time_s_);
    wall_power_w_ = power;
    wall_power_time_s_ = time_s_;
  }
  linear_contacts_active_ = linear_contact;
  ++force_evaluations_;
}

namespace {

// The particles a pass visits: all of them (contiguous), or a list of indices.
struct AllParticles {
  std::size_t n;
  std::size_t size() const { return n; }
  std::size_t operator[](std::size_t k) const { return k; }
};
struct ListedParticles {
  const std::vector<std::uint32_t>* list;
  std::size_t size() const { return list->size(); }
  std::size_t operator[](std::size_t k) const { return (*list)[k]; }
};

// v += h (F/m + g); gravity is a template parameter so that a scene without it does not
// pay for it. Per particle: on the threads (dem/parallel/parallel_for.hpp).
template <bool kGravity, class Range>
void kick_particles(ParticleArrays& p, const Range& range, double h, const Vec3& g) {
  Vec3* v = p.velocity.data();
  const Vec3* f = p.force.data();
  const double* inv_m = p.inverse_mass.data();
  parallel_for(range.size(), [&](std::size_t k) {
    const std::size_t i = range[k];
    Vec3 a = f[i] * inv_m[i];
    if constexpr (kGravity) a += g;
    v[i] += a * h;
  });
}

// The largest squared displacement of a span of particles, and whether one is not finite
// (a NaN): merges that do not depend on the order (parallel_reduce).
struct DisplacementWatch {
  double worst_d2 = 0.0;
  int non_finite = 0;
};

// The pass of kick_drift_particles (below) over the particles range[first, last), folded
// into `watch`. The arrays must not overlap (positions, velocities, forces, predicted
// velocities and reference positions are separate vectors). Written per component on
// __restrict pointers, as a function of its own (with __restrict locals inside the lambda
// GCC 12 still kept it scalar), so that the compiler vectorises it over contiguous particles
// (an assignment of a whole Vec3 stops GCC's loop vectoriser); the same operations in the same
// order as the Vec3 expressions, so the same bits. The largest d2 is kept as its bit pattern:
// for numbers >= +0 (a sum of squares) the integers order as the doubles do, and an integer
// maximum vectorises where a floating-point one may not be reordered. A NaN is caught by the
// non-finite flag whatever its bits.
template <bool kGravity, bool kPredict, class Range>
void kick_drift_span(double* __restrict x, double* __restrict v, double* __restrict f, double* __restrict predicted,
                     const double* __restrict reference, const double* __restrict inverse_mass, Range range,
                     std::size_t first, std::size_t last, double h_kick, double h_drift, Vec3 g, double half_step,
                     DisplacementWatch& watch) {
  std::int64_t worst_bits = std::bit_cast<std::int64_t>(watch.worst_d2);
  int bad = watch.non_finite;
  for (std::size_t k = first; k < last; ++k) {
    const std::size_t i = range[k];
    const std::size_t c = 3 * i;
    const double w = inverse_mass[i];
    double ax = f[c] * w, ay = f[c + 1] * w, az = f[c + 2] * w;
    if constexpr (kGravity) {
      ax += g.x;
      ay += g.y;
      az += g.z;
    }
    const double vx = v[c] + ax * h_kick, vy = v[c + 1] + ay * h_kick, vz = v[c + 2] + az * h_kick;
    v[c] = vx;
    v[c + 1] = vy;
    v[c + 2] = vz;
    if constexpr (kPredict) {
      predicted[c] = vx + ax * half_step;
      predicted[c + 1] = vy + ay * half_step;
      predicted[c + 2] = vz + az * half_step;
    }
    const double px = x[c] + vx * h_drift, py = x[c + 1] + vy * h_drift, pz = x[c + 2] + vz * h_drift;
    x[c] = px;
    x[c + 1] = py;
    x[c + 2] = pz;
    f[c] = 0.0;
    f[c + 1] = 0.0;
    f[c + 2] = 0.0;
    const double dx = px - reference[c], dy = py - reference[c + 1], dz = pz - reference[c + 2];
    const double d2 = dx * dx + dy * dy + dz * dz;
    const std::int64_t d2_bits = std::bit_cast<std::int64_t>(d2);
    worst_bits = d2_bits > worst_bits ? d2_bits : worst_bits;
    bad |= !(d2 == d2);
  }
  watch = {std::bit_cast<double>(worst_bits), bad};
}

// The fused first half of a step (with, when asked, the velocity predicted at the step's
// end from the same acceleration: VelocityPrediction): v += h_kick (F/m + g), x += h_drift v,
// F = 0. Returns true when some displacement since the last neighbour build exceeds the limit
// or is not finite. Per particle, on the threads.
template <bool kGravity, bool kPredict, class Range>
bool kick_drift_particles(ParticleArrays& p, const Range& range, double h_kick, double h_drift, const Vec3& g,
                          const Vec3* reference, double limit_squared, const VelocityPrediction& prediction) {
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "kick_drift_span reads a Vec3 array as doubles");
  double* x = &p.position.data()->x;
  double* v = &p.velocity.data()->x;
  double* f = &p.force.data()->x;
  double* predicted = kPredict ? &prediction.velocity->x : nullptr;
  const double* x0 = &reference->x;
  const double* inv_m = p.inverse_mass.data();
  auto piece = [&](std::size_t first, std::size_t last, DisplacementWatch& watch) {
    kick_drift_span<kGravity, kPredict>(x, v, f, predicted, x0, inv_m, range, first, last, h_kick, h_drift, g,
                                        prediction.half_step_s, watch);
  };
  auto merge = [](DisplacementWatch& total, const DisplacementWatch& part) {
    total.worst_d2 = part.worst_d2 > total.worst_d2 ? part.worst_d2 : total.worst_d2;
    total.non_finite |= part.non_finite;
  };
  const DisplacementWatch watch = parallel_reduce(range.size(), DisplacementWatch{}, piece, merge);
  return watch.non_finite != 0 || watch.worst_d2 > limit_squared;
}

// w += h M / I (spheres: no orientation is needed, and no gyroscopic term).
template <class Range>
void kick_rotation(ParticleArrays& p, const Range& range, double h) {
  Vec3* w = p.angular_velocity.data();
  const Vec3* torque = p.torque.data();
  const double* inv_i = p.inverse_moment_of_inertia.data();
  parallel_for(range.size(), [&](std::size_t k) {
    const std::size_t i = range[k];
    w[i] += torque[i] * (inv_i[i] * h);
  });
}

template <class Range>
void kick_range(ParticleArrays& p, const Range& range, double h, const std::optional<Vec3>& gravity) {
  if (p.rotates()) kick_rotation(p, range, h);
  if (gravity)
    kick_particles<true>(p, range, h, *gravity);
  else
    kick_particles<false>(p, range, h, {});
}

template <class Range>
bool kick_drift_range(ParticleArrays& p, const Range& range, double h_kick, double h_drift,
                      const std::optional<Vec3>& gravity, const Vec3* reference, double limit,
                      const VelocityPrediction* prediction) {
  if (p.rotates()) kick_rotation(p, range, h_kick);
  if (prediction)
    return gravity ? kick_drift_particles<true, true>(p, range, h_kick, h_drift, *gravity, reference, limit, *prediction)
                   : kick_drift_particles<false, true>(p, range, h_kick, h_drift, {}, reference, limit, *prediction);
  return gravity ? kick_drift_particles<true, false>(p, range, h_kick, h_drift, *gravity, reference, limit, {})
                 : kick_drift_particles<false, false>(p, range, h_kick, h_drift, {}, reference, limit, {});
}

}  // namespace

void System::kick(double h_s) {
  if (restricted_)
    kick_range(particles_, ListedParticles{&active_}, h_s, gravity_);
  else
    kick_range(particles_, AllParticles{particles_.size()}, h_s, gravity_);
}

bool System::kick_drift(double h_kick_s, double h_drift_s, const VelocityPrediction* prediction) {
  const Vec3* reference = neighbors_.reference_positions().data();
  const double limit = neighbors_.rebuild_displacement_squared();
  const bool rebuild_due =
      restricted_ ? kick_drift_range(particles_, ListedParticles{&active_}, h_kick_s, h_drift_s, gravity_, reference,
                                     limit, prediction)
                  : kick_drift_range(particles_, AllParticles{particles_.size()}, h_kick_s, h_drift_s, gravity_,
                                     reference, limit, prediction);
  forces_cleared_ = true;
  return rebuild_due;
}

void System::finish_drift(bool rebuild_due) {
  // A reflection moves a particle back by at most its overshoot; recheck only then.
  const bool reflected = top_wall_ && top_wall_->reflect(particles_);
  const bool due = rebuild_due || (reflected && neighbors_.needs_rebuild(particles_));
  if (!due) return;
  if (restricted_)
    rebuild_pending_ = true;  // the other particles are not up to date: rebuild in unrestrict()
  else
    refresh_neighbors();
}

void System::restrict_to(const std::vector<std::uint32_t>& active) {
  active_ = active;
  std::vector<std::uint8_t> is_active(particles_.size(), 0);
  for (const std::uint32_t i : active_) is_active[i] = 1;
  restricted_lists_.resize(pair_lists_.size());
  for (std::size_t c = 0; c < pair_terms_.size(); ++c) {
    if (pair_terms_[c]->bonding()) continue;  // tiny, and its pair states follow the full list
    pair_terms_[c]->stash_history(particles_);
    PairList& kept = restricted_lists_[c];
    kept.clear();
    for_each_listed_pair(pair_lists_[c], particles_.position.data(), neighbors_.images(), [&](const ListedPair& p) {
      if (is_active[p.i] && is_active[p.j]) kept.add(p.i, p.j, p.image);
    });
    pair_terms_[c]->attach(kept, particles_);
  }
  if (bottom_wall_) bottom_wall_->select_candidates(particles_, scene_.skin_m, &active_);
  if (top_wall_) top_wall_->select_candidates(particles_, scene_.skin_m, &active_);
  restricted_ = true;
}

void System::unrestrict() {
  if (!restricted_) return;
  restricted_ = false;
  const bool pending = rebuild_pending_;
  rebuild_pending_ = false;
  if (pending || neighbors_.needs_rebuild(particles_)) {
    refresh_neighbors();
  } else {
    for (std::size_t c = 0; c < pair_terms_.size(); ++c)
      if (!pair_terms_[c]->bonding()) {
        pair_terms_[c]->stash_history(particles_);
        pair_terms_[c]->attach(pair_lists_[c], particles_);
      }
    if (bottom_wall_) bottom_wall_->select_candidates(particles_, scene_.skin_m);
    if (top_wall_) top_wall_->select_candidates(particles_, scene_.skin_m);
  }
}

void System::save_state(StateRecord& r) const {
  if (restricted_) throw std::logic_error("System::save_state: restricted mode (a hybrid interval is under way)");
  r.set("time", time_s_, "s", "simulated time");
  r.set("id", std::vector<std::uint32_t>(particles_.id.begin(), particles_.id.end()), "1",
        "particle id of each engine index");
  r.set("position", particles_.position, "m", "particle positions, engine order");
  r.set("velocity", particles_.velocity, "m/s", "particle velocities, engine order");
  r.set("force", particles_.force, "N",
        "contact and wall forces of the last evaluation, engine order (velocity Verlet's saw the half-step velocity)");
  r.set("reference_position", neighbors_.build_positions(), "m",
        "positions at the last neighbour build, engine order");
  // Both written in every checkpoint (a checkpoint slot of the file is rewritten in place, so
  // a key left out would keep an older checkpoint's value).
  const std::optional<Vec3> shift = neighbors_.reference_shift();
  r.set("reference_shift", std::vector<Vec3>{shift.value_or(Vec3{})}, "m",
        "the bed's common displacement the neighbour lists' reference positions moved by since the build");
  r.set("reference_shifted", std::uint64_t{shift.has_value()}, "1", "1: the reference positions are shifted");
  r.set("neighbor_recentres", neighbors_.recentre_count());
  r.set("wall_work", wall_work_j_, "J");
  r.set("wall_power", wall_power_w_, "W");
  r.set("wall_power_time", wall_power_time_s_, "s");
  r.set("initial_mechanical_energy", initial_energy_j_, "J");
  r.set("linear_contacts_active", std::uint64_t{linear_contacts_active_});
  r.set("force_evaluations", force_evaluations_);
  r.set("neighbor_builds", neighbors_.build_count());
  if (particles_.rotates()) {
    r.set("angular_velocity", particles_.angular_velocity, "rad/s", "particle angular velocities, engine order");
    r.set("torque", particles_.torque, "N m", "contact and wall torques of the last evaluation, engine order");
    for (std::size_t c = 0; c < pair_terms_.size(); ++c)
      pair_terms_[c]->save_history(r, fmt::format("contact_history_{}", c), particles_);
    if (bottom_wall_) bottom_wall_->save_history(r, "wall_contact_history", particles_);
  }
  if (bonds_) {
    const auto bonds = bonds_->current_bonds();
    std::vector<std::uint32_t> i(bonds.size()), j(bonds.size());
    std::vector<double> formed_at(bonds.size()), max_overlap(bonds.size());
    for (std::size_t k = 0; k < bonds.size(); ++k) {
      i[k] = bonds[k].i;
      j[k] = bonds[k].j;
      formed_at[k] = bonds[k].bond.formed_at_s;
      max_overlap[k] = bonds[k].bond.max_overlap_m;
    }
    r.set("bond_i", std::move(i), "1", "first particle id of each current bond, i < j");
    r.set("bond_j", std::move(j), "1", "second particle id of each current bond");
    r.set("bond_formed_at", std::move(formed_at), "s", "formation time of each current bond");
    r.set("bond_max_overlap", std::move(max_overlap), "m", "largest overlap of each current bond while bonded");
    r.set("event_count", std::uint64_t{bonds_->event_count()});
  }
}

void System::load_state(const StateRecord& r, std::span<const graph::BondEvent> event_log) {
  const std::size_t n = particles_.size();
  auto fail = [](const std::string& what) { throw std::runtime_error("checkpoint does not fit the scene: " + what); };
  const auto& id = r.get<std::vector<std::uint32_t>>("id");
  const auto& position = r.get<std::vector<Vec3>>("position");
  const auto& velocity = r.get<std::vector<Vec3>>("velocity");
  const auto& force = r.get<std::vector<Vec3>>("force");
  const auto& reference = r.get<std::vector<Vec3>>("reference_position");
  if (id.size() != n || position.size() != n || velocity.size() != n || force.size() != n || reference.size() != n)
    fail(fmt::format("it holds {} particles, the scene {}", position.size(), n));
  // The engine order of the checkpoint (neighbor.reorder may have permuted it): adopted here,
  // so that the state below, in that order, continues the saved run bit for bit.
  if (!std::equal(id.begin(), id.end(), particles_.id.begin())) {
    std::vector<std::uint32_t> index_of(n, std::numeric_limits<std::uint32_t>::max());
    for (std::size_t i = 0; i < n; ++i) index_of[particles_.id[i]] = static_cast<std::uint32_t>(i);
    std::vector<std::uint32_t> old_of_new(n);
    std::vector<std::uint8_t> seen(n, 0);
    for (std::size_t k = 0; k < n; ++k) {
      if (id[k] >= n || seen[id[k]]) fail("particle order (the ids are not a permutation of the scene's)");
      seen[id[k]] = 1;
      old_of_new[k] = index_of[id[k]];
    }
    reorder_particles(ParticleOrder::from_old_of_new(old_of_new));
  }

  // The bond network: replay the event log, then the loading history of the current bonds.
  if (bonds_) {
    if (!r.has("event_count")) fail("no bond state, but the scene has cohesion");
    const std::uint64_t events = r.count("event_count");
    if (event_log.size() != events) fail(fmt::format("{} events given, {} in the checkpoint", event_log.size(), events));
    const auto members = bonds_->members();
    graph::BondNetwork network(std::vector<ParticleId>(members.begin(), members.end()), n);
    try {
      for (const graph::BondEvent& e : event_log) network.record(e);
    } catch (const std::logic_error& e) {
      fail(std::string("the event log does not replay: ") + e.what());
    }
    const auto& bi = r.get<std::vector<std::uint32_t>>("bond_i");
    const auto& bj = r.get<std::vector<std::uint32_t>>("bond_j");
    const auto& formed_at = r.get<std::vector<double>>("bond_formed_at");
    const auto& max_overlap = r.get<std::vector<double>>("bond_max_overlap");
    if (bj.size() != bi.size() || formed_at.size() != bi.size() || max_overlap.size() != bi.size() ||
        network.bond_count() != bi.size())
      fail(fmt::format("{} bonds saved, {} after replaying the event log", bi.size(), network.bond_count()));
    for (std::size_t k = 0; k < bi.size(); ++k) {
      const graph::Bond* bond = network.bond(bi[k], bj[k]);
      if (bond == nullptr || bond->formed_at_s != formed_at[k])
        fail(fmt::format("bond ({}, {}) does not match the event log", bi[k], bj[k]));
      network.note_overlap(bi[k], bj[k], max_overlap[k]);
    }
    *bonds_ = std::move(network);
  } else if (r.has("event_count")) {
    fail("bond state, but the scene has no cohesion");
  }

  // The neighbour lists as they were built from the reference positions (the build wraps x
  // and y into the box, which leaves wrapped positions unchanged), then the current state.
  restricted_ = false;
  rebuild_pending_ = false;
  active_.clear();
  particles_.position = reference;
  if (particles_.rotates()) {
    for (std::size_t c = 0; c < pair_terms_.size(); ++c)
      pair_terms_[c]->load_history(r, fmt::format("contact_history_{}", c));
    if (bottom_wall_) bottom_wall_->load_history(r, "wall_contact_history", particles_);
  }
  neighbors_.build(particles_, pair_lists_);
  if (neighbors_.reference_positions() != reference) fail("reference positions outside the box");
  // Incremental updates: their lists are a function of the reference positions too (in their
  // own canonical order, neighbor_update.hpp), rebuilt from them here.
  if (incremental_) incremental_->rebuild_all(particles_, neighbors_, pair_lists_);
  for (std::size_t c = 0; c < pair_terms_.size(); ++c) pair_terms_[c]->attach(pair_lists_[c], particles_);
  neighbors_.restore_build_count(r.count("neighbor_builds"));
  // The reference positions moved with the bed since the build (NeighborSearch::recentre);
  // files from before the re-centring (2026-12-25) hold neither: no shift.
  std::optional<Vec3> shift;
  if (r.has("reference_shifted") && r.count("reference_shifted") != 0) {
    const auto& u = r.get<std::vector<Vec3>>("reference_shift");
    if (u.size() != 1) fail("reference_shift: expected one vector");
    shift = u.front();
  }
  neighbors_.restore_reference_shift(shift, r.has("neighbor_recentres") ? r.count("neighbor_recentres") : 0);
  // The walls' candidates at the reference positions, as the run had them (refresh_neighbors).
  const std::vector<Vec3>& at = neighbors_.reference_positions();
  if (bottom_wall_) bottom_wall_->select_candidates(particles_, scene_.skin_m, nullptr, &at);
  if (top_wall_) top_wall_->select_candidates(particles_, scene_.skin_m, nullptr, &at);

  particles_.position = position;
  particles_.velocity = velocity;
  particles_.force = force;
  if (particles_.rotates()) {
    const auto& w = r.get<std::vector<Vec3>>("angular_velocity");
    const auto& torque = r.get<std::vector<Vec3>>("torque");
    if (w.size() != n || torque.size() != n) fail("angular velocities or torques of another particle count");
    particles_.angular_velocity = w;
    particles_.torque = torque;
  } else if (r.has("angular_velocity")) {
    fail("rotation state, but the scene's laws do not rotate the particles");
  }
  time_s_ = r.real("time");
  wall_work_j_ = r.real("wall_work");
  wall_power_w_ = r.real("wall_power");
  wall_power_time_s_ = r.real("wall_power_time");
  initial_energy_j_ = r.real("initial_mechanical_energy");
  linear_contacts_active_ = r.flag("linear_contacts_active");
  force_evaluations_ = r.count("force_evaluations");
  forces_cleared_ = false;
}

std::vector<BondingPairTerm*> System::fast_group() const {
  std::vector<BondingPairTerm*> terms;
  for (const auto& term : pair_terms_)
    if (term->bonding()) terms.push_back(static_cast<BondingPairTerm*>(term.get()));
  return terms;
}

void System::check_speeds() const {
  // A count over the particles on the threads (blocked_sum); only when some speed is beyond
  // the bound, the first such particle by a serial scan, so that the message names the same
  // particle on any number of threads.
  const std::size_t too_fast = blocked_sum<std::size_t>(particles_.size(), [&](std::size_t i) -> std::size_t {
    return !(norm(particles_.velocity[i]) <= speed_limit_m_per_s_);  // the scan's own test
  });
  if (too_fast == 0) return;
  for (std::size_t i = 0; i < particles_.size(); ++i) {
    const double speed = norm(particles_.velocity[i]);
    if (!(speed <= speed_limit_m_per_s_)) {
      throw NumericalError(fmt::format("energy blow-up: particle {} moves at {:.4g} m/s at t = {:.9g} s, above the "
                                       "bound {:.4g} m/s (100 times the scene's reference speed)",
                                       particles_.id[i], speed, time_s_, speed_limit_m_per_s_),
                           time_s_);
    }
  }
}

void System::report_overlap(std::uint32_t i, std::uint32_t j, double overlap, double contact_distance) const {
  throw NumericalError(fmt::format("overlap of particles {} and {} reached {:.4g} m ({:.3g} of the contact distance "
                                   "{:.4g} m; the bound is {}) at t = {:.9g} s",
                                   particles_.id[i], particles_.id[j], overlap, overlap / contact_distance,
                                   contact_distance, kOverlapLimitFraction, time_s_),
                       time_s_);
}

}  // namespace dem
