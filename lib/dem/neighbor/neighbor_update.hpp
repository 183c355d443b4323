#pragma once
// Incremental neighbour-list updates (used by the hybrid integrator, docs/performance.md,
// "Hybrid: local certificates"): at a due rebuild only some particles are re-binned, and only
// their pairs are regenerated; the other pairs are kept.
//
// Each particle i has its own reference position r_i (its position at its last re-binning,
// NeighborSearch::reference_positions()). The lists hold, per pair class, exactly the pairs
//     L = { (a, b) : |r_a - r_b (nearest image)| < range + skin }.
// Validity: a rebuild falls due when some |x_i - r_i| exceeds skin/2 (as for the full build),
// so until then every particle is within skin/2 of its r_i, and a pair outside L has
// |x_a - x_b| >= |r_a - r_b| - skin/2 - skin/2 >= range: it cannot interact. That holds
// whichever particles an update re-binned; the walls' candidates (those within the skin of
// the wall at an update) stay valid as well: since the update a particle has moved at most
// its displacement then (below skin/2, or 0 if re-binned) plus skin/2, less than the skin.
// Which particles are re-binned is then only a matter of cost: those that would reach skin/2
// before the next update anyway, |x_i - r_i| + |v_i| T >= skin/2 with T = (skin/2) / max |v|
// (the next update falls due about when the fastest particle, re-binned now, has moved skin/2).
// A slow particle keeps its r_i and its pairs over many updates.
//
// Order: L is written in canonical order, rows by increasing a, in each row the partners b > a
// by increasing b (the image is that of b as seen from a), whatever the history of updates.
// So the lists, and the order of the force sums, are a function of the reference positions
// alone: the same for any thread count (the update is serial), and the same after a
// checkpoint restart (rebuild_all from the saved reference positions). The pair distances are
// evaluated by one expression, d = r_a - (r_b + shift), in rebuild_all and update alike, so a
// pair at the edge of the range is decided the same way in both.
//
// Cost: the re-binned particles' 27 cells, and one merge of the kept pairs with the new ones
// (linear in the pairs, no sort of the whole list). The cells (of the reference positions,
// kept between updates) are a dense grid like the full build's, grown upwards as needed.
#include <cstdint>
#include <vector>

#include "dem/neighbor/neighbor_search.hpp"

namespace dem {

class NeighborUpdate {
 public:
  explicit NeighborUpdate(const NeighborSearchConfig& config);

  // Every particle re-binned at its current position (x and y wrapped into the box): the
  // lists from scratch, in canonical order.
  void rebuild_all(ParticleArrays& particles, NeighborSearch& search, std::vector<PairList>& lists);
  // The particles that would reach skin/2 before the next update re-binned (wrapped, their
  // reference set to their position), their pairs regenerated, the others' kept.
  void update(ParticleArrays& particles, NeighborSearch& search, std::vector<PairList>& lists);

  std::uint64_t rebinned_particles() const { return rebinned_; }  // over all updates and rebuild_all

 private:
  struct Pair {
    std::uint32_t a, b;  // a < b
    unsigned image;      // of b, seen from a
  };
  // The cell of a reference position: x, y periodic; z from the lowest position at
  // rebuild_all, clamped into [0, max_layers_) (a clamped particle is still found: its
  // layer is next to its neighbours', and pairs are tested by distance).
  void cell_of(const Vec3& r, int* cx, int* cy, int* cz) const;
  void insert(std::uint32_t i, const Vec3& r);  // grows the grid upwards as needed
  void remove(std::uint32_t i);
  // The pairs of particle i (re-binned) with every particle in its 27 cells, except the
  // re-binned ones of lower index (they found the pair themselves), into new_pairs_.
  void pairs_of(std::uint32_t i, const ParticleArrays& particles, const std::vector<Vec3>& reference);
  // lists := (kept pairs of lists, those without a re-binned particle) merged with new_pairs_.
  void merge_into(std::vector<PairList>& lists);

  NeighborSearchConfig config_;
  PeriodicImages images_;
  std::vector<double> class_reach_squared_;  // (range + skin)^2
  int nx_ = 0, ny_ = 0;
  double cell_x_ = 0.0, cell_y_ = 0.0, cell_z_ = 0.0;
  double z_origin_ = 0.0;
  int layers_ = 0, max_layers_ = 1;
  // The cells' members as doubly linked lists (constant-time moves): the first member of
  // each cell, and each particle's cell and neighbours in its cell's list (-1: none).
  std::vector<std::int32_t> head_;
  std::vector<std::int32_t> next_, prev_;
  std::vector<std::uint32_t> cell_index_;
  std::vector<std::uint8_t> rebinned_now_;
  std::vector<std::uint32_t> movers_;
  std::vector<std::vector<Pair>> new_pairs_;  // per class, sorted before the merge
  std::vector<Pair> kept_;
  std::uint64_t rebinned_ = 0;
};

}  // namespace dem
