#pragma once
// O(N) neighbour search on a cell grid, with a skin and displacement-triggered rebuilds.
//
// The grid covers the box's periodic x-y cross-section and, in z, only the slab the
// particles occupy at the rebuild (not the 2000 d tall box). Cells are at least
// (largest interaction range + skin) wide, so a half stencil of 13 neighbouring cells plus
// the own cell finds every pair within range. Pairs are sorted into one PairList per
// pair class (a pair class is an unordered pair of materials; each has its own contact
// law). A rebuild is needed once some particle has moved more than skin/2 from its reference
// position (then no pair can have come within range unseen).
//
// The reference positions move with the bed (recentre()): a bed shaken as a whole moves
// together, and what can bring a pair within range is only the particles' motion relative to
// one another. The lists built at positions P_i hold every pair with |P_i - P_j - s| below
// range + skin (s the pair's periodic shift). For any one vector U, if every particle is
// within skin/2 of P_i + U, a pair not listed has
//     |x_i - x_j - s| >= |P_i - P_j - s| - |x_i - P_i - U| - |x_j - P_j - U| > range,
// so the lists stay complete. The reference positions are P_i + U, and U may be changed
// whenever every particle is within skin/2 of its new reference: recentre() moves U to the
// centre of the box of the displacements, and keeps it when that leaves every particle within
// kRecentreFraction of skin/2 (else a rebuild is due). U is 0 after every build.
//
// With threads (dem/parallel/threads.hpp) the build bins by a stable counting sort over
// fixed blocks of particles and generates the pairs of contiguous ranges of cells into
// per-range lists joined in cell order, so the lists are the same, row for row and entry for
// entry, for every thread count (docs/performance.md, "Neighbour build with threads").
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <vector>

#include "dem/neighbor/pair_list.hpp"
#include "dem/particles.hpp"

namespace dem {

struct NeighborSearchConfig {
  double x_length_m = 0.0;
  double y_length_m = 0.0;
  double skin_m = 0.0;
  std::uint32_t material_count = 0;
  // class_of_materials[a * material_count + b]: pair class of materials a and b, or -1 when
  // such pairs do not interact.
  std::vector<int> class_of_materials;
  std::vector<double> class_range_m;  // interaction range of each class (without skin)
};

// The cell grid a box gets (NeighborSearch::grid_shape): cells at least (largest interaction
// range + skin) wide, so many across the periodic x and y lengths as fit, and in z as many as
// the particles' span needs. The stencil needs at least kMinCellsAcross cells across each
// periodic direction; the scene reader allows at most kMaxCells cells at t = 0 (the grid is
// dense: its memory is that of the cells).
struct NeighborGridShape {
  enum class Problem {
    none,
    x_too_narrow,           // x_length < min_length_m
    y_too_narrow,           // y_length < min_length_m
    too_many_cells_across,  // cells_x * cells_y > kMaxCells
    too_many_cells,         // cells_x * cells_y * cells_z > kMaxCells
  };
  static constexpr double kMinCellsAcross = 3.0;
  static constexpr double kMaxCells = 1e8;
  double cell_m = 0.0;        // the smallest cell edge: largest range + skin
  double min_length_m = 0.0;  // kMinCellsAcross * cell_m: the narrowest periodic length
  double cells_x = 0.0;       // floor(x_length / cell_m)
  double cells_y = 0.0;       // floor(y_length / cell_m)
  double cells_z = 0.0;       // floor(z_span / cell_m) + 1
  Problem problem = Problem::none;  // the first of the problems, in the order listed
};

class NeighborSearch {
 public:
  // The grid for a box of x_length by y_length with particles spanning z_span in z. The
  // constructor refuses a box too narrow for it; the scene reader also bounds its cells.
  static NeighborGridShape grid_shape(double x_length_m, double y_length_m, double largest_range_m,
                                      double skin_m, double z_span_m);

  NeighborSearch() = default;  // unconfigured; assign a configured one before use
  explicit NeighborSearch(NeighborSearchConfig config);

  // True when a rebuild is due: a displacement beyond skin/2 since the last build, or a
  // position that is not finite (so that the caller's rebuild catches it).
  bool needs_rebuild(const ParticleArrays& particles) const;

  // Wraps x and y into the box, bins the particles and refills `lists` (one per class).
  void build(ParticleArrays& particles, std::vector<PairList>& lists);

  // The particles in the order of the cells a build now would bin them into (cells by
  // increasing index, x fastest, then y, then z; within a cell by increasing index): entry k
  // is the index of the k-th particle. Wraps x and y into the box as build() does; the same
  // for any thread count (a stable counting sort). For ParticleOrder (dem/particle_order.hpp).
  const std::vector<std::uint32_t>& cell_order(ParticleArrays& particles);

  // The reference positions (the positions at the last build, plus the common shift U), and
  // the squared displacement from them, (skin/2)^2, beyond which a rebuild is due (for
  // callers that fuse the check into their own pass).
  const std::vector<Vec3>& reference_positions() const { return shifted_ ? reference_ : position_at_build_; }
  double rebuild_displacement_squared() const { return half_skin_squared_; }

  // When a rebuild is due: moves the reference positions by the bed's common displacement
  // (the header's argument) and returns true when every particle is then within
  // kRecentreFraction of skin/2 of its reference and the shift is within half a period in x
  // and y; else changes nothing and returns false (a rebuild is due). The lists stay as they
  // are. A function of the positions alone, the same on any number of threads (its extremes
  // are order-free).
  bool recentre(const ParticleArrays& particles);
  // Kept below 1 so that a re-centring leaves room to move: one that left a particle at
  // skin/2 would be followed by another within a step or two. (On the paper's bed, 0.1
  // periods: 182 builds without re-centring; 76, 50 and 42 with 0.5, 0.75 and 0.9, the
  // wall time the same within 1 % for the last two: docs/performance.md, "Neighbour lists
  // that move with the bed".)
  static constexpr double kRecentreFraction = 0.75;
  // The positions of the last build, and the common shift U since, if it was re-centred
  // (checkpoints).
  const std::vector<Vec3>& build_positions() const { return position_at_build_; }
  std::optional<Vec3> reference_shift() const { return shifted_ ? std::optional<Vec3>(reference_shift_) : std::nullopt; }
  // After a build from the checkpoint's build positions: the reference positions P_i + U as
  // recentre() made them (the same arithmetic, the same bits).
  void restore_reference_shift(const std::optional<Vec3>& shift, std::uint64_t recentres);
  std::uint64_t recentre_count() const { return recentre_count_; }

  // Index of a particle whose position is not finite, or -1.
  static std::int64_t first_non_finite(const ParticleArrays& particles);

  // For incremental updates (dem/neighbor/neighbor_update.hpp): all reference positions, or
  // particle i's (re-binned at x), and an update counted as a build.
  // Setting all of them clears a re-centring's shift; one of them is refused while the references
  // are shifted (the others' would lose the shift): after a re-centring every particle is
  // re-binned (NeighborUpdate::rebuild_all, as System::build_neighbor_lists does).
  void set_reference_positions(const std::vector<Vec3>& x) {
    position_at_build_ = x;
    clear_shift();
  }
  void set_reference_position(std::size_t i, const Vec3& x) {
    if (shifted_)
      throw std::logic_error("NeighborSearch::set_reference_position: the reference positions are shifted by a "
                             "re-centring; re-bin every particle instead (NeighborUpdate::rebuild_all)");
    position_at_build_[i] = x;
  }
  void count_build() { ++build_count_; }

  std::uint64_t build_count() const { return build_count_; }
  void restore_build_count(std::uint64_t count) { build_count_ = count; }  // checkpoints
  const PeriodicImages& images() const { return images_; }
  const NeighborSearchConfig& config() const { return config_; }
  std::size_t cell_count() const { return cell_start_.empty() ? 0 : cell_start_.size() - 1; }

 private:
  // The grid of the current build.
  struct Grid {
    int nx = 0, ny = 0, nz = 0;
    double x_size = 0.0, y_size = 0.0, z_size = 0.0, z_min = 0.0;
    std::size_t cells() const { return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny) * static_cast<std::size_t>(nz); }
  };
  void clear_shift() {
    shifted_ = false;
    reference_shift_ = Vec3{};
  }
  // reference_ = P + shift, particle by particle.
  void shift_references(const Vec3& shift);
  // Wraps x and y into the box; the grid of the particles' z slab.
  Grid wrap_and_grid(ParticleArrays& particles, int threads) const;
  void bin_serial(const ParticleArrays& particles, const Grid& grid);
  void bin_parallel(const ParticleArrays& particles, const Grid& grid, int blocks);
  // Appends the pairs of cells [cell_begin, cell_end), in the order of a serial build.
  void generate_pairs(const ParticleArrays& particles, const Grid& grid, std::size_t cell_begin,
                      std::size_t cell_end, std::vector<PairList>& lists) const;
  // Appends the lists of range_lists_[1 ..] to `lists` (which hold the first range's pairs).
  void join_ranges(std::vector<PairList>& lists, int ranges);

  NeighborSearchConfig config_;
  PeriodicImages images_;
  std::vector<double> class_reach_squared_;  // (range + skin)^2
  double largest_range_m_ = 0.0;
  double cell_min_size_m_ = 0.0;
  double half_skin_squared_ = 0.0;
  std::vector<Vec3> position_at_build_;  // P
  std::vector<Vec3> reference_;          // P + reference_shift_, when shifted_
  Vec3 reference_shift_{};               // U
  bool shifted_ = false;                 // a re-centring since the last build
  std::uint64_t recentre_count_ = 0;
  std::vector<std::uint32_t> cell_start_;     // particles of cell c: cell_particle_[cell_start_[c] ..)
  std::vector<std::uint32_t> cell_particle_;
  std::vector<std::uint32_t> particle_cell_;
  // Threaded builds' scratch, kept between builds: per block of particles, the count (then
  // the fill position) of each cell; per range of cells beyond the first, its lists.
  std::vector<std::uint32_t> block_cell_count_;
  std::vector<std::uint32_t> range_particle_count_;
  std::vector<std::vector<PairList>> range_lists_;
  std::uint64_t build_count_ = 0;
};

}  // namespace dem
