#include "dem/neighbor/neighbor_update.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "dem/periodic_box.hpp"

namespace dem {

namespace {

int cell_along(double coordinate, double cell_size, int cells) {
  const double c = std::floor(coordinate / cell_size);
  return static_cast<int>(std::clamp(c, 0.0, static_cast<double>(cells - 1)));
}

bool before(std::uint32_t a1, std::uint32_t b1, std::uint32_t a2, std::uint32_t b2) {
  return a1 != a2 ? a1 < a2 : b1 < b2;
}

}  // namespace

NeighborUpdate::NeighborUpdate(const NeighborSearchConfig& config)
    : config_(config), images_(config.x_length_m, config.y_length_m) {
  double largest_range = 0.0;
  for (const double range : config_.class_range_m) {
    largest_range = std::max(largest_range, range);
    class_reach_squared_.push_back((range + config_.skin_m) * (range + config_.skin_m));
  }
  cell_z_ = largest_range + config_.skin_m;
  nx_ = static_cast<int>(std::floor(config_.x_length_m / cell_z_));
  ny_ = static_cast<int>(std::floor(config_.y_length_m / cell_z_));
  if (!(cell_z_ > 0.0) || nx_ < 3 || ny_ < 3)
    throw std::invalid_argument("neighbour update: the periodic box must be at least 3 interaction ranges wide");
  cell_x_ = config_.x_length_m / nx_;
  cell_y_ = config_.y_length_m / ny_;
  new_pairs_.resize(config_.class_range_m.size());
}

void NeighborUpdate::cell_of(const Vec3& r, int* cx, int* cy, int* cz) const {
  *cx = cell_along(r.x, cell_x_, nx_);
  *cy = cell_along(r.y, cell_y_, ny_);
  *cz = cell_along(r.z - z_origin_, cell_z_, max_layers_);
}

void NeighborUpdate::insert(std::uint32_t i, const Vec3& r) {
  int cx, cy, cz;
  cell_of(r, &cx, &cy, &cz);
  if (cz >= layers_) {
    layers_ = cz + 1;
    head_.resize(static_cast<std::size_t>(layers_) * static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_), -1);
  }
  const std::uint32_t c = static_cast<std::uint32_t>((cz * ny_ + cy) * nx_ + cx);
  const std::int32_t first = head_[c];
  next_[i] = first;
  prev_[i] = -1;
  if (first >= 0) prev_[static_cast<std::uint32_t>(first)] = static_cast<std::int32_t>(i);
  head_[c] = static_cast<std::int32_t>(i);
  cell_index_[i] = c;
}

void NeighborUpdate::remove(std::uint32_t i) {
  const std::int32_t before_i = prev_[i], after_i = next_[i];
  if (before_i >= 0)
    next_[static_cast<std::uint32_t>(before_i)] = after_i;
  else
    head_[cell_index_[i]] = after_i;
  if (after_i >= 0) prev_[static_cast<std::uint32_t>(after_i)] = before_i;
}

void NeighborUpdate::pairs_of(std::uint32_t i, const ParticleArrays& particles, const std::vector<Vec3>& reference) {
  const std::uint32_t materials = config_.material_count;
  const Vec3& ri = reference[i];
  int cx, cy, cz;
  cell_of(ri, &cx, &cy, &cz);
  for (int dz = -1; dz <= 1; ++dz) {
    if (cz + dz < 0 || cz + dz >= layers_) continue;
    for (int dy = -1; dy <= 1; ++dy) {
      int ny = cy + dy, sy = 0;
      if (ny < 0) { ny += ny_; sy = -1; } else if (ny >= ny_) { ny -= ny_; sy = 1; }
      for (int dx = -1; dx <= 1; ++dx) {
        int nx = cx + dx, sx = 0;
        if (nx < 0) { nx += nx_; sx = -1; } else if (nx >= nx_) { nx -= nx_; sx = 1; }
        for (std::int32_t member = head_[static_cast<std::size_t>(((cz + dz) * ny_ + ny) * nx_ + nx)]; member >= 0;
             member = next_[static_cast<std::uint32_t>(member)]) {
          const auto j = static_cast<std::uint32_t>(member);
          if (j == i || (rebinned_now_[j] && j < i)) continue;
          const int pair_class = config_.class_of_materials[particles.material[i] * materials + particles.material[j]];
          if (pair_class < 0) continue;
          // j's image as seen from i is the cell's shift; the pair is written from the lower index.
          const bool i_first = i < j;
          const std::uint32_t a = i_first ? i : j, b = i_first ? j : i;
          const unsigned image = i_first ? PeriodicImages::code(sx, sy) : PeriodicImages::code(-sx, -sy);
          const Vec3 d = reference[a] - (reference[b] + images_.shift[image]);
          if (norm_squared(d) < class_reach_squared_[static_cast<std::size_t>(pair_class)])
            new_pairs_[static_cast<std::size_t>(pair_class)].push_back({a, b, image});
        }
      }
    }
  }
}

void NeighborUpdate::merge_into(std::vector<PairList>& lists) {
  lists.resize(new_pairs_.size());
  for (std::size_t k = 0; k < new_pairs_.size(); ++k) {
    std::vector<Pair>& fresh = new_pairs_[k];
    std::sort(fresh.begin(), fresh.end(), [](const Pair& x, const Pair& y) { return before(x.a, x.b, y.a, y.b); });
    PairList& list = lists[k];
    kept_.clear();
    for (std::size_t r = 0; r < list.row_count(); ++r) {
      const std::uint32_t a = list.row_particle[r];
      if (rebinned_now_[a]) continue;
      for (std::uint32_t q = list.row_begin[r]; q < list.row_begin[r + 1]; ++q) {
        const std::uint32_t code = list.neighbor[q];
        const std::uint32_t b = code & kNeighborIndexMask;
        if (!rebinned_now_[b]) kept_.push_back({a, b, code >> kNeighborIndexBits});
      }
    }
    list.clear();
    std::size_t u = 0, v = 0;
    while (u < kept_.size() || v < fresh.size()) {
      const bool take_kept =
          v == fresh.size() || (u < kept_.size() && before(kept_[u].a, kept_[u].b, fresh[v].a, fresh[v].b));
      const Pair& pair = take_kept ? kept_[u++] : fresh[v++];
      list.add(pair.a, pair.b, pair.image);
    }
    fresh.clear();
  }
}

void NeighborUpdate::rebuild_all(ParticleArrays& particles, NeighborSearch& search, std::vector<PairList>& lists) {
  const std::size_t n = particles.size();
  if (n > kMaxParticles) throw std::length_error("neighbour update: too many particles");
  rebinned_now_.assign(n, 1);
  double z_min = n == 0 ? 0.0 : particles.position[0].z;
  for (Vec3& x : particles.position) {
    x.x = wrapped_into_box(x.x, config_.x_length_m);
    x.y = wrapped_into_box(x.y, config_.y_length_m);
    z_min = std::min(z_min, x.z);
  }
  // The grid starts a layer below the lowest particle and grows upwards to at most about 8
  // cells per particle (the full build's cap; the top layer takes the rest).
  z_origin_ = z_min - cell_z_;
  max_layers_ = static_cast<int>(std::max(2.0, (8.0 * static_cast<double>(n) + 1024.0) / (static_cast<double>(nx_) * ny_)));
  layers_ = 0;
  head_.clear();
  next_.assign(n, -1);
  prev_.assign(n, -1);
  cell_index_.assign(n, 0);
  search.set_reference_positions(particles.position);
  for (std::size_t i = 0; i < n; ++i) insert(static_cast<std::uint32_t>(i), particles.position[i]);
  for (PairList& list : lists) list.clear();
  for (std::size_t i = 0; i < n; ++i) pairs_of(static_cast<std::uint32_t>(i), particles, search.reference_positions());
  merge_into(lists);
  rebinned_ += n;
  search.count_build();
}

void NeighborUpdate::update(ParticleArrays& particles, NeighborSearch& search, std::vector<PairList>& lists) {
  const std::size_t n = particles.size();
  if (search.reference_positions().size() != n || next_.size() != n) {
    rebuild_all(particles, search, lists);
    return;
  }
  rebinned_now_.assign(n, 0);
  movers_.clear();
  const std::vector<Vec3>& reference = search.reference_positions();
  // Re-binned: the particles that would reach skin/2 from their reference positions before
  // the next update anyway, at their present speed, the next update being due when the
  // fastest has moved skin/2 (an estimate, for the cost only: validity needs nothing of it).
  double fastest_squared = 0.0;
  for (std::size_t i = 0; i < n; ++i) fastest_squared = std::max(fastest_squared, norm_squared(particles.velocity[i]));
  const double half_skin = 0.5 * config_.skin_m;
  const double next_update = fastest_squared > 0.0 ? half_skin / std::sqrt(fastest_squared) : 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double reach = norm(particles.position[i] - reference[i]) + norm(particles.velocity[i]) * next_update;
    if (!(reach < half_skin)) {  // written so that a NaN re-bins too
      movers_.push_back(static_cast<std::uint32_t>(i));
      rebinned_now_[i] = 1;
    }
  }
  for (const std::uint32_t i : movers_) {
    Vec3& x = particles.position[i];
    x.x = wrapped_into_box(x.x, config_.x_length_m);
    x.y = wrapped_into_box(x.y, config_.y_length_m);
    search.set_reference_position(i, x);
    remove(i);
    insert(i, x);
  }
  for (const std::uint32_t i : movers_) pairs_of(i, particles, reference);
  merge_into(lists);
  rebinned_ += movers_.size();
  search.count_build();
}

}  // namespace dem
