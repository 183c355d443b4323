// [walls] (the bottom wall and the top wall) and [vibration] (the bottom wall's motion),
// docs/scene.md.
#include <cmath>
#include <numbers>

#include "sections.hpp"

#include <memory>

#include "dem/forces/wall_motion.hpp"

namespace dem::scene_reader {

Entries walls_schema() {
  return {
      {"walls", table({{"bottom", table({{"stiffness", leaf()},
                                         {"normal", leaf()},
                                         {"restitution", leaf()},
                                         {"youngs_modulus", leaf()},
                                         {"poisson_ratio", leaf()},
                                         {"friction", leaf()}})},
                       {"top", table({{"z", leaf()}})}})},
      {"vibration", table({{"frequency", leaf()},
                           {"phi", leaf()},
                           {"amplitude", leaf()},
                           {"phase", leaf()},
                           {"offset", leaf()},
                           {"start", leaf()},
                           {"harmonics", array_of_tables({{"frequency", leaf()}, {"amplitude", leaf()}, {"phase", leaf()}})}})},
  };
}

namespace {

// [walls.bottom]: its normal law (linear spring-dashpot of `stiffness`, or Hertz with the
// wall's own elastic constants), its normal restitution, and whether the tangential and
// rolling laws act at it.
BottomWallSettings read_bottom_wall(const SceneBuild& b, const Node& bottom) {
  const Scene& s = b.scene;
  BottomWallSettings wall;
  wall.normal = choice(bottom, "normal", {"linear_spring_dashpot", "hertz"}, "linear_spring_dashpot") == "hertz"
                    ? NormalLawKind::hertz
                    : NormalLawKind::linear_spring_dashpot;
  const bool hertz = wall.normal == NormalLawKind::hertz;
  if (hertz) {
    if (bottom.has("stiffness"))
      bottom.fail_derived("stiffness", {bottom.key("normal")},
                          "given with walls.bottom.normal = \"hertz\", where it would be unused; remove it or set "
                          "walls.bottom.normal = \"linear_spring_dashpot\"");
  } else if (s.normal_law == NormalLawKind::hertz && !b.top.table("contact")->has("linear")) {
    // No [contact.linear] to take the default from.
    if (!bottom.has("stiffness"))
      bottom.fail_derived("stiffness", {"contact.normal"},
                          "missing: a linear wall needs its stiffness (N/m, > 0) when contact.normal = \"hertz\" "
                          "and there is no [contact.linear] to take it from");
    wall.stiffness_n_per_m =
        positive(bottom, "stiffness", req_number(bottom, "stiffness", "N/m"), "stiffness in N/m");
  } else {
    wall.stiffness_n_per_m =
        positive(bottom, "stiffness", number_or(bottom, "stiffness", "N/m", s.linear.stiffness_n_per_m),
                 "stiffness in N/m");
  }
  wall.restitution = restitution(bottom, "restitution", number_or(bottom, "restitution", "", 1.0));
  // The wall's elastic constants: for a Hertz wall (required), and for a tangential law that
  // takes the wall's shear modulus (allowed whenever a tangential model is named).
  const bool elastic_allowed = hertz || !s.tangential.is_none();
  for (const char* k : {"youngs_modulus", "poisson_ratio"}) {
    if (hertz && !bottom.has(k)) {
      bottom.fail_derived(k, {bottom.key("normal")},
                          fmt::format("missing: required when walls.bottom.normal = \"hertz\" ({})",
                                      std::string_view(k) == "youngs_modulus" ? "Young's modulus in Pa, > 0"
                                                                              : "-1 < nu < 0.5"));
    }
    if (!elastic_allowed && bottom.has(k)) {
      bottom.fail_derived(k, {bottom.key("normal"), "contact.tangential.model"},
                          "given on a linear wall without a tangential model, where it would be unused; set "
                          "walls.bottom.normal = \"hertz\" or name a contact.tangential.model, or remove it");
    }
  }
  if (auto youngs = opt_number(bottom, "youngs_modulus", "Pa"))
    wall.youngs_modulus_pa = positive(bottom, "youngs_modulus", *youngs, "Young's modulus in Pa");
  if (auto poisson = opt_number(bottom, "poisson_ratio", "")) {
    require(*poisson > -1.0 && *poisson < 0.5, bottom, "poisson_ratio", "a Poisson ratio with -1 < nu < 0.5",
            *poisson);
    wall.poisson_ratio = *poisson;
  }
  wall.friction = opt_bool(bottom, "friction").value_or(true);
  bottom.put_default("friction", Value(wall.friction));
  return wall;
}

// [[vibration.harmonics]]: further sinusoids of the wall's motion.
std::vector<Harmonic> read_harmonics(const SceneBuild& b, const Node& vib) {
  std::vector<Harmonic> out;
  Value* const list = vib.find("harmonics");
  if (list == nullptr) return out;
  Array& entries = list->as_array();
  for (std::size_t e = 0; e < entries.size(); ++e) {
    const Node entry{&b.rep, &entries[e], fmt::format("{}[{}]", vib.key("harmonics"), e)};
    Harmonic h;
    h.frequency_hz = positive(entry, "frequency", req_number(entry, "frequency", "Hz"), "frequency in Hz");
    h.amplitude_m = non_negative(entry, "amplitude", req_number(entry, "amplitude", "m"), "amplitude in m");
    h.phase_rad = number_or(entry, "phase", "rad", 0.0);
    out.push_back(h);
  }
  return out;
}

}  // namespace

void read_walls(SceneBuild& b) {
  Scene& s = b.scene;
  const Node& top = b.top;
  const Material* cohesive = s.cohesive_material();
  std::vector<std::string> cohesive_flags;  // materials.NAME.cohesive of every material
  for (const Material& m : s.materials) cohesive_flags.push_back(material_keys(m.name, {"cohesive"}).front());

  if (auto walls = top.table("walls")) {
    if (auto bottom = walls->table("bottom")) s.bottom_wall = read_bottom_wall(b, *bottom);
    if (auto topw = walls->table("top")) {
      s.top_wall = TopWallSettings{positive(*topw, "z", req_number(*topw, "z", "m"), "height in m")};
    }
  }

  // [vibration]
  if (auto vib = top.table("vibration")) {
    if (!s.bottom_wall)
      vib->fail_self("[vibration] moves the bottom wall, but the scene has no [walls.bottom]");
    VibrationSettings v;
    v.frequency_hz = positive(*vib, "frequency", req_number(*vib, "frequency", "Hz"), "frequency in Hz");
    const auto phi = opt_number(*vib, "phi", "");
    const auto amplitude = opt_number(*vib, "amplitude", "m");
    if (phi && amplitude) {
      vib->fail_derived("amplitude", {vib->key("phi")},
                "vibration.phi and vibration.amplitude are both given; give exactly one of them");
    }
    if (!phi && !amplitude)
      vib->fail_self("give exactly one of vibration.phi (energy ratio) or vibration.amplitude (m)");
    if (phi) {
      non_negative(*vib, "phi", *phi, "energy ratio");
      if (cohesive == nullptr) {
        vib->fail_derived("phi", cohesive_flags,
                  "phi is defined by the cohesive material's d, gamma and m, but no material is cohesive; "
                  "give vibration.amplitude instead");
      }
      const double d = cohesive->diameter_m;
      const double scale = std::numbers::pi * d * d * cohesive->surface_energy_j_per_m2 / cohesive->mass_kg();
      v.phi = *phi;
      v.amplitude_m = std::sqrt(*phi * scale) / (2.0 * std::numbers::pi * v.frequency_hz);
      if (!std::isfinite(v.amplitude_m)) {
        vib->fail_derived("phi",
                  joined({vib->key("frequency")},
                         material_keys(cohesive->name, {"diameter", "density", "surface_energy"})),
                  fmt::format("gives an amplitude A = sqrt(phi pi d^2 gamma / m) / (2 pi f) = {} m, not a "
                              "usable number",
                              num(v.amplitude_m)));
      }
      b.comments[vib->key("phi")] =
          fmt::format("derived amplitude A = {:.6g} m (from material {}; not read back)", v.amplitude_m,
                      quoted_string(cohesive->name));
    } else {
      v.amplitude_m = non_negative(*vib, "amplitude", *amplitude, "amplitude in m");
    }
    // start = "rest": the wall starts at rest at its lowest point, z_w(0) = 0, and never goes
    // below it (phase -pi/2, offset A); "moving": offset + A sin(2 pi f t + phase) as given.
    const bool at_rest = choice(*vib, "start", {"moving", "rest"}, "moving") == "rest";
    if (at_rest && vib->has("harmonics")) {
      vib->fail_derived("harmonics", {vib->key("start")},
                        "vibration.start = \"rest\" starts the paper's sinusoid at its lowest point; with "
                        "[[vibration.harmonics]] give vibration.phase and vibration.offset (start = \"moving\")");
    }
    v.harmonics = read_harmonics(b, *vib);
    if (at_rest) {
      for (const char* k : {"phase", "offset"})
        if (vib->has(k))
          vib->fail_derived(
              k, {vib->key("start")},
              fmt::format("vibration.start = \"rest\" sets the phase (-pi/2) and the offset (the amplitude); "
                          "give no vibration.{} with it",
                          k));
      v.phase_rad = -0.5 * std::numbers::pi;
      v.offset_m = v.amplitude_m;
    } else {
      v.phase_rad = number_or(*vib, "phase", "rad", 0.0);
      v.offset_m = number_or(*vib, "offset", "m", 0.0);
    }
    s.vibration = v;
  }
  // The keys that place the bottom wall: compared with the top wall and the particles.
  std::vector<std::string>& wall_keys = b.wall_keys;
  if (s.vibration) {
    for (const char* k : {"frequency", "phi", "amplitude", "phase", "offset", "start", "harmonics"})
      wall_keys.push_back(join_key("vibration", k));
    if (s.vibration->phi)
      wall_keys = joined(wall_keys, material_keys(cohesive->name, {"diameter", "density", "surface_energy"}));
  }
  // The wall's position at t = 0 and its highest position: asked of the engine's motion.
  double highest = 0.0;
  if (s.vibration) {
    const std::unique_ptr<const WallMotion> motion = make_wall_motion(s);
    b.wall_z0_m = motion->position(0.0);
    highest = motion->highest_position();
  }
  if (s.top_wall && s.bottom_wall) {
    auto walls = top.table("walls");
    const Node topw = *walls->table("top");
    if (!(s.top_wall->z_m > highest)) {
      topw.fail_derived("z", wall_keys,
                        fmt::format("expected a height above the highest bottom wall position {} m (vibration.offset + "
                                    "amplitude{}), got walls.top.z = {}",
                                    num(highest), s.vibration && !s.vibration->harmonics.empty() ? " + the harmonics' amplitudes" : "",
                                    num(s.top_wall->z_m)));
    }
  }
}

}  // namespace dem::scene_reader
