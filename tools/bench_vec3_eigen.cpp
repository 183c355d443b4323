// `dem bench --vec3-vs-eigen` (bench_vec3_eigen.hpp). The particle state is stored as
// dem::Vec3 (dem/vec3.hpp); this measures what the pair loop, the hot loop of a step, would
// cost over Eigen's fixed-size Eigen::Vector3d instead. One kernel template, instantiated
// for both types, so that the arithmetic is the same expression by expression: the linear
// spring-dashpot law of the paper's bed (dem/contact/linear_spring_dashpot.hpp) over a half
// neighbour list in compressed rows with packed periodic images (dem/neighbor/pair_list.hpp),
// as the engine's pair loop does it. The kernel is written here, not taken from the engine,
// so that the comparison is of the vector type alone and stays put while the engine changes.
#include "dem/eigen.hpp"  // first: see there
#include "bench_vec3_eigen.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <vector>

#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/integrators/velocity_verlet.hpp"
#include "dem/neighbor/pair_list.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"

namespace dem {

namespace {

// The two vector types' dot products (the only operation whose spelling differs).
double dot_of(const Vec3& a, const Vec3& b) { return dot(a, b); }
double dot_of(const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return a.dot(b); }

template <class V>
struct KernelState {
  std::vector<V> position, velocity, force;
  std::array<V, 9> shift;
};

// F_n = k delta - gamma v_n along n on i, the opposite on j, for every listed pair closer
// than R_i + R_j (the others are in the list because of the skin).
template <class V>
void pair_forces(const PairList& list, const std::vector<double>& radius, double stiffness, double damping,
                 KernelState<V>& s) {
  const V* const x = s.position.data();
  const V* const v = s.velocity.data();
  V* const f = s.force.data();
  const double* const r = radius.data();
  const std::size_t rows = list.row_count();
  for (std::size_t row = 0; row < rows; ++row) {
    const std::uint32_t i = list.row_particle[row];
    const V xi = x[i];
    const V vi = v[i];
    V fi = V(0.0, 0.0, 0.0);
    const std::uint32_t end = list.row_begin[row + 1];
    for (std::uint32_t k = list.row_begin[row]; k < end; ++k) {
      const std::uint32_t code = list.neighbor[k];
      const std::uint32_t j = code & kNeighborIndexMask;
      const V d = xi - (x[j] + s.shift[code >> kNeighborIndexBits]);
      const double distance_squared = dot_of(d, d);
      const double contact = r[i] + r[j];
      if (!(distance_squared < contact * contact)) continue;
      const double distance = std::sqrt(distance_squared);
      const V normal = d * (1.0 / distance);
      const V relative_velocity = vi - v[j];
      const double normal_velocity = dot_of(relative_velocity, normal);
      const V fij = normal * (stiffness * (contact - distance) - damping * normal_velocity);
      fi += fij;
      f[j] -= fij;
    }
    f[i] += fi;
  }
}

template <class V>
double time_sweeps(const PairList& list, const std::vector<double>& radius, double stiffness, double damping,
                   KernelState<V>& s, int sweeps) {
  const auto start = std::chrono::steady_clock::now();
  for (int k = 0; k < sweeps; ++k) {
    std::fill(s.force.begin(), s.force.end(), V(0.0, 0.0, 0.0));
    pair_forces(list, radius, stiffness, damping, s);
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Eigen::Vector3d to_eigen(const Vec3& a) { return {a.x, a.y, a.z}; }

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double h = q * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(h);
  if (lo + 1 >= v.size()) return v.back();
  return v[lo] + (h - static_cast<double>(lo)) * (v[lo + 1] - v[lo]);
}

// Brute-force half list of the pairs within R_i + R_j + skin, by the nearest periodic image
// (every pair once, i < j, grouped by i). O(N^2): for the paper's 4096 particles, 8e6 pairs.
PairList neighbour_list(const ParticleArrays& p, const PeriodicImages& images, double x_length, double y_length,
                        double skin) {
  PairList list;
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      const Vec3 d = p.position[i] - p.position[j];
      const int sx = static_cast<int>(std::lround(d.x / x_length)), sy = static_cast<int>(std::lround(d.y / y_length));
      if (sx < -1 || sx > 1 || sy < -1 || sy > 1) continue;  // beyond the nearest images: never in reach
      const unsigned code = PeriodicImages::code(sx, sy);
      const Vec3 dd = p.position[i] - (p.position[j] + images.shift[code]);
      const double reach = p.radius[i] + p.radius[j] + skin;
      if (norm_squared(dd) < reach * reach)
        list.add(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j), code);
    }
  return list;
}

}  // namespace

int bench_vec3_vs_eigen(const BenchRequest& request) {
  constexpr std::size_t kMaxBruteForceParticles = 50000;  // the brute-force list's O(N^2) stays below a minute
  Scene scene;
  try {
    scene = load_scene_file(request.scene_path, request.overrides);
  } catch (const SceneError& e) {
    std::fprintf(stderr, "dem: %s\n", e.what());
    return 2;
  }
  if (scene.particles.size() > kMaxBruteForceParticles) {
    std::fprintf(stderr, "dem bench --vec3-vs-eigen: %s has %zu particles; the benchmark builds its list by brute "
                 "force and takes at most %zu\n", request.scene_path.c_str(), scene.particles.size(), kMaxBruteForceParticles);
    return 2;
  }
  try {
    // The bed's state after the untimed steps of the main bench's cases plus one window: a
    // lattice the agglomerate's pull has begun to disorder.
    System system(scene);
    VelocityVerlet verlet(request.dt_s);
    verlet.advance_to(system, INFINITY, 100 + request.steps_per_window);
    const ParticleArrays& p = system.particles();
    const double skin = 0.1 * system.reference_diameter();  // the engine's skin (docs/performance.md)
    const PairList list = neighbour_list(p, system.images(), scene.x_length_m, scene.y_length_m, skin);

    // The paper's bed-bed law: k from [contact.linear], gamma for its restitution at the
    // reduced mass of two particles of the first particle's mass.
    const double stiffness = scene.linear.stiffness_n_per_m;
    const double reduced_mass = 0.5 / p.inverse_mass[0];
    const double damping = linear_damping_for_restitution(scene.linear.restitution, reduced_mass, stiffness);

    KernelState<Vec3> plain;
    KernelState<Eigen::Vector3d> eigen;
    plain.position = p.position;
    plain.velocity = p.velocity;
    plain.force.assign(p.size(), Vec3{});
    plain.shift = system.images().shift;
    for (std::size_t i = 0; i < p.size(); ++i) {
      eigen.position.push_back(to_eigen(p.position[i]));
      eigen.velocity.push_back(to_eigen(p.velocity[i]));
    }
    eigen.force.assign(p.size(), Eigen::Vector3d::Zero());
    for (std::size_t c = 0; c < plain.shift.size(); ++c) eigen.shift[c] = to_eigen(plain.shift[c]);

    // The same forces? Bitwise but where the compiler fuses multiply-adds (FMA, with
    // -march=native) in other places in the two instantiations: Eigen's 3-vector dot sums
    // left to right like dem::dot (bitwise equal with -ffp-contract=off), so the largest
    // difference is printed too.
    time_sweeps(list, p.radius, stiffness, damping, plain, 1);
    time_sweeps(list, p.radius, stiffness, damping, eigen, 1);
    std::size_t contacts = 0, equal = 0;
    double largest = 0.0, largest_difference = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double a[3] = {plain.force[i].x, plain.force[i].y, plain.force[i].z};
      for (int c = 0; c < 3; ++c) {
        const double b = eigen.force[i](c);
        if (std::memcmp(&a[c], &b, sizeof b) == 0) ++equal;
        largest = std::max(largest, std::abs(a[c]));
        largest_difference = std::max(largest_difference, std::abs(a[c] - b));
      }
    }
    for_each_listed_pair(list, p.position.data(), system.images(), [&](const ListedPair& q) {
      const double contact = p.radius[q.i] + p.radius[q.j];
      if (norm_squared(q.d) < contact * contact) ++contacts;
    });

    // Interleaved: pair k times Vec3 then Eigen for even k, Eigen then Vec3 for odd k, so
    // that a drift of the machine's load and the order within a pair cancel.
    const int pairs = 20 * request.windows;
    constexpr int kSweeps = 100;
    std::vector<double> ratio, plain_s, eigen_s;
    for (int k = 0; k < pairs; ++k) {
      double t_plain = 0.0, t_eigen = 0.0;
      if (k % 2 == 0) {
        t_plain = time_sweeps(list, p.radius, stiffness, damping, plain, kSweeps);
        t_eigen = time_sweeps(list, p.radius, stiffness, damping, eigen, kSweeps);
      } else {
        t_eigen = time_sweeps(list, p.radius, stiffness, damping, eigen, kSweeps);
        t_plain = time_sweeps(list, p.radius, stiffness, damping, plain, kSweeps);
      }
      plain_s.push_back(t_plain);
      eigen_s.push_back(t_eigen);
      ratio.push_back(t_eigen / t_plain);
    }
    const double per_sweep_ns = 1e9 / (static_cast<double>(kSweeps) * static_cast<double>(list.pair_count()));
    std::printf("dem bench --vec3-vs-eigen: %s, %zu particles after %llu steps of dt = %.4g s; %zu listed pairs "
                "(skin %.3g m), %zu of them closer than R_i + R_j\n",
                request.scene_path.c_str(), p.size(), static_cast<unsigned long long>(100 + request.steps_per_window),
                request.dt_s, list.pair_count(), skin, contacts);
    std::printf("the linear spring-dashpot pair loop (k = %.6g N/m, gamma = %.6g kg/s) over dem::Vec3 and over "
                "Eigen::Vector3d, %d interleaved pairs of %d sweeps each\n",
                stiffness, damping, pairs, kSweeps);
    std::printf("same forces: %zu of %zu components bitwise equal; largest difference %.3g N (largest force %.3g N, "
                "relative %.3g)\n",
                equal, 3 * p.size(), largest_difference, largest, largest > 0.0 ? largest_difference / largest : 0.0);
    std::printf("ns per listed pair, median (min, max): Vec3 %.3f (%.3f, %.3f), Eigen %.3f (%.3f, %.3f)\n",
                quantile(plain_s, 0.5) * per_sweep_ns, quantile(plain_s, 0.0) * per_sweep_ns,
                quantile(plain_s, 1.0) * per_sweep_ns, quantile(eigen_s, 0.5) * per_sweep_ns,
                quantile(eigen_s, 0.0) * per_sweep_ns, quantile(eigen_s, 1.0) * per_sweep_ns);
    std::printf("time ratio, Eigen / Vec3, over the %d adjacent pairs: median %.4f, quartiles %.4f to %.4f, range "
                "%.4f to %.4f\n",
                pairs, quantile(ratio, 0.5), quantile(ratio, 0.25), quantile(ratio, 0.75), quantile(ratio, 0.0),
                quantile(ratio, 1.0));
    std::printf("time ratio, Eigen / Vec3, fastest runs: %.4f\n", quantile(eigen_s, 0.0) / quantile(plain_s, 0.0));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem bench: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace dem
