// The persistent JKR bond network: a Boost.Graph adjacency_list plus incrementally
// maintained connected components ("clusters").
//
// Graph: undirected, vecS vertices (vertex v = members[v]; vertices are never removed, so
// vertex descriptors are plain indices that never change), setS out-edge lists (no parallel
// edges; edge lookup and removal O(log degree); removing one edge invalidates no other edge
// descriptor and no other Bond address, since bundled edge properties live in Boost's
// std::list of edges).
//
// Clusters: every vertex carries a component label; the vertices of one component form an
// intrusive circular doubly linked list (next_/prev_), so that
//   - formation merges two components by relabelling the smaller one, O(smaller), and
//     splicing the two rings, O(1);
//   - rupture runs two breadth-first searches, one from each endpoint, alternately one vertex
//     expansion each, ignoring the ruptured edge. If they meet, the component is still
//     connected. If one runs out first, the side it explored is a complete component (it is
//     at most about the size of the other side's partial search), and only those vertices are
//     relabelled and moved to a new ring.
// A histogram of component sizes and the current largest size make cluster_count() and
// largest_cluster_size() O(1).
//
// After construction the cluster bookkeeping never allocates (all scratch space is sized to
// the member count), and record() validates its preconditions and reserves space in the
// event log before it changes anything.
#include "dem/graph/bond_network.hpp"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include <boost/graph/adjacency_list.hpp>

namespace dem::graph {

namespace {

using Graph = boost::adjacency_list<boost::setS, boost::vecS, boost::undirectedS,
                                    boost::no_property, Bond>;
using Vertex = Graph::vertex_descriptor;  // std::size_t, index into members
using Edge = Graph::edge_descriptor;

constexpr Vertex kNoVertex = std::numeric_limits<Vertex>::max();

std::string pair_text(ParticleId i, ParticleId j) {
  return "(" + std::to_string(i) + ", " + std::to_string(j) + ")";
}

}  // namespace

struct BondNetwork::Impl {
  // --- membership -----------------------------------------------------------------------
  std::vector<ParticleId> members;  // vertex v is particle members[v]
  std::vector<Vertex> vertex_of;    // size id_limit; particle id -> vertex, or kNoVertex

  // --- bonds ----------------------------------------------------------------------------
  Graph g;                          // one edge per existing bond, Bond as bundled property
  std::vector<BondEvent> events;    // every recorded event, in order, with i < j

  // --- clusters -------------------------------------------------------------------------
  // Invariants (n = members.size()):
  //   label[v] == label[w]  iff  v and w are connected by bonds;
  //   the vertices with label c form one ring: next[prev[v]] == v, prev[next[v]] == v;
  //   size[c] is the number of vertices labelled c (0 for an unused label);
  //   free_labels holds exactly the labels c < n with size[c] == 0;
  //   histogram[s] is the number of components of size s (histogram[0] == 0);
  //   components == number of labels in use; largest == max s with histogram[s] > 0
  //   (0 only when n == 0).
  std::vector<std::size_t> label, next, prev, size;
  std::vector<std::size_t> free_labels;
  std::vector<std::size_t> histogram;
  std::size_t components = 0;
  std::size_t largest = 0;

  // --- rupture search scratch -----------------------------------------------------------
  // mark[v] == 2*epoch + side when v was reached in the current search by side 0 (from the
  // first endpoint) or side 1 (from the second). Older values are stale, so no clearing.
  std::vector<std::uint64_t> mark;
  std::uint64_t epoch = 0;
  std::vector<Vertex> queue[2];  // BFS queues; each also lists every vertex its side reached

  Impl(std::vector<ParticleId> ids, std::size_t id_limit)
      : members(std::move(ids)), vertex_of(id_limit, kNoVertex), g(members.size()) {
    const std::size_t n = members.size();
    for (Vertex v = 0; v < n; ++v) {
      const ParticleId id = members[v];
      if (id >= id_limit) {
        throw std::invalid_argument("BondNetwork: member id " + std::to_string(id) +
                                    " is not below id_limit " + std::to_string(id_limit));
      }
      if (vertex_of[id] != kNoVertex) {
        throw std::invalid_argument("BondNetwork: member id " + std::to_string(id) +
                                    " is listed twice");
      }
      vertex_of[id] = v;
    }
    // Every particle starts as its own cluster of size 1, labelled by its vertex.
    label.resize(n);
    next.resize(n);
    prev.resize(n);
    size.assign(n, 1);
    for (Vertex v = 0; v < n; ++v) label[v] = next[v] = prev[v] = v;
    free_labels.reserve(n);
    histogram.assign(n + 1, 0);
    if (n > 0) histogram[1] = n;
    components = n;
    largest = n > 0 ? 1 : 0;
    mark.assign(n, 0);
    queue[0].reserve(n);
    queue[1].reserve(n);
  }

  // The vertex of a member, or throw std::logic_error naming the caller.
  Vertex vertex_or_throw(ParticleId id, const char* caller) const {
    if (id < vertex_of.size() && vertex_of[id] != kNoVertex) return vertex_of[id];
    throw std::logic_error(std::string("BondNetwork::") + caller + ": particle " +
                           std::to_string(id) + " is not a cohesive member");
  }

  Vertex lookup(ParticleId id) const {
    return id < vertex_of.size() ? vertex_of[id] : kNoVertex;
  }

  // The bond edge between two members, if any. O(log degree).
  std::pair<Edge, bool> find_edge(Vertex u, Vertex v) const { return boost::edge(u, v, g); }

  // Make room for one more event so that the final push_back cannot throw.
  void reserve_one_event() {
    if (events.size() == events.capacity()) {
      events.reserve(std::max<std::size_t>(64, 2 * events.capacity()));
    }
  }

  // u and v just became bonded: unite their components. O(size of the smaller one).
  void merge(Vertex u, Vertex v) noexcept {
    std::size_t keep = label[u];
    std::size_t drop = label[v];
    if (keep == drop) return;  // already connected through other bonds
    Vertex drop_start = v;
    Vertex keep_start = u;
    if (size[drop] > size[keep]) {
      std::swap(keep, drop);
      std::swap(keep_start, drop_start);
    }
    const std::size_t s_keep = size[keep];
    const std::size_t s_drop = size[drop];
    Vertex x = drop_start;
    do {
      label[x] = keep;
      x = next[x];
    } while (x != drop_start);
    // Splice the two rings into one.
    const Vertex keep_after = next[keep_start];
    const Vertex drop_after = next[drop_start];
    next[keep_start] = drop_after;
    prev[drop_after] = keep_start;
    next[drop_start] = keep_after;
    prev[keep_after] = drop_start;

    size[keep] = s_keep + s_drop;
    size[drop] = 0;
    free_labels.push_back(drop);  // capacity n, never reallocates
    --histogram[s_keep];
    --histogram[s_drop];
    ++histogram[s_keep + s_drop];
    --components;
    largest = std::max(largest, s_keep + s_drop);
  }

  // The bond u-v is about to be removed. Search both sides, ignoring that edge. Returns the
  // side (0: u's, 1: v's) whose search finished without meeting the other, in which case
  // queue[side] holds exactly the vertices of its new component; or -1 if u and v remain
  // connected. Cost: O(sum of the degrees of the vertices expanded), at most about twice
  // the smaller side when the component splits.
  int search_split(Vertex u, Vertex v) noexcept {
    ++epoch;
    const std::uint64_t tag[2] = {2 * epoch, 2 * epoch + 1};
    std::size_t head[2] = {0, 0};
    queue[0].clear();
    queue[1].clear();
    queue[0].push_back(u);
    queue[1].push_back(v);
    mark[u] = tag[0];
    mark[v] = tag[1];
    for (int side = 0;; side = 1 - side) {
      std::vector<Vertex>& q = queue[side];
      if (head[side] == q.size()) return side;  // this side is a whole component
      const Vertex x = q[head[side]++];
      for (auto [it, end] = boost::adjacent_vertices(x, g); it != end; ++it) {
        const Vertex y = *it;
        if ((x == u && y == v) || (x == v && y == u)) continue;  // the rupturing bond
        if (mark[y] == tag[side]) continue;
        if (mark[y] == tag[1 - side]) return -1;  // the searches met: still connected
        mark[y] = tag[side];
        q.push_back(y);  // sides are disjoint, so at most n pushes: no reallocation
      }
    }
  }

  // Move the vertices of queue[side] (a complete component after the rupture) out of their
  // old component into a new one. O(their number).
  void split(int side) noexcept {
    const std::vector<Vertex>& part = queue[side];
    const std::size_t old_label = label[part.front()];
    const std::size_t old_size = size[old_label];
    const std::size_t s = part.size();
    const std::size_t new_label = free_labels.back();  // exists: components < n here
    free_labels.pop_back();
    const Vertex head = part.front();
    for (const Vertex x : part) {
      next[prev[x]] = next[x];  // unlink from the old ring
      prev[next[x]] = prev[x];
      if (x == head) {
        next[x] = prev[x] = x;
      } else {  // link in right after head
        next[x] = next[head];
        prev[x] = head;
        prev[next[head]] = x;
        next[head] = x;
      }
      label[x] = new_label;
    }
    size[old_label] = old_size - s;
    size[new_label] = s;
    --histogram[old_size];
    ++histogram[old_size - s];
    ++histogram[s];
    ++components;
    // The new largest is at least old_size - s, so this scan is at most s steps.
    while (histogram[largest] == 0) --largest;
  }
};

BondNetwork::BondNetwork(std::vector<ParticleId> members, std::size_t id_limit)
    : impl_(std::make_unique<Impl>(std::move(members), id_limit)) {}

BondNetwork::~BondNetwork() = default;
BondNetwork::BondNetwork(BondNetwork&&) noexcept = default;
BondNetwork& BondNetwork::operator=(BondNetwork&&) noexcept = default;

std::size_t BondNetwork::member_count() const { return impl_->members.size(); }

bool BondNetwork::is_member(ParticleId id) const { return impl_->lookup(id) != kNoVertex; }

std::span<const ParticleId> BondNetwork::members() const { return impl_->members; }

bool BondNetwork::bonded(ParticleId i, ParticleId j) const {
  return bond(i, j) != nullptr;
}

const Bond* BondNetwork::bond(ParticleId i, ParticleId j) const {
  const Vertex u = impl_->lookup(i);
  const Vertex v = impl_->lookup(j);
  if (u == kNoVertex || v == kNoVertex || u == v) return nullptr;
  const auto [e, found] = impl_->find_edge(u, v);
  return found ? &impl_->g[e] : nullptr;
}

void BondNetwork::record(const BondEvent& event) {
  Impl& m = *impl_;
  BondEvent e = event;
  if (e.kind != BondEventKind::formed && e.kind != BondEventKind::ruptured) {
    throw std::logic_error("BondNetwork::record: unknown event kind " +
                           std::to_string(static_cast<int>(e.kind)));
  }
  if (e.i == e.j) {
    throw std::logic_error("BondNetwork::record: a particle cannot bond to itself " +
                           pair_text(e.i, e.j));
  }
  // Store i < j. Overlap and normal velocity are symmetric under the swap: both the relative
  // velocity and the normal change sign.
  if (e.i > e.j) std::swap(e.i, e.j);
  const Vertex u = m.vertex_or_throw(e.i, "record");
  const Vertex v = m.vertex_or_throw(e.j, "record");
  const auto [edge, exists] = m.find_edge(u, v);

  if (e.kind == BondEventKind::formed) {
    if (exists) {
      throw std::logic_error("BondNetwork::record: bond " + pair_text(e.i, e.j) +
                             " formed but it already exists");
    }
    m.reserve_one_event();
    boost::add_edge(u, v, Bond{e.time_s, std::max(0.0, e.overlap_m)}, m.g);
    m.merge(u, v);
  } else {
    if (!exists) {
      throw std::logic_error("BondNetwork::record: bond " + pair_text(e.i, e.j) +
                             " ruptured but it does not exist");
    }
    m.reserve_one_event();
    const int side = m.search_split(u, v);
    boost::remove_edge(u, v, m.g);
    if (side >= 0) m.split(side);
  }
  m.events.push_back(e);  // capacity reserved above: cannot throw
}

void BondNetwork::note_overlap(ParticleId i, ParticleId j, double overlap_m) {
  Impl& m = *impl_;
  const Vertex u = m.vertex_or_throw(i, "note_overlap");
  const Vertex v = m.vertex_or_throw(j, "note_overlap");
  if (u != v) {
    if (const auto [edge, found] = m.find_edge(u, v); found) {
      Bond& b = m.g[edge];
      b.max_overlap_m = std::max(b.max_overlap_m, overlap_m);
      return;
    }
  }
  throw std::logic_error("BondNetwork::note_overlap: " + pair_text(i, j) + " is not bonded");
}

std::size_t BondNetwork::bond_count() const { return boost::num_edges(impl_->g); }

std::vector<BondNetwork::BondEntry> BondNetwork::current_bonds() const {
  const Impl& m = *impl_;
  std::vector<BondEntry> bonds;
  bonds.reserve(boost::num_edges(m.g));
  for (auto [it, end] = boost::edges(m.g); it != end; ++it) {
    ParticleId i = m.members[boost::source(*it, m.g)];
    ParticleId j = m.members[boost::target(*it, m.g)];
    if (i > j) std::swap(i, j);
    bonds.push_back({i, j, m.g[*it]});
  }
  std::sort(bonds.begin(), bonds.end(),
            [](const BondEntry& a, const BondEntry& b) { return a.i != b.i ? a.i < b.i : a.j < b.j; });
  return bonds;
}

std::size_t BondNetwork::cluster_count() const { return impl_->components; }

std::size_t BondNetwork::largest_cluster_size() const { return impl_->largest; }

std::size_t BondNetwork::cluster_size_of(ParticleId id) const {
  const Vertex v = impl_->vertex_or_throw(id, "cluster_size_of");
  return impl_->size[impl_->label[v]];
}

std::span<const std::size_t> BondNetwork::cluster_size_histogram() const {
  return impl_->histogram;
}

std::span<const BondEvent> BondNetwork::events() const { return impl_->events; }

std::size_t BondNetwork::event_count() const { return impl_->events.size(); }

}  // namespace dem::graph
