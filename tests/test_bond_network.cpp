// Tests of dem::graph::BondNetwork: the paper's 33-particle agglomerate, a randomised
// comparison against brute-force connected components, preconditions and the event log.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <numeric>
#include <random>
#include <set>
#include <stdexcept>
#include <utility>
#include <vector>

#include "dem/graph/bond_network.hpp"

using dem::graph::Bond;
using dem::graph::BondEvent;
using dem::graph::BondEventKind;
using dem::graph::BondNetwork;
using dem::graph::ParticleId;

namespace {

BondEvent formed(double t, ParticleId i, ParticleId j, double overlap = 0.0,
                 double vn = 0.0) {
  return BondEvent{t, i, j, BondEventKind::formed, overlap, vn};
}

BondEvent ruptured(double t, ParticleId i, ParticleId j, double overlap = 0.0,
                   double vn = 0.0) {
  return BondEvent{t, i, j, BondEventKind::ruptured, overlap, vn};
}

// Site (x, y, z) of a 16^3 lattice -> particle id.
ParticleId lattice_id(int x, int y, int z) {
  return static_cast<ParticleId>(x + 16 * (y + 16 * z));
}

// Brute-force reference: an independent edge set and BFS components over it.
struct Reference {
  std::vector<ParticleId> ids;  // the members
  std::set<std::pair<ParticleId, ParticleId>> edges;  // i < j

  // Component size of every member (indexed like ids), by BFS from scratch.
  std::vector<std::size_t> component_sizes() const {
    std::map<ParticleId, std::size_t> index;
    for (std::size_t k = 0; k < ids.size(); ++k) index[ids[k]] = k;
    std::vector<std::vector<std::size_t>> adj(ids.size());
    for (const auto& [a, b] : edges) {
      adj[index.at(a)].push_back(index.at(b));
      adj[index.at(b)].push_back(index.at(a));
    }
    std::vector<std::size_t> comp(ids.size(), ids.size());
    std::vector<std::size_t> comp_size;
    for (std::size_t s = 0; s < ids.size(); ++s) {
      if (comp[s] != ids.size()) continue;
      const std::size_t c = comp_size.size();
      comp_size.push_back(0);
      std::vector<std::size_t> stack{s};
      comp[s] = c;
      while (!stack.empty()) {
        const std::size_t x = stack.back();
        stack.pop_back();
        ++comp_size[c];
        for (const std::size_t y : adj[x]) {
          if (comp[y] == ids.size()) {
            comp[y] = c;
            stack.push_back(y);
          }
        }
      }
    }
    std::vector<std::size_t> sizes(ids.size());
    for (std::size_t k = 0; k < ids.size(); ++k) sizes[k] = comp_size[comp[k]];
    return sizes;
  }
};

}  // namespace

TEST_CASE("the paper's 33-particle agglomerate: 60 bonds, one cluster") {
  // Sites of a simple cubic lattice within distance 2 of the centre (8,8,8).
  std::vector<std::array<int, 3>> sites;
  for (int a = -2; a <= 2; ++a)
    for (int b = -2; b <= 2; ++b)
      for (int c = -2; c <= 2; ++c)
        if (a * a + b * b + c * c <= 4) sites.push_back({8 + a, 8 + b, 8 + c});
  REQUIRE(sites.size() == 33);

  std::vector<ParticleId> ids;
  for (const auto& s : sites) ids.push_back(lattice_id(s[0], s[1], s[2]));
  BondNetwork net(ids, 16 * 16 * 16);
  CHECK(net.member_count() == 33);
  CHECK(net.cluster_count() == 33);
  CHECK(net.largest_cluster_size() == 1);
  CHECK(net.bond_count() == 0);
  CHECK(std::ranges::equal(net.members(), ids));

  double t = 0.0;
  for (std::size_t p = 0; p < sites.size(); ++p) {
    for (std::size_t q = p + 1; q < sites.size(); ++q) {
      int d2 = 0;
      for (std::size_t k = 0; k < 3; ++k) {
        const int d = sites[p][k] - sites[q][k];
        d2 += d * d;
      }
      if (d2 == 1) net.record(formed(t += 1e-6, ids[p], ids[q]));
    }
  }
  CHECK(net.bond_count() == 60);
  CHECK(net.event_count() == 60);
  CHECK(net.cluster_count() == 1);
  CHECK(net.largest_cluster_size() == 33);
  for (const ParticleId id : ids) CHECK(net.cluster_size_of(id) == 33);
  CHECK(std::ranges::all_of(net.events(),
                            [](const BondEvent& e) { return e.kind == BondEventKind::formed; }));
  const auto hist = net.cluster_size_histogram();
  REQUIRE(hist.size() == 34);
  CHECK(hist[33] == 1);
  CHECK(std::accumulate(hist.begin(), hist.end(), std::size_t{0}) == 1);

  // Rupture the six bonds of the centre particle. The first five leave it attached; the
  // sixth splits it off, and the 32 others stay connected through the shell.
  const ParticleId centre = lattice_id(8, 8, 8);
  const std::array<ParticleId, 6> neighbours = {
      lattice_id(7, 8, 8), lattice_id(9, 8, 8), lattice_id(8, 7, 8),
      lattice_id(8, 9, 8), lattice_id(8, 8, 7), lattice_id(8, 8, 9)};
  for (std::size_t k = 0; k < neighbours.size(); ++k) {
    REQUIRE(net.bonded(centre, neighbours[k]));
    net.record(ruptured(t += 1e-6, centre, neighbours[k], -1e-9, 0.1));
    CHECK_FALSE(net.bonded(centre, neighbours[k]));
    if (k + 1 < neighbours.size()) {
      CHECK(net.cluster_count() == 1);
      CHECK(net.cluster_size_of(centre) == 33);
    }
  }
  CHECK(net.bond_count() == 54);
  CHECK(net.event_count() == 66);
  CHECK(net.cluster_count() == 2);
  CHECK(net.cluster_size_of(centre) == 1);
  CHECK(net.largest_cluster_size() == 32);
  for (const ParticleId id : ids)
    if (id != centre) CHECK(net.cluster_size_of(id) == 32);
  CHECK(hist[33] == 0);
  CHECK(hist[32] == 1);
  CHECK(hist[1] == 1);

  // A corner of the shell, (10,8,8), has a single bond; rupturing it splits it off too.
  net.record(ruptured(t += 1e-6, lattice_id(10, 8, 8), lattice_id(9, 8, 8)));
  CHECK(net.cluster_count() == 3);
  CHECK(net.largest_cluster_size() == 31);
  CHECK(net.cluster_size_of(lattice_id(10, 8, 8)) == 1);
  CHECK(hist[1] == 2);

  // Re-forming the centre's bond merges it into the 31-cluster.
  net.record(formed(t += 1e-6, neighbours[0], centre));
  CHECK(net.cluster_count() == 2);
  CHECK(net.largest_cluster_size() == 32);
  CHECK(net.cluster_size_of(centre) == 32);
}

TEST_CASE("randomised formation/rupture sequences agree with brute-force components") {
  constexpr std::size_t n = 40;
  constexpr std::size_t ops = 20000;
  constexpr std::size_t id_limit = 1000;
  // (seed, target bond count): around the percolation threshold of a random graph on 40
  // vertices (a giant component appears near 20 bonds, full connectivity near 75).
  const std::array<std::pair<std::uint64_t, std::size_t>, 5> runs = {
      {{1, 20}, {2, 30}, {3, 40}, {4, 55}, {20240607, 35}}};

  for (const auto& [seed, target] : runs) {
    CAPTURE(seed);
    std::mt19937_64 rng(seed);
    // Non-contiguous member ids, in random order.
    std::vector<ParticleId> pool(id_limit);
    std::iota(pool.begin(), pool.end(), ParticleId{0});
    std::shuffle(pool.begin(), pool.end(), rng);
    Reference ref;
    ref.ids.assign(pool.begin(), pool.begin() + n);
    BondNetwork net(ref.ids, id_limit);

    std::map<std::pair<ParticleId, ParticleId>, double> formed_at;  // reference edge state
    std::size_t merges = 0, inner_formations = 0, splits = 0, cycle_ruptures = 0;
    std::uniform_int_distribution<std::size_t> pick(0, n - 1);
    std::bernoulli_distribution coin(0.65);

    for (std::size_t op = 0; op < ops; ++op) {
      CAPTURE(op);
      const double t = 1e-5 * static_cast<double>(op);
      const bool want_form = (ref.edges.size() < target) ? coin(rng) : !coin(rng);
      ParticleId a = 0, b = 0;
      if (want_form || ref.edges.empty()) {
        // A random pair; form if unbonded, rupture if bonded (rare while sparse).
        do {
          a = ref.ids[pick(rng)];
          b = ref.ids[pick(rng)];
        } while (a == b);
      } else {
        // A random existing bond, given in random orientation.
        auto it = ref.edges.begin();
        std::advance(it, std::uniform_int_distribution<std::size_t>(0, ref.edges.size() - 1)(rng));
        a = it->first;
        b = it->second;
        if (coin(rng)) std::swap(a, b);
      }
      const auto key = std::minmax(a, b);
      const std::pair<ParticleId, ParticleId> edge{key.first, key.second};
      const std::size_t before = net.cluster_count();
      const double overlap = std::uniform_real_distribution<double>(-1e-6, 1e-6)(rng);
      if (ref.edges.count(edge) != 0) {
        net.record(ruptured(t, a, b, overlap));
        ref.edges.erase(edge);
        formed_at.erase(edge);
        (net.cluster_count() > before ? splits : cycle_ruptures) += 1;
      } else {
        net.record(formed(t, a, b, overlap));
        ref.edges.insert(edge);
        formed_at[edge] = t;
        (net.cluster_count() < before ? merges : inner_formations) += 1;
      }

      // Compare everything with the brute force.
      const std::vector<std::size_t> sizes = ref.component_sizes();
      const std::size_t largest = *std::max_element(sizes.begin(), sizes.end());
      std::vector<std::size_t> histogram(n + 1, 0);  // a component of size s has s members
      for (std::size_t s = 1; s <= n; ++s)
        histogram[s] = static_cast<std::size_t>(std::count(sizes.begin(), sizes.end(), s)) / s;
      const std::size_t components =
          std::accumulate(histogram.begin(), histogram.end(), std::size_t{0});
      REQUIRE(net.bond_count() == ref.edges.size());
      REQUIRE(net.largest_cluster_size() == largest);
      REQUIRE(net.cluster_count() == components);
      for (std::size_t k = 0; k < n; ++k) REQUIRE(net.cluster_size_of(ref.ids[k]) == sizes[k]);
      const auto hist = net.cluster_size_histogram();
      REQUIRE(std::equal(hist.begin(), hist.end(), histogram.begin(), histogram.end()));
      REQUIRE(net.bonded(a, b) == (ref.edges.count(edge) != 0));
      REQUIRE(net.bonded(b, a) == net.bonded(a, b));
    }

    // Every surviving bond carries its own formation time (edge properties survived the
    // removal of other edges), and the log holds every operation.
    CHECK(net.event_count() == ops);
    for (const auto& [edge, t] : formed_at) {
      const Bond* bond = net.bond(edge.second, edge.first);
      REQUIRE(bond != nullptr);
      CHECK(bond->formed_at_s == t);
    }
    // The sequence exercised every branch of the cluster maintenance.
    CHECK(merges > 1000);
    CHECK(inner_formations > 100);
    CHECK(splits > 1000);
    CHECK(cycle_ruptures > 100);
    MESSAGE("seed " << seed << ": merges " << merges << ", formations within a cluster "
                    << inner_formations << ", splits " << splits
                    << ", ruptures within a cycle " << cycle_ruptures);
  }
}

TEST_CASE("precondition violations throw std::logic_error and change nothing") {
  BondNetwork net({5, 9, 2, 14}, 20);
  net.record(formed(0.0, 5, 9));
  const auto unchanged = [&] {
    CHECK(net.bond_count() == 1);
    CHECK(net.event_count() == 1);
    CHECK(net.cluster_count() == 3);
    CHECK(net.largest_cluster_size() == 2);
  };

  SUBCASE("non-member") {
    CHECK_THROWS_AS(net.record(formed(1.0, 5, 3)), std::logic_error);   // 3 < id_limit
    CHECK_THROWS_AS(net.record(formed(1.0, 7, 2)), std::logic_error);
    CHECK_THROWS_AS(net.record(formed(1.0, 5, 25)), std::logic_error);  // beyond id_limit
    CHECK_THROWS_AS(net.record(ruptured(1.0, 3, 5)), std::logic_error);
    CHECK_THROWS_AS(net.note_overlap(5, 3, 1e-9), std::logic_error);
    CHECK_THROWS_AS((void)net.cluster_size_of(3), std::logic_error);
    CHECK_THROWS_AS((void)net.cluster_size_of(1000), std::logic_error);
    CHECK_FALSE(net.is_member(3));
    CHECK_FALSE(net.is_member(1000));
    CHECK_FALSE(net.bonded(5, 3));
    CHECK(net.bond(5, 1000) == nullptr);
    unchanged();
  }
  SUBCASE("forming an existing bond, in either orientation") {
    CHECK_THROWS_AS(net.record(formed(1.0, 5, 9)), std::logic_error);
    CHECK_THROWS_AS(net.record(formed(1.0, 9, 5)), std::logic_error);
    unchanged();
  }
  SUBCASE("rupturing a missing bond") {
    CHECK_THROWS_AS(net.record(ruptured(1.0, 2, 14)), std::logic_error);
    CHECK_THROWS_AS(net.record(ruptured(1.0, 14, 5)), std::logic_error);
    net.record(ruptured(1.0, 9, 5));
    CHECK_THROWS_AS(net.record(ruptured(2.0, 5, 9)), std::logic_error);
    CHECK(net.bond_count() == 0);
    CHECK(net.event_count() == 2);
  }
  SUBCASE("i == j") {
    CHECK_THROWS_AS(net.record(formed(1.0, 2, 2)), std::logic_error);
    CHECK_THROWS_AS(net.record(ruptured(1.0, 5, 5)), std::logic_error);
    CHECK_THROWS_AS(net.note_overlap(9, 9, 1e-9), std::logic_error);
    CHECK_FALSE(net.bonded(5, 5));
    unchanged();
  }
  SUBCASE("note_overlap on an unbonded pair") {
    CHECK_THROWS_AS(net.note_overlap(2, 14, 1e-9), std::logic_error);
    unchanged();
  }
  SUBCASE("unknown event kind") {
    BondEvent e = formed(1.0, 2, 14);
    e.kind = static_cast<BondEventKind>(7);
    CHECK_THROWS_AS(net.record(e), std::logic_error);
    unchanged();
  }
  SUBCASE("bad member lists") {
    CHECK_THROWS_AS(BondNetwork({1, 2, 1}, 10), std::invalid_argument);  // duplicate
    CHECK_THROWS_AS(BondNetwork({1, 10}, 10), std::invalid_argument);    // id >= id_limit
  }
}

TEST_CASE("event log: order, i < j, bond state, note_overlap") {
  BondNetwork net({30, 10, 20, 40}, 41);
  net.record(formed(0.5, 20, 10, 2e-9, -0.3));   // given reversed
  net.record(formed(0.75, 30, 40, -1e-9, -0.1));  // negative overlap at contact
  net.record(formed(1.0, 40, 20, 0.0, 0.0));
  net.note_overlap(10, 20, 5e-9);
  net.note_overlap(20, 10, 4e-9);  // lower: no change
  net.note_overlap(30, 40, 3e-9);
  net.record(ruptured(2.0, 20, 10, -7e-10, 0.25));  // given reversed

  const auto log = net.events();
  REQUIRE(log.size() == 4);
  REQUIRE(net.event_count() == 4);
  CHECK(log[0].time_s == 0.5);
  CHECK(log[0].i == 10);
  CHECK(log[0].j == 20);
  CHECK(log[0].kind == BondEventKind::formed);
  CHECK(log[0].overlap_m == 2e-9);
  CHECK(log[0].normal_velocity_m_per_s == -0.3);
  CHECK(log[1].time_s == 0.75);
  CHECK(log[1].i == 30);
  CHECK(log[1].j == 40);
  CHECK(log[1].overlap_m == -1e-9);  // the event keeps the raw value
  CHECK(log[2].i == 20);
  CHECK(log[2].j == 40);
  CHECK(log[3].time_s == 2.0);
  CHECK(log[3].i == 10);
  CHECK(log[3].j == 20);
  CHECK(log[3].kind == BondEventKind::ruptured);
  CHECK(log[3].overlap_m == -7e-10);
  CHECK(log[3].normal_velocity_m_per_s == 0.25);
  for (const BondEvent& e : log) CHECK(e.i < e.j);

  CHECK(net.bond(10, 20) == nullptr);
  CHECK_FALSE(net.bonded(20, 10));
  const Bond* b34 = net.bond(30, 40);
  REQUIRE(b34 != nullptr);
  CHECK(net.bond(40, 30) == b34);
  CHECK(b34->formed_at_s == 0.75);
  CHECK(b34->max_overlap_m == 3e-9);  // starts at max(0, -1e-9) = 0, raised by note_overlap
  const Bond* b24 = net.bond(20, 40);
  REQUIRE(b24 != nullptr);
  CHECK(b24->formed_at_s == 1.0);
  CHECK(b24->max_overlap_m == 0.0);
  CHECK(net.cluster_count() == 2);
  CHECK(net.largest_cluster_size() == 3);
  CHECK(net.cluster_size_of(10) == 1);

  // The first bond's history before its rupture: note_overlap raised it to 5e-9 only.
  BondNetwork again({1, 2}, 3);
  again.record(formed(0.0, 1, 2, 2e-9));
  CHECK(again.bond(1, 2)->max_overlap_m == 2e-9);
  again.note_overlap(2, 1, 5e-9);
  again.note_overlap(1, 2, 4e-9);
  CHECK(again.bond(1, 2)->max_overlap_m == 5e-9);
  // Re-forming after a rupture starts a fresh history.
  again.record(ruptured(1.0, 1, 2));
  again.record(formed(3.0, 2, 1, 1e-9));
  CHECK(again.bond(1, 2)->formed_at_s == 3.0);
  CHECK(again.bond(1, 2)->max_overlap_m == 1e-9);

  // Moving keeps the state.
  BondNetwork moved(std::move(again));
  CHECK(moved.bond_count() == 1);
  CHECK(moved.event_count() == 3);
  CHECK(moved.largest_cluster_size() == 2);
  BondNetwork assigned({7}, 8);
  assigned = std::move(moved);
  CHECK(assigned.member_count() == 2);
  CHECK(assigned.bonded(1, 2));
}
