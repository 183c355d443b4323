#pragma once
// The section readers of a scene (docs/scene.md): one per component, each with the schema
// of its keys beside the code that reads them. scene_loader.cpp assembles the schema from
// these fragments and calls the readers in order; what one reader leaves for a later one
// (the wall's height, what placed the particles, their diameters) is in SceneBuild.
// Internal to the scene loader.
#include <cstdint>
#include <initializer_list>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "dem/contact/law_catalog.hpp"
#include "document.hpp"

namespace dem::scene_reader {

struct SceneBuild {
  SceneBuild(Reporter& reporter, Value& root) : rep(reporter), top{&reporter, &root, ""} {}
  Reporter& rep;
  Node top;  // the document's root table
  Scene scene;
  std::map<std::string, std::string> comments;  // dotted key -> comment for the resolved text

  // read_walls: the keys that place the bottom wall (compared with the top wall and the
  // particles) and the wall's height at t = 0.
  std::vector<std::string> wall_keys;
  double wall_z0_m = 0.0;

  // read_particles: what placed the particles, in the order they are in scene.particles
  // (the lattice's first, then the list's), for messages that name the key that placed one.
  std::optional<Node> lattice;
  Value* list = nullptr;  // [[particles.list]], if given
  std::int64_t list_count = 0;
  bool from_file = false;
  std::string from_file_path;  // absolute; written into the tree at the end

  // read_particles: the smallest and largest particle diameter, and the keys that set them.
  double smallest_diameter_m = 0.0;
  double largest_diameter_m = 0.0;
  std::vector<std::string> diameter_keys;

  // read_run: the end time is set by run.periods (and vibration.frequency), else by run.time.
  bool end_by_periods = false;
};

// [domain], [gravity] (domain.cpp)
Entries domain_schema();
void read_domain(SceneBuild& b);

// [materials.NAME] (materials.cpp)
Entries materials_schema();
void read_materials(SceneBuild& b);
// A material by name (key k of n), with "did you mean" and the list of materials.
std::uint32_t material_ref(const Node& n, std::string_view k, const std::vector<Material>& materials);
// The dotted keys `fields` of material `name`: what a derived check compares with.
std::vector<std::string> material_keys(const std::string& name, std::initializer_list<const char*> fields);

// [contact] (contact.cpp; the tangential and rolling models in contact_models.cpp)
Entries contact_schema();
void read_contact(SceneBuild& b);
Entries contact_model_schema();
// [contact.NAME] (NAME: "tangential", "rolling"): model and the model's parameters, read by
// the law catalog (dem/contact/law_catalog.hpp); model = "none" when the table is absent.
ContactModelChoice read_contact_model(const Node& contact, std::string_view name, LawSlot slot);

// [walls], [vibration] (walls.cpp)
Entries walls_schema();
void read_walls(SceneBuild& b);

// [particles] (particles.cpp; the lattice in lattice.cpp, particles.from_file in
// particle_import.cpp)
Entries particles_schema();
void read_particles(SceneBuild& b);
Schema::Entry lattice_schema();
void read_lattice(SceneBuild& b, const Node& particles);
Entries particle_import_schema();
void read_particle_import(SceneBuild& b, const Node& particles);
// particles.agglomerate.material: a cohesive material.
std::uint32_t agglomerate_material(const SceneBuild& b, const Node& agg);
// particles.agglomerate.select and count (select = "nearest"): the `count` particles
// (default: the `selected` ones the radius chose) nearest the centre particle, out of the
// `available` of the lattice or the file (`of_what`); `limit_keys` are blamed for the limit.
std::optional<Scene::NearestAgglomerate> read_nearest_selection(const SceneBuild& b, const Node& agg,
                                                                std::uint32_t centre_id,
                                                                std::size_t selected, std::size_t available,
                                                                const std::string& of_what,
                                                                const std::vector<std::string>& limit_keys,
                                                                std::uint32_t agglomerate_material,
                                                                std::uint32_t other_material);

// Checks one particle against the box and the walls; `k` of `n` names what placed it (and
// `placing`, the other keys that did, e.g. the lattice's counts and spacing) and who()
// describes the particle (called only for a message).
template <class Who>
void check_particle(const SceneBuild& b, const ParticleSpec& p, const Node& n, std::string_view k,
                    const std::vector<std::string>& placing, const Who& who);

// [integrator], [neighbor], [run], [output] (run_control.cpp)
Entries run_control_schema();
void read_integrator(SceneBuild& b);
void read_neighbor(SceneBuild& b);
void read_run(SceneBuild& b);
void read_output(SceneBuild& b);

// ----------------------------------------------------------------------------------------

template <class Who>
void check_particle(const SceneBuild& b, const ParticleSpec& p, const Node& n, std::string_view k,
                    const std::vector<std::string>& placing, const Who& who) {
  const Scene& s = b.scene;
  const Material& material = s.materials[p.material];
  const double radius = p.radius_m();
  const Vec3& x = p.position_m;
  if (!(x.x >= 0.0 && x.x < s.x_length_m)) {
    n.fail_derived(k, joined(placing, {"domain.x_length"}),
                   fmt::format("{} at x = {} m is outside the box: need 0 <= x < domain.x_length = {} m", who(),
                               num(x.x), num(s.x_length_m)));
  }
  if (!(x.y >= 0.0 && x.y < s.y_length_m)) {
    n.fail_derived(k, joined(placing, {"domain.y_length"}),
                   fmt::format("{} at y = {} m is outside the box: need 0 <= y < domain.y_length = {} m", who(),
                               num(x.y), num(s.y_length_m)));
  }
  if (s.bottom_wall && !(x.z > b.wall_z0_m)) {
    n.fail_derived(k, joined(placing, b.wall_keys),
                   fmt::format("{} at z = {} m is not above the bottom wall at z_w(0) = {} m", who(), num(x.z),
                               num(b.wall_z0_m)));
  }
  if (s.top_wall && !(x.z + radius <= s.top_wall->z_m)) {
    n.fail_derived(k, joined(joined(placing, {"walls.top.z"}), material_keys(material.name, {"diameter"})),
                   fmt::format("{} at z = {} m with radius {} m reaches above the top wall at walls.top.z = {} m",
                               who(), num(x.z), num(radius), num(s.top_wall->z_m)));
  }
}

}  // namespace dem::scene_reader
