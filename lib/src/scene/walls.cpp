// [walls] (the bottom wall and the top wall) and [vibration] (the bottom wall's motion),
// docs/scene.md.
#include <cmath>
#include <numbers>

#include "sections.hpp"

namespace dem::scene_reader {

Entries walls_schema() {
  return {
      {"walls", table({{"bottom", table({{"stiffness", leaf()}})}, {"top", table({{"z", leaf()}})}})},
      {"vibration", table({{"frequency", leaf()},
                           {"phi", leaf()},
                           {"amplitude", leaf()},
                           {"phase", leaf()},
                           {"offset", leaf()},
                           {"start", leaf()}})},
  };
}

void read_walls(SceneBuild& b) {
  Scene& s = b.scene;
  const Node& top = b.top;
  const Material* cohesive = s.cohesive_material();
  std::vector<std::string> cohesive_flags;  // materials.NAME.cohesive of every material
  for (const Material& m : s.materials) cohesive_flags.push_back(material_keys(m.name, {"cohesive"}).front());

  if (auto walls = top.table("walls")) {
    if (auto bottom = walls->table("bottom")) {
      BottomWallSettings wall;
      wall.stiffness_n_per_m =
          positive(*bottom, "stiffness", number_or(*bottom, "stiffness", "N/m", s.linear.stiffness_n_per_m),
                   "stiffness in N/m");
      s.bottom_wall = wall;
    }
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
    if (choice(*vib, "start", {"moving", "rest"}, "moving") == "rest") {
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
    for (const char* k : {"frequency", "phi", "amplitude", "phase", "offset", "start"})
      wall_keys.push_back(join_key("vibration", k));
    if (s.vibration->phi)
      wall_keys = joined(wall_keys, material_keys(cohesive->name, {"diameter", "density", "surface_energy"}));
  }
  b.wall_z0_m =
      s.vibration ? s.vibration->offset_m + s.vibration->amplitude_m * std::sin(s.vibration->phase_rad) : 0.0;
  if (s.top_wall && s.bottom_wall) {
    const double highest = s.vibration ? s.vibration->offset_m + s.vibration->amplitude_m : 0.0;
    auto walls = top.table("walls");
    const Node topw = *walls->table("top");
    if (!(s.top_wall->z_m > highest)) {
      topw.fail_derived("z", wall_keys,
                        fmt::format("expected a height above the highest bottom wall position {} m (vibration.offset + "
                                    "amplitude), got walls.top.z = {}",
                                    num(highest), num(s.top_wall->z_m)));
    }
  }
}

}  // namespace dem::scene_reader
