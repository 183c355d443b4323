#include "dem/neighbor/neighbor_search.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "dem/parallel/parallel_for.hpp"
#include "dem/periodic_box.hpp"
#include "dem/parallel/threads.hpp"

namespace dem {

namespace {

int cell_index_along(double coordinate, double origin, double cell_size, int cell_count) {
  // Clamped as a double first: a far particle's index must not overflow the int.
  const double c = std::floor((coordinate - origin) / cell_size);
  return static_cast<int>(std::clamp(c, 0.0, static_cast<double>(cell_count - 1)));
}

// Block b of `blocks` equal contiguous blocks of [0, n).
std::size_t block_begin(std::size_t n, int b, int blocks) {
  return n * static_cast<std::size_t>(b) / static_cast<std::size_t>(blocks);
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
  const Vec3* x0 = reference_positions().data();
  const std::size_t n = particles.size();
  const double limit = half_skin_squared_;
  // An or: the same for any split of the particles (parallel_reduce). A piece stops at its
  // first due particle, and is skipped once its thread has found one.
  auto piece = [&](std::size_t first, std::size_t last, bool& due) {
    if (due) return;
    for (std::size_t i = first; i < last; ++i) {
      // Written so that a NaN displacement also asks for a rebuild.
      if (!(norm_squared(x[i] - x0[i]) <= limit)) {
        due = true;
        return;
      }
    }
  };
  return parallel_reduce(n, false, piece, [](bool& total, bool part) { total = total || part; });
}

std::int64_t NeighborSearch::first_non_finite(const ParticleArrays& particles) {
  const std::size_t n = particles.size();
  const Vec3* position = particles.position.data();
  const Vec3* velocity = particles.velocity.data();
  auto first_in = [&](std::size_t begin, std::size_t end) -> std::int64_t {
    for (std::size_t i = begin; i < end; ++i) {
      const Vec3& x = position[i];
      const Vec3& v = velocity[i];
      if (!std::isfinite(x.x + x.y + x.z + v.x + v.y + v.z)) return static_cast<std::int64_t>(i);
    }
    return -1;
  };
  // The smallest index of the pieces' first ones: the same for any split (parallel_reduce).
  constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::max();
  auto piece = [&](std::size_t first, std::size_t last, std::int64_t& found) {
    if (static_cast<std::int64_t>(first) > found) return;  // nothing smaller in this piece
    const std::int64_t here = first_in(first, last);
    if (here >= 0) found = std::min(found, here);
  };
  const std::int64_t first =
      parallel_reduce(n, kNone, piece, [](std::int64_t& total, std::int64_t part) { total = std::min(total, part); });
  return first == kNone ? -1 : first;
}

void NeighborSearch::bin_serial(const ParticleArrays& particles, const Grid& grid) {
  const std::size_t n = particles.size();
  const std::size_t cells = grid.cells();
  particle_cell_.resize(n);
  cell_start_.assign(cells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = particles.position[i];
    const int cx = cell_index_along(x.x, 0.0, grid.x_size, grid.nx);
    const int cy = cell_index_along(x.y, 0.0, grid.y_size, grid.ny);
    const int cz = cell_index_along(x.z, grid.z_min, grid.z_size, grid.nz);
    const auto c = static_cast<std::uint32_t>(cx + grid.nx * (cy + grid.ny * cz));
    particle_cell_[i] = c;
    ++cell_start_[c + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_particle_.resize(n);
  std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < n; ++i) cell_particle_[fill[particle_cell_[i]]++] = static_cast<std::uint32_t>(i);
}

// The same stable counting sort as bin_serial, over `blocks` blocks of particles: block b
// counts its particles per cell; the fill position of (block b, cell c) is the start of c plus
// the counts of c in blocks before b; each block then scatters its particles in index order.
// Within a cell the particles stay in index order, as in bin_serial.
void NeighborSearch::bin_parallel(const ParticleArrays& particles, const Grid& grid, int blocks) {
  const std::size_t n = particles.size();
  const std::size_t cells = grid.cells();
  particle_cell_.resize(n);
  cell_start_.resize(cells + 1);
  cell_particle_.resize(n);
  block_cell_count_.resize(cells * static_cast<std::size_t>(blocks));
  range_particle_count_.resize(static_cast<std::size_t>(blocks) + 1);
  const Vec3* position = particles.position.data();
  std::uint32_t* cell_of = particle_cell_.data();
  std::uint32_t* count = block_cell_count_.data();
  std::uint32_t* start = cell_start_.data();
  std::uint32_t* range_count = range_particle_count_.data();
  std::uint32_t* sorted = cell_particle_.data();
  DEM_OMP(omp parallel num_threads(blocks))
  {
    DEM_OMP(omp for schedule(static))
    for (int b = 0; b < blocks; ++b) {
      std::uint32_t* block_count = count + cells * static_cast<std::size_t>(b);
      std::fill(block_count, block_count + cells, 0u);
      const std::size_t end = block_begin(n, b + 1, blocks);
      for (std::size_t i = block_begin(n, b, blocks); i < end; ++i) {
        const Vec3& x = position[i];
        const int cx = cell_index_along(x.x, 0.0, grid.x_size, grid.nx);
        const int cy = cell_index_along(x.y, 0.0, grid.y_size, grid.ny);
        const int cz = cell_index_along(x.z, grid.z_min, grid.z_size, grid.nz);
        const auto c = static_cast<std::uint32_t>(cx + grid.nx * (cy + grid.ny * cz));
        cell_of[i] = c;
        ++block_count[c];
      }
    }
    // Particles per range of cells (ranges r = blocks of the cells).
    DEM_OMP(omp for schedule(static))
    for (int r = 0; r < blocks; ++r) {
      std::uint32_t sum = 0;
      const std::size_t end = block_begin(cells, r + 1, blocks);
      for (std::size_t c = block_begin(cells, r, blocks); c < end; ++c)
        for (int b = 0; b < blocks; ++b) sum += count[cells * static_cast<std::size_t>(b) + c];
      range_count[r + 1] = sum;
    }
    DEM_OMP(omp single)
    {
      range_count[0] = 0;
      for (int r = 0; r < blocks; ++r) range_count[r + 1] += range_count[r];
      start[cells] = static_cast<std::uint32_t>(n);
    }
    // Cell starts, and each block's counts turned into its fill positions.
    DEM_OMP(omp for schedule(static))
    for (int r = 0; r < blocks; ++r) {
      std::uint32_t running = range_count[r];
      const std::size_t end = block_begin(cells, r + 1, blocks);
      for (std::size_t c = block_begin(cells, r, blocks); c < end; ++c) {
        start[c] = running;
        for (int b = 0; b < blocks; ++b) {
          std::uint32_t& slot = count[cells * static_cast<std::size_t>(b) + c];
          const std::uint32_t in_block = slot;
          slot = running;
          running += in_block;
        }
      }
    }
    DEM_OMP(omp for schedule(static))
    for (int b = 0; b < blocks; ++b) {
      std::uint32_t* fill = count + cells * static_cast<std::size_t>(b);
      const std::size_t end = block_begin(n, b + 1, blocks);
      for (std::size_t i = block_begin(n, b, blocks); i < end; ++i) sorted[fill[cell_of[i]]++] = static_cast<std::uint32_t>(i);
    }
  }
}

void NeighborSearch::generate_pairs(const ParticleArrays& particles, const Grid& grid, std::size_t cell_begin,
                                    std::size_t cell_end, std::vector<PairList>& lists) const {
  const std::uint32_t materials = config_.material_count;
  const Vec3* x = particles.position.data();
  const std::uint32_t* material = particles.material.data();
  const int* class_of = config_.class_of_materials.data();
  const double* reach_squared = class_reach_squared_.data();
  const std::uint32_t* start = cell_start_.data();
  const std::uint32_t* member = cell_particle_.data();
  auto consider = [&](std::uint32_t i, std::uint32_t j, unsigned image) {
    const int pair_class = class_of[material[i] * materials + material[j]];
    if (pair_class < 0) return;
    const Vec3 d = x[i] - (x[j] + images_.shift[image]);
    if (norm_squared(d) < reach_squared[static_cast<std::size_t>(pair_class)])
      lists[static_cast<std::size_t>(pair_class)].add(i, j, image);
  };

  // Half stencil: the 13 cells "after" a cell (dz = +1: 9 cells; dz = 0, dy = +1: 3 cells;
  // dz = dy = 0, dx = +1: 1 cell), plus the pairs inside the cell itself.
  static constexpr int kStencil[13][3] = {{-1, -1, 1}, {0, -1, 1}, {1, -1, 1}, {-1, 0, 1}, {0, 0, 1},
                                          {1, 0, 1},   {-1, 1, 1}, {0, 1, 1},  {1, 1, 1},  {-1, 1, 0},
                                          {0, 1, 0},   {1, 1, 0},  {1, 0, 0}};
  const std::size_t layer = static_cast<std::size_t>(grid.nx) * static_cast<std::size_t>(grid.ny);
  int cz = static_cast<int>(cell_begin / layer);
  int cy = static_cast<int>((cell_begin % layer) / static_cast<std::size_t>(grid.nx));
  int cx = static_cast<int>(cell_begin % static_cast<std::size_t>(grid.nx));
  // The stencil's cells of the current cell: particle ranges and images, in stencil order.
  std::uint32_t neighbor_begin[13], neighbor_end[13];
  unsigned neighbor_image[13];
  for (std::size_t c = cell_begin; c < cell_end; ++c) {
    const std::uint32_t begin = start[c], end = start[c + 1];
    if (begin != end) {
      int stencil_cells = 0;
      for (const auto& offset : kStencil) {
        const int nz = cz + offset[2];
        if (nz >= grid.nz) continue;
        int nx = cx + offset[0], ny = cy + offset[1];
        int sx = 0, sy = 0;
        if (nx < 0) { nx += grid.nx; sx = -1; } else if (nx >= grid.nx) { nx -= grid.nx; sx = 1; }
        if (ny < 0) { ny += grid.ny; sy = -1; } else if (ny >= grid.ny) { ny -= grid.ny; sy = 1; }
        const std::size_t nc = static_cast<std::size_t>(nx) + static_cast<std::size_t>(grid.nx) *
                                                                  (static_cast<std::size_t>(ny) + static_cast<std::size_t>(grid.ny) * static_cast<std::size_t>(nz));
        if (start[nc] == start[nc + 1]) continue;  // empty: adds no pair
        neighbor_begin[stencil_cells] = start[nc];
        neighbor_end[stencil_cells] = start[nc + 1];
        neighbor_image[stencil_cells] = PeriodicImages::code(sx, sy);
        ++stencil_cells;
      }
      for (std::uint32_t a = begin; a < end; ++a) {
        const std::uint32_t i = member[a];
        for (std::uint32_t b = a + 1; b < end; ++b) consider(i, member[b], PeriodicImages::code(0, 0));
        for (int s = 0; s < stencil_cells; ++s)
          for (std::uint32_t b = neighbor_begin[s]; b < neighbor_end[s]; ++b) consider(i, member[b], neighbor_image[s]);
      }
    }
    if (++cx == grid.nx) {
      cx = 0;
      if (++cy == grid.ny) {
        cy = 0;
        ++cz;
      }
    }
  }
}

void NeighborSearch::join_ranges(std::vector<PairList>& lists, int ranges) {
  const std::size_t classes = lists.size();
  // Offsets of each range's rows and pairs in the joined lists, [range * classes + class].
  std::vector<std::uint32_t> row_offset(static_cast<std::size_t>(ranges) * classes);
  std::vector<std::uint32_t> pair_offset(static_cast<std::size_t>(ranges) * classes);
  for (std::size_t k = 0; k < classes; ++k) {
    std::size_t rows = lists[k].row_count(), pairs = lists[k].pair_count();
    for (int r = 1; r < ranges; ++r) {
      const PairList& part = range_lists_[static_cast<std::size_t>(r)][k];
      row_offset[static_cast<std::size_t>(r) * classes + k] = static_cast<std::uint32_t>(rows);
      pair_offset[static_cast<std::size_t>(r) * classes + k] = static_cast<std::uint32_t>(pairs);
      rows += part.row_count();
      pairs += part.pair_count();
    }
    if (pairs > std::numeric_limits<std::uint32_t>::max()) throw std::length_error("neighbour search: too many pairs");
    lists[k].row_particle.resize(rows);
    lists[k].row_begin.resize(rows + 1);
    lists[k].neighbor.resize(pairs);
  }
  DEM_OMP(omp parallel for num_threads(ranges - 1) schedule(static))
  for (int r = 1; r < ranges; ++r) {
    for (std::size_t k = 0; k < classes; ++k) {
      const PairList& part = range_lists_[static_cast<std::size_t>(r)][k];
      PairList& whole = lists[k];
      const std::uint32_t rows = row_offset[static_cast<std::size_t>(r) * classes + k];
      const std::uint32_t pairs = pair_offset[static_cast<std::size_t>(r) * classes + k];
      std::copy(part.row_particle.begin(), part.row_particle.end(), whole.row_particle.begin() + rows);
      std::copy(part.neighbor.begin(), part.neighbor.end(), whole.neighbor.begin() + pairs);
      for (std::size_t q = 1; q < part.row_begin.size(); ++q) whole.row_begin[rows + q] = part.row_begin[q] + pairs;
    }
  }
}

NeighborSearch::Grid NeighborSearch::wrap_and_grid(ParticleArrays& particles, int threads) const {
  const std::size_t n = particles.size();
  if (n > kMaxParticles) throw std::length_error("neighbour search: too many particles");
  const double lx = config_.x_length_m;
  const double ly = config_.y_length_m;

  // Wrap x, y and find the z slab the particles occupy: per block, the block's extremes with
  // a serial pass's comparisons (block 0 starts from its first particle, the others from
  // +-inf), combined in block order, which is the serial pass's result for any input.
  std::vector<double> block_z_min(static_cast<std::size_t>(threads)), block_z_max(static_cast<std::size_t>(threads));
  Vec3* position = particles.position.data();
  DEM_OMP(omp parallel for num_threads(threads) schedule(static) if (threads > 1))
  for (int b = 0; b < threads; ++b) {
    const std::size_t begin = block_begin(n, b, threads), end = block_begin(n, b + 1, threads);
    double z_min = std::numeric_limits<double>::infinity(), z_max = -std::numeric_limits<double>::infinity();
    for (std::size_t i = begin; i < end; ++i) {
      Vec3& x = position[i];
      x.x = wrapped_into_box(x.x, lx);
      x.y = wrapped_into_box(x.y, ly);
      if ((b == 0 && i == 0) || x.z < z_min) z_min = x.z;
      if ((b == 0 && i == 0) || x.z > z_max) z_max = x.z;
    }
    block_z_min[static_cast<std::size_t>(b)] = z_min;
    block_z_max[static_cast<std::size_t>(b)] = z_max;
  }
  double z_min = n == 0 ? 0.0 : block_z_min[0], z_max = n == 0 ? 0.0 : block_z_max[0];
  for (std::size_t b = 1; b < block_z_min.size(); ++b) {
    if (block_z_min[b] < z_min) z_min = block_z_min[b];
    if (block_z_max[b] > z_max) z_max = block_z_max[b];
  }
  const NeighborGridShape shape = grid_shape(lx, ly, largest_range_m_, config_.skin_m, z_max - z_min);
  Grid grid;
  grid.nx = static_cast<int>(shape.cells_x);
  grid.ny = static_cast<int>(shape.cells_y);
  // Cells in z cover the particles' slab; above a cap (8 cells per particle, in the whole
  // grid) the last layer absorbs the rest: still correct (pairs are tested by distance), only
  // slower, and a particle far above the bed cannot make the grid huge.
  const double cells_needed = (z_max - z_min) / cell_min_size_m_ + 1.0;
  const double cap =
      std::max(1.0, (8.0 * static_cast<double>(n) + 1024.0) / (static_cast<double>(grid.nx) * grid.ny));
  grid.nz = static_cast<int>(std::min(cells_needed, cap));
  grid.x_size = lx / grid.nx;
  grid.y_size = ly / grid.ny;
  grid.z_size = cell_min_size_m_;
  grid.z_min = z_min;
  return grid;
}

const std::vector<std::uint32_t>& NeighborSearch::cell_order(ParticleArrays& particles) {
  const int threads = dem::threads_for(particles.size());  // (dem/parallel/parallel_for.hpp)
  const Grid grid = wrap_and_grid(particles, threads);
  if (threads == 1)
    bin_serial(particles, grid);
  else
    bin_parallel(particles, grid, threads);
  return cell_particle_;
}

void NeighborSearch::build(ParticleArrays& particles, std::vector<PairList>& lists) {
  const std::size_t n = particles.size();
  const int threads = dem::threads_for(n);
  const Grid grid = wrap_and_grid(particles, threads);
  const std::size_t cells = grid.cells();

  if (threads == 1)
    bin_serial(particles, grid);
  else
    bin_parallel(particles, grid, threads);

  for (PairList& list : lists) list.clear();
  lists.resize(config_.class_range_m.size());

  if (threads == 1) {
    generate_pairs(particles, grid, 0, cells, lists);
    position_at_build_.assign(particles.position.begin(), particles.position.end());
  } else {
    // Ranges of whole cells with about equal numbers of particles; range 0 writes into
    // `lists`, the others into their own lists, appended in range order.
    const std::size_t classes = lists.size();
    range_lists_.resize(static_cast<std::size_t>(threads));
    for (std::size_t r = 1; r < range_lists_.size(); ++r) {
      range_lists_[r].resize(classes);
      for (PairList& list : range_lists_[r]) list.clear();
    }
    std::vector<std::size_t> range_cell(static_cast<std::size_t>(threads) + 1);
    range_cell[0] = 0;
    range_cell[static_cast<std::size_t>(threads)] = cells;
    for (int r = 1; r < threads; ++r) {
      const auto target = static_cast<std::uint32_t>(block_begin(n, r, threads));
      range_cell[static_cast<std::size_t>(r)] = std::max(
          range_cell[static_cast<std::size_t>(r) - 1],
          static_cast<std::size_t>(std::lower_bound(cell_start_.begin(), cell_start_.end() - 1, target) - cell_start_.begin()));
    }
    position_at_build_.resize(n);
    const Vec3* from = particles.position.data();
    Vec3* to = position_at_build_.data();
    DEM_OMP(omp parallel for num_threads(threads) schedule(static))
    for (int r = 0; r < threads; ++r) {
      std::vector<PairList>& out = r == 0 ? lists : range_lists_[static_cast<std::size_t>(r)];
      generate_pairs(particles, grid, range_cell[static_cast<std::size_t>(r)], range_cell[static_cast<std::size_t>(r) + 1],
                     out);
      std::copy(from + block_begin(n, r, threads), from + block_begin(n, r + 1, threads), to + block_begin(n, r, threads));
    }
    join_ranges(lists, threads);
  }
  clear_shift();
  ++build_count_;
}

void NeighborSearch::shift_references(const Vec3& shift) {
  const std::size_t n = position_at_build_.size();
  reference_.resize(n);
  const Vec3* from = position_at_build_.data();
  Vec3* to = reference_.data();
  parallel_for(n, [&](std::size_t i) { to[i] = from[i] + shift; });
  reference_shift_ = shift;
  shifted_ = true;
}

bool NeighborSearch::recentre(const ParticleArrays& particles) {
  const std::size_t n = particles.size();
  if (position_at_build_.size() != n || n == 0) return false;
  const Vec3* x = particles.position.data();
  const Vec3* build = position_at_build_.data();
  // The box of the displacements from the build positions (order-free extremes; a NaN fails
  // the test below).
  struct Box {
    Vec3 low{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
             std::numeric_limits<double>::infinity()};
    Vec3 high = -low;
  };
  const auto widen = [](Box& b, const Vec3& d) {
    b.low = {std::min(b.low.x, d.x), std::min(b.low.y, d.y), std::min(b.low.z, d.z)};
    b.high = {std::max(b.high.x, d.x), std::max(b.high.y, d.y), std::max(b.high.z, d.z)};
  };
  const Box box = parallel_reduce(
      n, Box{},
      [&](std::size_t first, std::size_t last, Box& b) {
        for (std::size_t i = first; i < last; ++i) widen(b, x[i] - build[i]);
      },
      [](Box& total, const Box& part) {
        total.low = {std::min(total.low.x, part.low.x), std::min(total.low.y, part.low.y), std::min(total.low.z, part.low.z)};
        total.high = {std::max(total.high.x, part.high.x), std::max(total.high.y, part.high.y),
                      std::max(total.high.z, part.high.z)};
      });
  const Vec3 shift = 0.5 * (box.low + box.high);
  // A bed that drifts sideways is built anew once it has drifted half a period: the build
  // wraps the positions into the box, so they stay near it as without re-centring.
  if (!(std::abs(shift.x) <= 0.5 * config_.x_length_m && std::abs(shift.y) <= 0.5 * config_.y_length_m)) return false;
  // Every particle within the allowed distance of its new reference, computed as it would be
  // stored (an and: order-free; a NaN fails).
  const double allowed = kRecentreFraction * kRecentreFraction * half_skin_squared_;
  const bool beyond = parallel_reduce(
      n, false,
      [&](std::size_t first, std::size_t last, bool& found) {
        if (found) return;
        for (std::size_t i = first; i < last; ++i)
          if (!(norm_squared(x[i] - (build[i] + shift)) <= allowed)) {
            found = true;
            return;
          }
      },
      [](bool& total, bool part) { total = total || part; });
  if (beyond) return false;
  shift_references(shift);
  ++recentre_count_;
  return true;
}

void NeighborSearch::restore_reference_shift(const std::optional<Vec3>& shift, std::uint64_t recentres) {
  recentre_count_ = recentres;
  if (shift)
    shift_references(*shift);
  else
    clear_shift();
}

}  // namespace dem
