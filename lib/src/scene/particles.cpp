// [particles] (docs/scene.md): the explicit list, particles.from_run, the agglomerate's
// shared keys, and the order the sources are read in (particles.from_file, the lattice, the
// list); the lattice is read in lattice.cpp, particles.from_file in particle_import.cpp.
#include <algorithm>
#include <cmath>
#include <limits>

#include "sections.hpp"

namespace dem::scene_reader {

Entries particles_schema() {
  Entries children = {
      lattice_schema(),
      {"agglomerate", table({{"material", leaf()}, {"centre_index", leaf()}, {"centre", leaf()},
                              {"radius", leaf()}, {"select", leaf()}, {"count", leaf()}})},
      {"list", array_of_tables({{"position", leaf()}, {"velocity", leaf()}, {"material", leaf()},
                                {"prescribed", leaf()}, {"diameter", leaf()}, {"angular_velocity", leaf()}})},
  };
  for (Schema::Entry& e : particle_import_schema()) children.push_back(std::move(e));
  children.push_back({"from_run", leaf()});
  children.push_back({"from_run_velocity", leaf()});
  return {{"particles", table(std::move(children))}};
}

std::uint32_t agglomerate_material(const SceneBuild& b, const Node& agg) {
  const Scene& s = b.scene;
  const std::uint32_t agg_material = material_ref(agg, "material", s.materials);
  if (!s.materials[agg_material].cohesive) {
    agg.fail_derived("material", material_keys(s.materials[agg_material].name, {"cohesive"}),
                      fmt::format("material {} is not cohesive; the agglomerate needs a material with "
                                  "cohesive = true",
                                  quoted_string(s.materials[agg_material].name)));
  }
  return agg_material;
}

// particles.agglomerate.select and count: with select = "nearest", the `count` particles
// (default: the `selected` ones the radius chose) nearest the centre particle, out of the
// `available` of the lattice or the file (`of_what`); `limit_keys` are blamed for the limit
// when they were set. Applied by select_nearest_agglomerate() once the initial state is known.
std::optional<Scene::NearestAgglomerate> read_nearest_selection(const SceneBuild& b, const Node& agg,
                                                                std::uint32_t centre_id,
                                                                std::size_t selected, std::size_t available,
                                                                const std::string& of_what,
                                                                const std::vector<std::string>& limit_keys,
                                                                std::uint32_t agglomerate_material,
                                                                std::uint32_t other_material) {
  if (choice(agg, "select", {"radius", "nearest"}, "radius") != "nearest") {
    if (agg.has("count"))
      agg.fail_derived("count", {agg.key("select")},
                       "particles.agglomerate.count goes with select = \"nearest\"; with select = \"radius\" the "
                       "radius decides");
    return std::nullopt;
  }
  // The nearest selection swaps materials once the diameters are set (after
  // particles.from_run): a particle keeps a drawn diameter, so both materials must have the
  // same diameter distribution when either is polydisperse.
  const Material& a = b.scene.materials[agglomerate_material];
  const Material& o = b.scene.materials[other_material];
  if ((a.diameter_min_m || o.diameter_min_m) &&
      (a.diameter_m != o.diameter_m || a.diameter_min_m != o.diameter_min_m || a.diameter_max_m != o.diameter_max_m)) {
    agg.fail_derived("select", joined(material_keys(a.name, {"diameter", "diameter_min", "diameter_max"}),
                                      material_keys(o.name, {"diameter", "diameter_min", "diameter_max"})),
                     fmt::format("select = \"nearest\" with a polydisperse material needs materials {} and {} to "
                                 "have the same diameter, diameter_min and diameter_max",
                                 quoted_string(a.name), quoted_string(o.name)));
  }
  Scene::NearestAgglomerate sel;
  sel.centre_id = centre_id;
  sel.count = selected;
  if (const Value* x = agg.find("count")) {
    if (!x->is_integer() || x->as_integer() < 2 || x->as_integer() > static_cast<std::int64_t>(available))
      agg.fail_derived("count", limit_keys,
                       fmt::format("expected an integer from 2 to the {} {} particles, got {}", of_what, available,
                                   describe(*x)));
    sel.count = static_cast<std::size_t>(x->as_integer());
  } else {
    agg.put_default("count", Value(static_cast<std::int64_t>(sel.count)));
  }
  sel.material = agglomerate_material;
  sel.other_material = other_material;
  return sel;
}

void read_particles(SceneBuild& b) {
  Scene& s = b.scene;
  const Node particles = b.top.required_table("particles");
  // The particle count is checked before anything is allocated for the particles.
  b.list = particles.find("list");
  b.list_count = static_cast<std::int64_t>(b.list != nullptr ? b.list->as_array().size() : 0);
  if (b.list_count > kMaxParticles) {
    particles.fail(
        "list", fmt::format("{} entries; a scene may have at most {} particles", b.list_count, kMaxParticles));
  }
  read_particle_import(b, particles);
  read_lattice(b, particles);

  if (b.list != nullptr) {
    Array& entries = b.list->as_array();
    for (std::size_t e = 0; e < entries.size(); ++e) {
      const Node entry{&b.rep, &entries[e], fmt::format("{}[{}]", particles.key("list"), e)};
      ParticleSpec p;
      p.position_m = req_vec3(entry, "position", "m");
      p.velocity_m_per_s = opt_vec3(entry, "velocity", "m/s").value_or(Vec3{});
      p.material = material_ref(entry, "material", s.materials);
      p.diameter_m = s.materials[p.material].diameter_m;
      if (auto d = opt_number(entry, "diameter", "m")) {
        p.diameter_m = positive(entry, "diameter", *d, "length in m");
        const Material& m = s.materials[p.material];
        if (!std::isnormal(m.mass_kg(p.diameter_m))) {
          entry.fail_derived("diameter", material_keys(m.name, {"density"}),
                             fmt::format("the particle mass, density * pi d^3 / 6 = {} kg, is not a usable number "
                                         "(it over- or underflows a double)",
                                         num(m.mass_kg(p.diameter_m))));
        }
      } else {
        entry.put_default("diameter", Value(p.diameter_m));
      }
      p.angular_velocity_rad_per_s = opt_vec3(entry, "angular_velocity", "rad/s").value_or(Vec3{});
      p.prescribed = opt_bool(entry, "prescribed").value_or(false);
      if (p.prescribed && s.gravity_m_per_s2)
        entry.fail_derived("prescribed", {"gravity.acceleration"},
                           "a prescribed particle keeps its velocity, which gravity would change: "
                           "prescribed particles need a scene without [gravity]");
      check_particle(b, p, entry, "position", {}, [&] { return fmt::format("particle {}", s.particles.size()); });
      s.particles.push_back(p);
    }
  }
  if (s.particles.empty()) {
    particles.fail_self("no particles: give [particles.lattice] and/or [[particles.list]] entries, or "
                        "particles.from_file");
  }
  if (auto from = opt_string(particles, "from_run")) {
    if (from->empty()) particles.fail("from_run", "expected the path of an earlier run's HDF5 file, got an empty string");
    s.initial_state_path = *from;
    // "zero": the earlier run's positions with every particle at rest (a quench: a settled
    // bed's residual motion removed before the agglomerate is formed in it).
    s.initial_velocities_zero = choice(particles, "from_run_velocity", {"carried", "zero"}, "carried") == "zero";
  } else if (particles.has("from_run_velocity")) {
    particles.fail("from_run_velocity", "goes with particles.from_run, which is not given");
  }

  // The particles' diameters, and the keys that set them (what sizes the neighbour cells).
  double d_min = std::numeric_limits<double>::infinity();
  double d_max = 0.0;
  for (const ParticleSpec& p : s.particles) {
    d_min = std::min(d_min, p.diameter_m);
    d_max = std::max(d_max, p.diameter_m);
  }
  {
    std::vector<bool> used(s.materials.size(), false);
    for (const auto& p : s.particles) used[p.material] = true;
    for (std::size_t i = 0; i < s.materials.size(); ++i) {
      if (!used[i]) continue;
      b.diameter_keys.push_back(material_keys(s.materials[i].name, {"diameter"}).front());
      if (s.materials[i].diameter_min_m)
        b.diameter_keys = joined(b.diameter_keys, material_keys(s.materials[i].name, {"diameter_min", "diameter_max"}));
    }
  }
  b.smallest_diameter_m = d_min;
  b.largest_diameter_m = d_max;
}

}  // namespace dem::scene_reader
