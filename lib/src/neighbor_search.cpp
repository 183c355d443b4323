#include "dem/neighbor/neighbor_search.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace dem {

namespace {

// Wraps a coordinate into [0, length).
double wrap(double coordinate, double length) {
  double wrapped = coordinate - length * std::floor(coordinate / length);
  if (wrapped >= length) wrapped -= length;  // floor round-off at the upper edge
  if (wrapped < 0.0) wrapped = 0.0;
  return wrapped;
}

int cell_index_along(double coordinate, double origin, double cell_size, int cell_count) {
  // Clamped as a double first: a far particle's index must not overflow the int.
  const double c = std::floor((coordinate - origin) / cell_size);
  return static_cast<int>(std::clamp(c, 0.0, static_cast<double>(cell_count - 1)));
}

}  // namespace

NeighborGridShape NeighborSearch::grid_shape(double x_length_m, double y_length_m, double largest_range_m,
                                             double skin_m, double z_span_m) {
  NeighborGridShape g;
  g.cell_m = largest_range_m + skin_m;
  g.min_length_m = NeighborGridShape::kMinCellsAcross * g.cell_m;
  g.cells_x = std::floor(x_length_m / g.cell_m);
  g.cells_y = std::floor(y_length_m / g.cell_m);
  g.cells_z = std::floor(z_span_m / g.cell_m) + 1.0;
  using Problem = NeighborGridShape::Problem;
  if (x_length_m < g.min_length_m) {
    g.problem = Problem::x_too_narrow;
  } else if (y_length_m < g.min_length_m) {
    g.problem = Problem::y_too_narrow;
  } else if (g.cells_x * g.cells_y > NeighborGridShape::kMaxCells) {
    g.problem = Problem::too_many_cells_across;
  } else if (g.cells_x * g.cells_y * g.cells_z > NeighborGridShape::kMaxCells) {
    g.problem = Problem::too_many_cells;
  }
  return g;
}

NeighborSearch::NeighborSearch(NeighborSearchConfig config)
    : config_(std::move(config)), images_(config_.x_length_m, config_.y_length_m) {
  double largest_range = 0.0;
  for (double range : config_.class_range_m) {
    largest_range = std::max(largest_range, range);
    const double reach = range + config_.skin_m;
    class_reach_squared_.push_back(reach * reach);
  }
  largest_range_m_ = largest_range;
  cell_min_size_m_ = largest_range + config_.skin_m;
  half_skin_squared_ = 0.25 * config_.skin_m * config_.skin_m;
  const NeighborGridShape shape = grid_shape(config_.x_length_m, config_.y_length_m, largest_range, config_.skin_m, 0.0);
  if (!(cell_min_size_m_ > 0.0) || shape.problem == NeighborGridShape::Problem::x_too_narrow ||
      shape.problem == NeighborGridShape::Problem::y_too_narrow) {
    throw std::invalid_argument("neighbour grid: the periodic box must be at least 3 interaction ranges (" +
                                std::to_string(cell_min_size_m_) + " m each) wide in x and y");
  }
}

bool NeighborSearch::needs_rebuild(const ParticleArrays& particles) const {
  if (position_at_build_.size() != particles.size()) return true;
  const Vec3* x = particles.position.data();
  const Vec3* x0 = position_at_build_.data();
  const std::size_t n = particles.size();
  for (std::size_t i = 0; i < n; ++i) {
    // Written so that a NaN displacement also asks for a rebuild.
    if (!(norm_squared(x[i] - x0[i]) <= half_skin_squared_)) return true;
  }
  return false;
}

std::int64_t NeighborSearch::first_non_finite(const ParticleArrays& particles) {
  for (std::size_t i = 0; i < particles.size(); ++i) {
    const Vec3& x = particles.position[i];
    const Vec3& v = particles.velocity[i];
    if (!std::isfinite(x.x + x.y + x.z + v.x + v.y + v.z)) return static_cast<std::int64_t>(i);
  }
  return -1;
}

void NeighborSearch::build(ParticleArrays& particles, std::vector<PairList>& lists) {
  const std::size_t n = particles.size();
  if (n > kMaxParticles) throw std::length_error("neighbour search: too many particles");
  const double lx = config_.x_length_m;
  const double ly = config_.y_length_m;

  // Wrap x, y and find the z slab the particles occupy.
  double z_min = 0.0, z_max = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    Vec3& x = particles.position[i];
    x.x = wrap(x.x, lx);
    x.y = wrap(x.y, ly);
    if (i == 0 || x.z < z_min) z_min = x.z;
    if (i == 0 || x.z > z_max) z_max = x.z;
  }
  const NeighborGridShape shape = grid_shape(lx, ly, largest_range_m_, config_.skin_m, z_max - z_min);
  const int ncx = static_cast<int>(shape.cells_x);
  const int ncy = static_cast<int>(shape.cells_y);
  // Cells in z cover the particles' slab; above a cap (8 cells per particle, in the whole
  // grid) the last layer absorbs the rest: still correct (pairs are tested by distance), only
  // slower, and a particle far above the bed cannot make the grid huge.
  const double cells_needed = (z_max - z_min) / cell_min_size_m_ + 1.0;
  const double cap = std::max(1.0, (8.0 * static_cast<double>(n) + 1024.0) / (static_cast<double>(ncx) * ncy));
  const int ncz = static_cast<int>(std::min(cells_needed, cap));
  const double cx_size = lx / ncx;
  const double cy_size = ly / ncy;
  const double cz_size = cell_min_size_m_;
  const std::size_t cells = static_cast<std::size_t>(ncx) * ncy * ncz;

  // Counting sort of the particles by cell.
  particle_cell_.resize(n);
  cell_start_.assign(cells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = particles.position[i];
    const int cx = cell_index_along(x.x, 0.0, cx_size, ncx);
    const int cy = cell_index_along(x.y, 0.0, cy_size, ncy);
    const int cz = cell_index_along(x.z, z_min, cz_size, ncz);
    const auto c = static_cast<std::uint32_t>(cx + ncx * (cy + ncy * cz));
    particle_cell_[i] = c;
    ++cell_start_[c + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_particle_.resize(n);
  {
    std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) cell_particle_[fill[particle_cell_[i]]++] = static_cast<std::uint32_t>(i);
  }

  for (PairList& list : lists) list.clear();
  lists.resize(config_.class_range_m.size());

  const std::uint32_t materials = config_.material_count;
  const Vec3* x = particles.position.data();
  const std::uint32_t* material = particles.material.data();
  auto consider = [&](std::uint32_t i, std::uint32_t j, unsigned image) {
    const int pair_class = config_.class_of_materials[material[i] * materials + material[j]];
    if (pair_class < 0) return;
    const Vec3 d = x[i] - (x[j] + images_.shift[image]);
    if (norm_squared(d) < class_reach_squared_[static_cast<std::size_t>(pair_class)])
      lists[static_cast<std::size_t>(pair_class)].add(i, j, image);
  };

  // Half stencil: the 13 cells "after" a cell (dz = +1: 9 cells; dz = 0, dy = +1: 3 cells;
  // dz = dy = 0, dx = +1: 1 cell), plus the pairs inside the cell itself.
  static constexpr int kStencil[13][3] = {{-1, -1, 1}, {0, -1, 1}, {1, -1, 1}, {-1, 0, 1}, {0, 0, 1},
                                          {1, 0, 1},   {-1, 1, 1}, {0, 1, 1},  {1, 1, 1},  {-1, 1, 0},
                                          {0, 1, 0},   {1, 1, 0},  {1, 0, 0}};
  for (int cz = 0; cz < ncz; ++cz) {
    for (int cy = 0; cy < ncy; ++cy) {
      for (int cx = 0; cx < ncx; ++cx) {
        const std::size_t c = static_cast<std::size_t>(cx + ncx * (cy + ncy * cz));
        const std::uint32_t begin = cell_start_[c], end = cell_start_[c + 1];
        for (std::uint32_t a = begin; a < end; ++a) {
          const std::uint32_t i = cell_particle_[a];
          for (std::uint32_t b = a + 1; b < end; ++b) consider(i, cell_particle_[b], PeriodicImages::code(0, 0));
          for (const auto& offset : kStencil) {
            const int nz = cz + offset[2];
            if (nz >= ncz) continue;
            int nx = cx + offset[0], ny = cy + offset[1];
            int sx = 0, sy = 0;
            if (nx < 0) { nx += ncx; sx = -1; } else if (nx >= ncx) { nx -= ncx; sx = 1; }
            if (ny < 0) { ny += ncy; sy = -1; } else if (ny >= ncy) { ny -= ncy; sy = 1; }
            const std::size_t nc = static_cast<std::size_t>(nx + ncx * (ny + ncy * nz));
            const unsigned image = PeriodicImages::code(sx, sy);
            for (std::uint32_t b = cell_start_[nc]; b < cell_start_[nc + 1]; ++b) consider(i, cell_particle_[b], image);
          }
        }
      }
    }
  }
  position_at_build_.assign(particles.position.begin(), particles.position.end());
  ++build_count_;
}

}  // namespace dem
