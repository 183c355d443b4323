// particles.from_file (docs/scene.md): every particle from a CSV table or a LAMMPS data
// file, instead of a lattice and a list, and the agglomerate among them. The file's own
// structure is checked by dem/scene/particle_file.hpp; here its particles are checked against
// the scene as the list's are.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "dem/periodic_box.hpp"
#include "dem/scene/particle_file.hpp"
#include "sections.hpp"

namespace dem::scene_reader {

Entries particle_import_schema() {
  return {{"from_file", leaf()}, {"file_format", leaf()}, {"type_materials", leaf()}};
}

void read_particle_import(SceneBuild& b, const Node& particles) {
  Scene& s = b.scene;
  // particles.from_file: every particle from a CSV table or a LAMMPS data file, instead of a
  // lattice and a list. dem/scene/particle_file.hpp reads the file; here it is checked
  // against the scene as the list is.
  const auto from_file = opt_string(particles, "from_file");
  b.from_file = from_file.has_value();
  if (from_file) {
    if (from_file->empty())
      particles.fail("from_file", "expected the path of a particle file (CSV or LAMMPS data), got an empty string");
    for (const char* k : {"lattice", "list"}) {
      if (particles.has(k)) {
        particles.fail("from_file", fmt::format("particles.from_file gives all the particles; give no {} with it",
                                                std::string_view(k) == "lattice" ? "[particles.lattice]"
                                                                                 : "[[particles.list]]"));
      }
    }
    // Relative to the scene file's folder, so that a scene and its bed travel together. The
    // resolved scene holds the absolute path, which a resumed run reads again.
    std::filesystem::path path(*from_file);
    if (path.is_relative()) path = std::filesystem::path(b.rep.display()).parent_path() / path;
    path = std::filesystem::absolute(path).lexically_normal();
    b.from_file_path = path.string();  // written into the tree at the end, so that errors keep the line
    const auto implied = format_from_extension(*from_file);
    if (!implied && !particles.has("file_format")) {
      particles.fail("from_file",
                     fmt::format("cannot tell the format of {} from its extension (.csv: CSV; .data, .lmp, .dat: "
                                 "LAMMPS data): give particles.file_format",
                                 shown_string(*from_file)));
    }
    ParticleFileRequest request;
    request.path = path.string();
    request.max_particles = static_cast<std::size_t>(kMaxParticles);
    const bool csv = choice(particles, "file_format", {"csv", "lammps-data"},
                            implied == ParticleFileFormat::csv ? "csv" : "lammps-data") == "csv";
    request.format = csv ? ParticleFileFormat::csv : ParticleFileFormat::lammps_data;
    if (const Value* t = particles.find("type_materials")) {
      if (csv)
        particles.fail_derived("type_materials", {particles.key("file_format")},
                               "maps LAMMPS atom types to materials; it goes with file_format = \"lammps-data\"");
      if (!t->is_array() || t->as_array().empty())
        particles.fail("type_materials", fmt::format("expected an array of material names (type 1 first), got {}",
                                                     describe(*t)));
      for (const Value& name : t->as_array()) {
        const auto m = std::find_if(s.materials.begin(), s.materials.end(), [&](const Material& x) {
          return name.is_string() && x.name == name.as_string().str;
        });
        if (m == s.materials.end()) {
          particles.fail("type_materials", fmt::format("expected material names, got {} (materials: {})",
                                                       describe(name), [&] {
                                                         std::vector<std::string> names;
                                                         for (const Material& x : s.materials) names.push_back(x.name);
                                                         return choices_text(names);
                                                       }()));
        }
        request.type_materials.push_back(static_cast<std::uint32_t>(m - s.materials.begin()));
      }
    } else {
      for (std::uint32_t m = 0; m < s.materials.size(); ++m) request.type_materials.push_back(m);  // scene order
    }
    ImportedParticles imported;
    try {
      imported = read_particle_file(request, s.materials);
    } catch (const ParticleFileError& e) {
      particles.fail("from_file", e.what());
    }
    // A LAMMPS box must be the scene's periodic box, [0, x_length) x [0, y_length).
    const auto check_extent = [&](const std::optional<ImportedParticles::Extent>& e, char axis, double length) {
      if (!e) return;
      if (!(std::abs(e->lo) <= 1e-9 * length && std::abs(e->hi - e->lo - length) <= 1e-9 * length)) {
        particles.fail_derived(
            "from_file", {fmt::format("domain.{}_length", axis)},
            fmt::format("{}:{}: the data file's box {}lo {}hi = {} {} m is not the scene's periodic box 0 "
                        "domain.{}_length = {} m (within a relative 1e-9)",
                        request.path, e->line, axis, axis, num(e->lo), num(e->hi), axis, num(length)));
      }
    };
    check_extent(imported.x_box, 'x', s.x_length_m);
    check_extent(imported.y_box, 'y', s.y_length_m);
    s.particles = std::move(imported.particles);
    for (std::size_t k = 0; k < s.particles.size(); ++k) {
      check_particle(b, s.particles[k], particles, "from_file", {}, [&] {
        return fmt::format("{}:{}: particle {}", request.path, imported.lines[k], k);
      });
    }

    // The agglomerate among imported particles: centred on the particle nearest
    // particles.agglomerate.centre, the particles of that particle's material within the radius
    // (minimum image), or the `count` nearest (select = "nearest").
    if (auto agg = particles.table("agglomerate")) {
      const std::uint32_t agg_material = agglomerate_material(b, *agg);
      if (agg->has("centre_index")) {
        agg->fail("centre_index", "is a lattice index; with particles.from_file give particles.agglomerate.centre "
                                  "(m): the particle nearest it is the centre");
      }
      const Vec3 centre = req_vec3(*agg, "centre", "m");
      const double radius = positive(*agg, "radius", req_number(*agg, "radius", "m"), "length in m");
      const auto distance = [&](const Vec3& from, const Vec3& to) {
        return norm(minimum_image(from - to, s.x_length_m, s.y_length_m));
      };
      std::uint32_t centre_id = 0;
      for (std::uint32_t i = 1; i < s.particles.size(); ++i) {
        if (distance(s.particles[i].position_m, centre) < distance(s.particles[centre_id].position_m, centre))
          centre_id = i;
      }
      const std::uint32_t bed_material = s.particles[centre_id].material;
      const Vec3 centre_position = s.particles[centre_id].position_m;
      std::size_t selected = 0;
      for (ParticleSpec& p : s.particles) {
        if (p.material == bed_material && distance(p.position_m, centre_position) <= radius * (1.0 + 1e-9)) {
          p.material = agg_material;
          // A polydisperse agglomerate material keeps the file's diameter.
          if (!s.materials[agg_material].diameter_min_m) p.diameter_m = s.materials[agg_material].diameter_m;
          ++selected;
        }
      }
      s.agglomerate_nearest = read_nearest_selection(b, *agg, centre_id, selected, s.particles.size(), "file's", {},
                                                     agg_material, bed_material);
    }
  } else {
    for (const char* k : {"file_format", "type_materials"})
      if (particles.has(k)) particles.fail(k, "goes with particles.from_file, which is not given");
  }
}

}  // namespace dem::scene_reader
