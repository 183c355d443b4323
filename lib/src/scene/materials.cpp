// [materials.NAME] (docs/scene.md): the materials, in file order (their index is the
// particles' material id).
#include <algorithm>
#include <cmath>

#include "sections.hpp"

namespace dem::scene_reader {
namespace {

Material read_material(const Node& m, const std::string& name) {
  Material mat;
  mat.name = name;
  mat.diameter_m = positive(m, "diameter", req_number(m, "diameter", "m"), "length in m");
  mat.density_kg_per_m3 = positive(m, "density", req_number(m, "density", "kg/m^3"), "density in kg/m^3");
  if (!std::isnormal(mat.mass_kg())) {
    m.fail_derived("diameter", {m.key("density")},
           fmt::format("the particle mass, density * pi d^3 / 6 = {} kg, is not a usable number (it "
                       "over- or underflows a double)",
                       num(mat.mass_kg())));
  }
  // A polydisperse material: both bounds or neither, min <= diameter <= max.
  const auto d_min = opt_number(m, "diameter_min", "m");
  const auto d_max = opt_number(m, "diameter_max", "m");
  if (d_min.has_value() != d_max.has_value()) {
    const char* given = d_min ? "diameter_min" : "diameter_max";
    m.fail(given, fmt::format("{} is given without {}; a polydisperse material gives both (or neither)", given,
                              d_min ? "diameter_max" : "diameter_min"));
  }
  if (d_min) {
    positive(m, "diameter_min", *d_min, "length in m");
    if (!(*d_min <= mat.diameter_m))
      m.fail_derived("diameter_min", {m.key("diameter")},
                     fmt::format("expected diameter_min <= diameter = {} m, got {} m", num(mat.diameter_m), num(*d_min)));
    if (!(*d_max >= mat.diameter_m))
      m.fail_derived("diameter_max", {m.key("diameter")},
                     fmt::format("expected diameter_max >= diameter = {} m, got {} m", num(mat.diameter_m), num(*d_max)));
    for (const auto& [k, d] : {std::pair{"diameter_min", *d_min}, std::pair{"diameter_max", *d_max}}) {
      if (!std::isnormal(mat.mass_kg(d))) {
        m.fail_derived(k, {m.key("density")},
                       fmt::format("the particle mass at this diameter, density * pi d^3 / 6 = {} kg, is not a "
                                   "usable number (it over- or underflows a double)",
                                   num(mat.mass_kg(d))));
      }
    }
    mat.diameter_min_m = *d_min;
    mat.diameter_max_m = *d_max;
  }
  mat.cohesive = opt_bool(m, "cohesive").value_or(false);
  m.put_default("cohesive", Value(mat.cohesive));
  const auto youngs = opt_number(m, "youngs_modulus", "Pa");
  const auto poisson = opt_number(m, "poisson_ratio", "");
  const auto gamma = opt_number(m, "surface_energy", "J/m^2");
  if (youngs) mat.youngs_modulus_pa = positive(m, "youngs_modulus", *youngs, "Young's modulus in Pa");
  if (poisson) {
    require(*poisson > -1.0 && *poisson < 0.5, m, "poisson_ratio", "a Poisson ratio with -1 < nu < 0.5",
            *poisson);
    mat.poisson_ratio = *poisson;
  }
  if (mat.cohesive) {
    if (!youngs)
      m.fail("youngs_modulus", "missing: required when cohesive = true (Young's modulus in Pa, > 0)");
    if (!poisson) m.fail("poisson_ratio", "missing: required when cohesive = true (-1 < nu < 0.5)");
    if (!gamma) m.fail("surface_energy", "missing: required when cohesive = true (J/m^2, > 0)");
    mat.surface_energy_j_per_m2 = positive(m, "surface_energy", *gamma, "surface energy in J/m^2");
  } else if (gamma) {
    m.fail_derived("surface_energy", {m.key("cohesive")},
           "given on a material that is not cohesive, where it would be unused; "
           "set cohesive = true or remove it");
  }
  return mat;
}


}  // namespace

Entries materials_schema() {
  return {
      {"materials", named_tables({{"diameter", leaf()},
                                  {"density", leaf()},
                                  {"youngs_modulus", leaf()},
                                  {"poisson_ratio", leaf()},
                                  {"cohesive", leaf()},
                                  {"surface_energy", leaf()},
                                  {"diameter_min", leaf()},
                                  {"diameter_max", leaf()}})},
  };
}

std::uint32_t material_ref(const Node& n, std::string_view k, const std::vector<Material>& materials) {
  const std::string name = req_string(n, k);
  std::vector<std::string> names;
  for (std::size_t i = 0; i < materials.size(); ++i) {
    if (materials[i].name == name) return static_cast<std::uint32_t>(i);
    names.push_back(materials[i].name);
  }
  std::string reason = fmt::format("unknown material {}", quoted_string(name));
  if (auto guess = closest(name, names)) reason += fmt::format("; did you mean {}?", quoted_string(*guess));
  reason += fmt::format(" (materials: {})", choices_text(names));
  n.fail(k, reason);
}


std::vector<std::string> material_keys(const std::string& name, std::initializer_list<const char*> fields) {
  std::vector<std::string> keys;
  for (const char* f : fields) keys.push_back(join_key(join_key("materials", name), f));
  return keys;
}


void read_materials(SceneBuild& b) {
  Scene& s = b.scene;
  // [materials.NAME], in file order
  const Node materials = b.top.required_table("materials");
  if (materials.v->as_table().empty())
    materials.fail_self("at least one material [materials.NAME] is required");
  if (materials.v->as_table().size() > kMaxMaterials) {
    materials.fail_self(fmt::format("{} materials; a scene may have at most {}",
                                    materials.v->as_table().size(), kMaxMaterials));
  }
  for (auto& [name, value] : materials.v->as_table()) {
    // Names appear in messages and in the output: short, and without control characters.
    const bool control = std::any_of(
        name.begin(), name.end(), [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; });
    if (name.empty() || name.size() > kMaxNameBytes || control) {
      b.rep.fail(
          materials.key(name), &value,
          fmt::format("a material name must have 1 to {} bytes and no control characters", kMaxNameBytes));
    }
    s.materials.push_back(read_material(Node{&b.rep, &value, materials.key(name)}, name));
  }
}

}  // namespace dem::scene_reader
