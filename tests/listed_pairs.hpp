#pragma once
// The pairs of neighbour lists as sorted unordered keys, for comparing lists with a
// brute-force search (tests/test_neighbor_threads.cpp, tests/test_neighbor_recentre.cpp).
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <tuple>
#include <vector>

#include "dem/neighbor/pair_list.hpp"

namespace dem::test {

// A pair as an unordered key: (class, smaller index, larger index, image of the larger one's
// copy seen from the smaller one). A listed (i, j, image) with i > j is (j, i, 8 - image): the
// mirrored shift (PeriodicImages::code(-sx, -sy) = 8 - code(sx, sy)).
using PairKey = std::tuple<std::size_t, std::uint32_t, std::uint32_t, unsigned>;

// Every listed pair of every class's list, as keys, sorted.
inline std::vector<PairKey> listed_pairs(const std::vector<PairList>& lists) {
  std::vector<PairKey> pairs;
  for (std::size_t c = 0; c < lists.size(); ++c) {
    const PairList& list = lists[c];
    for (std::size_t r = 0; r < list.row_count(); ++r) {
      const std::uint32_t i = list.row_particle[r];
      for (std::uint32_t k = list.row_begin[r]; k < list.row_begin[r + 1]; ++k) {
        const std::uint32_t j = list.neighbor[k] & kNeighborIndexMask;
        const unsigned image = list.neighbor[k] >> kNeighborIndexBits;
        pairs.emplace_back(c, std::min(i, j), std::max(i, j), i < j ? image : 8u - image);
      }
    }
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace dem::test
