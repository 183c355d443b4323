#include "dem/integrators/dashpot_onsets.hpp"

#include <cmath>

#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/contact/pair_models.hpp"

namespace dem {

namespace {

// A particle's mass at its own radius (the laws' reduced masses are the materials' masses
// scaled to the particle's size: pair_models.cpp, the laws' rescaled()).
double mass_of(const Scene& scene, const ParticleArrays& p, std::size_t i) {
  const Material& m = scene.materials[p.material[i]];
  const double scale = p.radius[i] / m.radius_m();
  return m.mass_kg() * scale * scale * scale;
}

// The root of a gap that goes from g0 to g1 over the step, as a fraction of the step
// (linear interpolation; g0 and g1 on either side of 0).
double crossing_fraction(double g0, double g1) { return g0 / (g0 - g1); }

// The minimum image of a displacement over one step in a periodic direction of length L
// (positions are wrapped into the box at neighbour rebuilds; no particle moves L/2 in a step).
double unwrapped(double dx, double length) {
  return length > 0.0 && std::abs(dx) > 0.5 * length ? dx - length * std::round(dx / length) : dx;
}

}  // namespace

DashpotOnsets::DashpotOnsets(const System& system) {
  const Scene& scene = system.scene();
  materials_ = scene.materials.size();
  pair_law_.assign(materials_ * materials_, {});
  wall_law_.assign(materials_, {});
  for (std::uint32_t a = 0; a < materials_; ++a) {
    for (std::uint32_t b = 0; b < materials_; ++b) {
      const PairModel model = pair_model(scene, a, b);
      if (!model.linear || model.linear->damping_kg_per_s <= 0.0) continue;
      pair_law_[a * materials_ + b] = {model.linear->stiffness_n_per_m, model.linear->restitution};
      any_damped_ = true;
    }
    if (system.bottom_wall() && scene.bottom_wall) {
      const PairModel model = wall_model(scene, a);
      if (model.linear && model.linear->damping_kg_per_s > 0.0) {
        wall_law_[a] = {model.linear->stiffness_n_per_m, model.linear->restitution};
        any_damped_ = true;
        any_damped_wall_ = true;
      }
    }
  }
}

void DashpotOnsets::refresh_pick(const System& system) {
  // The pairs with a cohesive particle (the slow-fast interaction; see the header), picked
  // from the linear pair lists at each neighbour rebuild (every step in restricted mode,
  // where the lists are the hybrid's filtered copies).
  const ParticleArrays& p = system.particles();
  if (system.cohesive_particles().empty()) {  // no pair has a cohesive particle (a granular gas)
    picked_.clear();
    return;
  }
  const std::uint64_t build = system.neighbor_search().build_count();
  std::size_t listed = 0;  // with the build count, tells a list restored from a checkpoint
  for (const auto& term : system.pair_terms()) listed += term->pair_list()->neighbor.size();
  if (!system.restricted() && build == picked_at_build_ && listed == picked_from_listed_) return;
  for (const std::uint32_t i : flagged_) cohesive_[i] = 0;
  cohesive_.resize(p.size(), 0);
  flagged_ = system.cohesive_particles();
  for (const std::uint32_t i : flagged_) cohesive_[i] = 1;
  picked_.clear();
  for (const auto& term : system.pair_terms()) {
    if (term->bonding()) continue;  // the JKR pairs: sub-stepped, their events located there
    const PairList& list = *term->pair_list();
    for (std::size_t r = 0; r < list.row_count(); ++r) {
      const std::uint32_t i = list.row_particle[r];
      for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k) {
        const std::uint32_t code = list.neighbor[k];
        const std::uint32_t j = code & kNeighborIndexMask;
        if ((cohesive_[i] | cohesive_[j]) && pair_law_[p.material[i] * materials_ + p.material[j]].stiffness > 0.0)
          picked_.push_back({i, j, code >> kNeighborIndexBits});
      }
    }
  }
  picked_at_build_ = build;
  picked_from_listed_ = listed;
}

void DashpotOnsets::begin_step(const System& system) {
  if (!any_damped_) return;
  const ParticleArrays& p = system.particles();
  refresh_pick(system);
  for (const std::uint32_t i : started_) has_start_[i] = 0;
  started_.clear();
  start_position_.resize(p.size());
  has_start_.resize(p.size(), 0);
  auto record = [&](std::uint32_t i) {
    if (has_start_[i]) return;
    has_start_[i] = 1;
    started_.push_back(i);
    start_position_[i] = p.position[i];
  };
  if (any_damped_wall_) {  // every particle the step moves (restricted mode: the active ones)
    system.for_each_stepped_particle([&](std::size_t i) { record(static_cast<std::uint32_t>(i)); });
    return;
  }
  for (const std::uint32_t i : system.cohesive_particles()) record(i);
  for (const PickedPair& pair : picked_) {
    record(pair.i);
    record(pair.j);
  }
}

void DashpotOnsets::permute(const ParticleOrder& order) {
  if (cohesive_.size() == order.size()) order.permute(cohesive_);
  order.remap(flagged_);
  for (PickedPair& pair : picked_) {
    pair.i = order.new_index(pair.i);
    pair.j = order.new_index(pair.j);
  }
  if (start_position_.size() == order.size()) order.permute(start_position_);
  if (has_start_.size() == order.size()) order.permute(has_start_);
  order.remap(started_);
}

std::uint64_t DashpotOnsets::correct(const System& system, double t0, double h, const std::vector<Vec3>& end_velocity,
                                     std::vector<Vec3>& velocity) {
  if (!any_damped_) return 0;
  const Scene& scene = system.scene();
  const ParticleArrays& p = system.particles();
  const PeriodicImages& images = system.images();
  const double x_length = images.shift[PeriodicImages::code(1, 0)].x;
  const double y_length = images.shift[PeriodicImages::code(0, 1)].y;
  refresh_pick(system);  // after a rebuild in the step: from the new lists
  // A bed particle a rebuild brought into a pair: its start from its drift, before any
  // impulse below changes its velocity.
  for (const PickedPair& pair : picked_)
    for (const std::uint32_t i : {pair.i, pair.j})
      if (!has_start_[i]) {
        has_start_[i] = 1;
        started_.push_back(i);
        start_position_[i] = p.position[i] - velocity[i] * h;
      }
  auto displacement = [&](std::uint32_t i) {
    const Vec3 dx = p.position[i] - start_position_[i];
    return Vec3{unwrapped(dx.x, x_length), unwrapped(dx.y, y_length), dx.z};
  };
  std::uint64_t events = 0;
  // The missing impulse of a jump F_d at the fraction theta of the step: (1/2 - theta) h F_d
  // at a touch, (theta - 1/2) h F_d at a separation.
  auto weight = [&](double g0, double g1) {
    const double theta = crossing_fraction(g0, g1);
    return (g0 > 0.0 ? 0.5 - theta : theta - 0.5) * h;
  };
  for (const PickedPair& pair : picked_) {
    const std::uint32_t i = pair.i, j = pair.j;
    const LinearLaw& law = pair_law_[p.material[i] * materials_ + p.material[j]];
    // In contact is overlap > 0 (distance below the contact distance): an event is a change
    // of that state over the step.
    const Vec3 d = p.position[i] - (p.position[j] + images.shift[pair.image]);
    const double contact_distance = p.radius[i] + p.radius[j];
    const double reach_squared = contact_distance * contact_distance;
    const double r1_squared = norm_squared(d);
    const double r0_squared = norm_squared(d - (displacement(i) - displacement(j)));
    if ((r0_squared < reach_squared) == (r1_squared < reach_squared)) continue;
    const double r1 = std::sqrt(r1_squared);
    const double g1 = r1 - contact_distance;
    const double g0 = std::sqrt(r0_squared) - contact_distance;
    const double mi = mass_of(scene, p, i), mj = mass_of(scene, p, j);
    const double gamma = linear_damping_for_restitution(law.restitution, mi * mj / (mi + mj), law.stiffness);
    const Vec3 n = d * (1.0 / r1);
    const double vn = dot(end_velocity[i] - end_velocity[j], n);
    const Vec3 impulse = n * (-gamma * vn * weight(g0, g1));  // on i
    velocity[i] += impulse * p.inverse_mass[i];
    velocity[j] -= impulse * p.inverse_mass[j];
    ++events;
  }
  if (const BottomWall* wall = any_damped_wall_ ? system.bottom_wall() : nullptr) {
    const double z0 = wall->motion().position(t0), z1 = wall->motion().position(t0 + h);
    const double wall_speed = wall->motion().velocity(t0 + h);
    // The particles the step moved (restricted mode: the active ones; the others stood
    // still above the wall, and their entries of start_position are not filled).
    system.for_each_stepped_particle([&](std::size_t i) {
      const LinearLaw& law = wall_law_[p.material[i]];
      if (law.stiffness <= 0.0 || p.inverse_mass[i] == 0.0) return;
      const double g0 = start_position_[i].z - p.radius[i] - z0;
      const double g1 = p.position[i].z - p.radius[i] - z1;
      if ((g0 < 0.0) == (g1 < 0.0)) return;
      const double gamma = linear_damping_for_restitution(law.restitution, mass_of(scene, p, i), law.stiffness);
      const double vn = end_velocity[i].z - wall_speed;
      velocity[i].z += -gamma * vn * weight(g0, g1) * p.inverse_mass[i];
      ++events;
    });
  }
  return events;
}

}  // namespace dem
