// [particles.lattice] (docs/scene.md): a simple cubic lattice of one material, optionally
// jittered and given random velocities, and the agglomerate in it ([particles.agglomerate]
// with centre_index).
#include <algorithm>
#include <cmath>

#include "dem/random.hpp"
#include "sections.hpp"

namespace dem::scene_reader {
namespace {

// The diameter stream's seed is the first output of SplitMix64(seed XOR this tag), "diameter"
// in ASCII: a stream apart from the jitter and speed stream, SplitMix64(seed).
constexpr std::uint64_t kDiameterStreamTag = 0x6469616D65746572ull;

}  // namespace

Schema::Entry lattice_schema() {
  return {"lattice", table({{"counts", leaf()}, {"spacing", leaf()}, {"origin", leaf()}, {"material", leaf()},
                            {"jitter", leaf()}, {"speed", leaf()}, {"seed", leaf()}})};
}

void read_lattice(SceneBuild& b, const Node& particles) {
  Scene& s = b.scene;
  b.lattice = particles.table("lattice");
  const std::optional<Node>& lattice = b.lattice;
  if (lattice) {
    const auto counts = req_int3(*lattice, "counts");
    for (const auto c : counts) {
      if (c < 1) lattice->fail("counts", fmt::format("expected integers >= 1, got {}", c));
    }
    // Divisions, not products, so that nothing overflows on the way.
    const std::int64_t room = kMaxParticles - b.list_count;
    if (counts[0] > room / counts[1] || counts[0] * counts[1] > room / counts[2]) {
      const double lattice_count = static_cast<double>(counts[0]) * static_cast<double>(counts[1]) *
                                   static_cast<double>(counts[2]);  // only for the message
      lattice->fail("counts",
                    fmt::format("[{}, {}, {}] is {:.4g} particles{}; a scene may have at most {}", counts[0],
                                counts[1], counts[2], lattice_count,
                                b.list_count > 0 ? fmt::format(", and particles.list adds {}", b.list_count) : "",
                                kMaxParticles));
    }
    const double spacing = positive(*lattice, "spacing", req_number(*lattice, "spacing", "m"), "length in m");
    const Vec3 origin = req_vec3(*lattice, "origin", "m");
    const std::uint32_t material = material_ref(*lattice, "material", s.materials);
    const auto nx = static_cast<std::size_t>(counts[0]);
    const auto ny = static_cast<std::size_t>(counts[1]);
    const auto nz = static_cast<std::size_t>(counts[2]);
    // Optional randomisation, reproducible from the seed: each coordinate displaced
    // uniformly within +-jitter, each velocity of magnitude `speed` in a uniformly random
    // direction (dem/random.hpp: SplitMix64, fixed algorithm, the same on every platform).
    const double jitter = non_negative(*lattice, "jitter", number_or(*lattice, "jitter", "m", 0.0), "length in m");
    const double speed = non_negative(*lattice, "speed", number_or(*lattice, "speed", "m/s", 0.0), "speed in m/s");
    std::int64_t seed = 1;
    if (const Value* x = lattice->find("seed")) {
      if (!x->is_integer() || x->as_integer() < 0)
        lattice->fail("seed", fmt::format("expected a non-negative integer, got {}", describe(*x)));
      seed = x->as_integer();
    } else {
      lattice->put_default("seed", Value(seed));
    }
    SplitMix64 random(static_cast<std::uint64_t>(seed));
    // The keys that place the lattice's particles, besides its origin.
    const std::vector<std::string> lattice_keys = {lattice->key("counts"), lattice->key("spacing"),
                                                   lattice->key("jitter"), lattice->key("seed")};
    s.particles.reserve(nx * ny * nz);
    for (std::size_t k = 0; k < nz; ++k) {
      for (std::size_t j = 0; j < ny; ++j) {
        for (std::size_t i = 0; i < nx; ++i) {
          ParticleSpec p;
          p.position_m =
              Vec3{origin.x + spacing * static_cast<double>(i), origin.y + spacing * static_cast<double>(j),
                   origin.z + spacing * static_cast<double>(k)};
          if (jitter > 0.0) {
            p.position_m += Vec3{random.uniform(-jitter, jitter), random.uniform(-jitter, jitter),
                                 random.uniform(-jitter, jitter)};
            // x and y are periodic: a displacement across the box edge wraps.
            p.position_m.x -= s.x_length_m * std::floor(p.position_m.x / s.x_length_m);
            p.position_m.y -= s.y_length_m * std::floor(p.position_m.y / s.y_length_m);
            if (p.position_m.x >= s.x_length_m) p.position_m.x = 0.0;
            if (p.position_m.y >= s.y_length_m) p.position_m.y = 0.0;
          }
          if (speed > 0.0) p.velocity_m_per_s = random.unit_vector() * speed;
          p.material = material;
          p.diameter_m = s.materials[material].diameter_m;
          s.particles.push_back(p);
        }
      }
    }

    if (auto agg = particles.table("agglomerate")) {
      if (agg->has("centre"))
        agg->fail("centre", "goes with particles.from_file; the lattice's agglomerate is centred by centre_index");
      const std::uint32_t agg_material = agglomerate_material(b, *agg);
      const auto centre = req_int3(*agg, "centre_index");
      for (std::size_t a = 0; a < 3; ++a) {
        if (centre[a] < 0 || centre[a] >= counts[a]) {
          agg->fail_derived("centre_index", {lattice->key("counts")},
                    fmt::format("index {} along axis {} is outside the lattice: need 0 <= index < "
                                "particles.lattice.counts[{}] = {}",
                                centre[a], "xyz"[a], a, counts[a]));
        }
      }
      const double radius = positive(*agg, "radius", req_number(*agg, "radius", "m"), "length in m");
      const double limit = radius * (1.0 + 1e-9);
      std::size_t selected = 0;
      for (std::size_t k = 0; k < nz; ++k) {
        for (std::size_t j = 0; j < ny; ++j) {
          for (std::size_t i = 0; i < nx; ++i) {
            const auto di = static_cast<std::int64_t>(i) - centre[0];
            const auto dj = static_cast<std::int64_t>(j) - centre[1];
            const auto dk = static_cast<std::int64_t>(k) - centre[2];
            const double distance = spacing * std::sqrt(static_cast<double>(di * di + dj * dj + dk * dk));
            if (distance <= limit) {
              ParticleSpec& p = s.particles[i + nx * (j + ny * k)];
              p.material = agg_material;
              p.diameter_m = s.materials[agg_material].diameter_m;
              ++selected;
            }
          }
        }
      }
      // select = "nearest": the `count` particles nearest the centre particle in the initial
      // state (after particles.from_run), applied by select_nearest_agglomerate().
      s.agglomerate_nearest = read_nearest_selection(
          b, *agg, static_cast<std::uint32_t>(centre[0] + counts[0] * (centre[1] + counts[1] * centre[2])), selected,
          nx * ny * nz, "lattice's", {lattice->key("counts")}, agg_material, material);
    }
    // Diameters (the agglomerate's material is known here): a particle of a polydisperse
    // material draws its own uniformly in [diameter_min, diameter_max), one draw per lattice
    // site in index order, from a stream of its own seeded from the seed. The jitter and
    // speed draws above are untouched, so a scene without a polydisperse material gets the
    // particles it always got.
    const bool polydisperse = std::any_of(s.particles.begin(), s.particles.end(), [&](const ParticleSpec& p) {
      return s.materials[p.material].diameter_min_m.has_value();
    });
    if (polydisperse) {
      SplitMix64 diameter_random(SplitMix64(static_cast<std::uint64_t>(seed) ^ kDiameterStreamTag).next());
      for (ParticleSpec& p : s.particles) {
        const double u = diameter_random.uniform();
        const Material& m = s.materials[p.material];
        if (m.diameter_min_m) p.diameter_m = *m.diameter_min_m + (*m.diameter_max_m - *m.diameter_min_m) * u;
      }
    }
    for (std::size_t k = 0; k < nz; ++k) {
      for (std::size_t j = 0; j < ny; ++j) {
        for (std::size_t i = 0; i < nx; ++i) {
          const std::size_t index = i + nx * (j + ny * k);
          check_particle(b, s.particles[index], *lattice, "origin", lattice_keys, [&] {
            return fmt::format("lattice particle {} (index ({}, {}, {}); origin + spacing * index)", index, i,
                               j, k);
          });
        }
      }
    }
  } else if (particles.has("agglomerate") && !b.from_file) {
    b.rep.fail(particles.key("agglomerate"), particles.find("agglomerate"),
             "[particles.agglomerate] selects lattice (or particles.from_file) particles, but there is no "
             "[particles.lattice]");
  }
}

}  // namespace dem::scene_reader
