// Particles from a CSV table or a LAMMPS data file (dem/scene/particle_file.hpp).
#include "dem/scene/particle_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string_view>
#include <system_error>
#include <utility>

namespace dem {

namespace {

std::string_view trimmed(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  return s.substr(first, s.find_last_not_of(" \t\r") - first + 1);
}

// A field as it appears in a message: at most 40 bytes.
std::string shown(std::string_view s) {
  return s.size() <= 40 ? std::string(s) : std::string(s.substr(0, 37)) + "...";
}

std::vector<std::string_view> split(std::string_view s, char separator) {
  std::vector<std::string_view> out;
  for (std::size_t start = 0;;) {
    const auto end = s.find(separator, start);
    out.push_back(trimmed(s.substr(start, end == std::string_view::npos ? std::string_view::npos : end - start)));
    if (end == std::string_view::npos) return out;
    start = end + 1;
  }
}

std::vector<std::string_view> words(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (true) {
    i = s.find_first_not_of(" \t\r", i);
    if (i == std::string_view::npos) return out;
    const auto end = s.find_first_of(" \t\r", i);
    out.push_back(s.substr(i, end == std::string_view::npos ? std::string_view::npos : end - i));
    if (end == std::string_view::npos) return out;
    i = end;
  }
}

// The file, line by line, with comments (from '#') cut and blank lines skipped; every
// problem is a ParticleFileError at the current line.
class LineReader {
 public:
  explicit LineReader(const std::string& path) : path_(path) {
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    if (ec || !std::filesystem::exists(status)) fail_file("cannot open file: no such file");
    if (!std::filesystem::is_regular_file(status)) fail_file("cannot read it: not a regular file");
    const auto size = std::filesystem::file_size(path, ec);
    if (ec) fail_file(fmt::format("cannot read it: {}", ec.message()));
    if (size > kMaxParticleFileBytes) {
      fail_file(fmt::format("{} bytes; a particle file may have at most {} ({} GiB)", size, kMaxParticleFileBytes,
                            kMaxParticleFileBytes >> 30));
    }
    in_.open(path, std::ios::binary);
    if (!in_) fail_file("cannot open file");
  }

  // The next line with content (comment cut, trimmed), or false at the end. `raw`: the line
  // as written, for the title line of a LAMMPS file.
  bool next(std::string_view& content, bool keep_comment = false) {
    while (std::getline(in_, line_)) {
      ++number_;
      if (line_.size() > kMaxParticleFileLineBytes)
        fail(fmt::format("a line of {} bytes; at most {}", line_.size(), kMaxParticleFileLineBytes));
      std::string_view v = line_;
      if (!keep_comment) v = v.substr(0, v.find('#'));
      content = trimmed(v);
      if (!content.empty() || keep_comment) return true;
    }
    if (in_.bad()) fail("cannot read the file");
    return false;
  }
  // The comment of the current line (after '#'), trimmed.
  std::string_view comment() const {
    const auto hash = line_.find('#');
    return hash == std::string::npos ? std::string_view{} : trimmed(std::string_view(line_).substr(hash + 1));
  }
  std::size_t line() const { return number_; }
  const std::string& path() const { return path_; }

  [[noreturn]] void fail(const std::string& reason) const { throw ParticleFileError(path_, number_, reason); }
  [[noreturn]] void fail_at(std::size_t line, const std::string& reason) const {
    throw ParticleFileError(path_, line, reason);
  }
  [[noreturn]] void fail_file(const std::string& reason) const { throw ParticleFileError(path_, 0, reason); }

 private:
  std::string path_;
  std::ifstream in_;
  std::string line_;
  std::size_t number_ = 0;
};

// A finite double from the whole field (a leading '+' allowed).
double number(const LineReader& r, std::string_view field, std::string_view what) {
  std::string_view text = field;
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  double value = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec == std::errc::invalid_argument || end != text.data() + text.size())
    r.fail(fmt::format("bad number `{}` for {}", shown(field), what));
  if (ec == std::errc::result_out_of_range)
    r.fail(fmt::format("{} `{}` is out of range for a double", what, shown(field)));
  if (!std::isfinite(value)) r.fail(fmt::format("{} is `{}`, not a finite number", what, shown(field)));
  return value;
}

std::int64_t integer(const LineReader& r, std::string_view field, std::string_view what) {
  std::int64_t value = 0;
  const auto [end, ec] = std::from_chars(field.data(), field.data() + field.size(), value);
  if (field.empty() || ec != std::errc{} || end != field.data() + field.size())
    r.fail(fmt::format("bad integer `{}` for {}", shown(field), what));
  return value;
}

std::string material_names(const std::vector<Material>& materials) {
  std::string out;
  for (const Material& m : materials) out += (out.empty() ? "" : ", ") + m.name;
  return out;
}

// ---------------------------------------------------------------------------------------
// CSV: a header naming the columns, then one particle per line.

ImportedParticles read_csv(LineReader& r, const ParticleFileRequest& request, const std::vector<Material>& materials) {
  static const std::vector<std::string_view> known = {"x", "y", "z", "vx", "vy", "vz", "material"};
  std::string_view line;
  if (!r.next(line)) r.fail_file("no header line: expected the column names, e.g. `x,y,z,vx,vy,vz,material`");
  std::vector<std::string> header;  // copies: `line` is overwritten by the next line
  for (std::string_view name : split(line, ',')) header.emplace_back(name);
  std::map<std::string, std::size_t, std::less<>> column;  // name -> field index
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (std::find(known.begin(), known.end(), header[i]) == known.end()) {
      r.fail(fmt::format("unknown column `{}` in the header; the columns are x, y, z (m), vx, vy, vz (m/s) and "
                         "material",
                         shown(header[i])));
    }
    if (!column.emplace(header[i], i).second)
      r.fail(fmt::format("column `{}` is named twice in the header", header[i]));
  }
  for (const char* required : {"x", "y", "z"})
    if (column.count(required) == 0) r.fail(fmt::format("the header has no column `{}` (required: x, y, z)", required));
  const bool has_material = column.count("material") != 0;
  if (!has_material && materials.size() != 1) {
    r.fail(fmt::format("the header has no column `material`, which is required when the scene has more than one "
                       "material ({})",
                       material_names(materials)));
  }

  ImportedParticles out;
  while (r.next(line)) {
    const std::vector<std::string_view> fields = split(line, ',');
    if (fields.size() != header.size())
      r.fail(fmt::format("{} fields, but the header names {} columns", fields.size(), header.size()));
    if (out.particles.size() >= request.max_particles)
      r.fail(fmt::format("more than {} particles, the most a scene may have", request.max_particles));
    const auto value = [&](std::string_view name, const char* what) {
      const auto c = column.find(name);
      return c == column.end() ? 0.0 : number(r, fields[c->second], what);
    };
    ParticleSpec p;
    p.position_m = Vec3{value("x", "x (m)"), value("y", "y (m)"), value("z", "z (m)")};
    p.velocity_m_per_s = Vec3{value("vx", "vx (m/s)"), value("vy", "vy (m/s)"), value("vz", "vz (m/s)")};
    if (has_material) {
      const std::string_view name = fields[column.find("material")->second];
      const auto m =
          std::find_if(materials.begin(), materials.end(), [&](const Material& x) { return x.name == name; });
      if (m == materials.end())
        r.fail(fmt::format("unknown material `{}` (materials: {})", shown(name), material_names(materials)));
      p.material = static_cast<std::uint32_t>(m - materials.begin());
    }
    p.diameter_m = materials[p.material].diameter_m;  // CSV has no diameter column: the material's
    out.particles.push_back(p);
    out.lines.push_back(r.line());
  }
  if (out.particles.empty()) r.fail_file("no particles: the file has a header but no rows");
  return out;
}

// ---------------------------------------------------------------------------------------
// LAMMPS data file, atom style sphere, units si: a title line, a header (counts and box),
// then sections: Atoms (id type diameter density x y z [ix iy iz]) and, optionally,
// Velocities (id vx vy vz [wx wy wz]).

bool equal_within(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b)); }

ImportedParticles read_lammps_data(LineReader& r, const ParticleFileRequest& request,
                                   const std::vector<Material>& materials) {
  std::string_view line;
  if (!r.next(line, true)) r.fail_file("the file is empty (a LAMMPS data file starts with a title line)");
  // Newer LAMMPS versions write the units style into the title ("..., units = si"); 29 Sep 2021 does not.
  if (const auto at = line.find("units = "); at != std::string_view::npos) {
    const auto after = words(line.substr(at + 8));
    const std::string_view units = after.empty() ? std::string_view{} : after.front();
    if (units != "si")
      r.fail(
          fmt::format("the file is in LAMMPS units `{}`; dem reads SI data files (LAMMPS `units si`)", shown(units)));
  }

  std::optional<std::int64_t> atom_count, type_count;
  std::size_t atom_count_line = 0;
  ImportedParticles out;
  // The header: up to the first section keyword.
  bool in_header = true;
  std::string section;
  while (in_header && r.next(line)) {
    const auto w = words(line);
    const bool starts_numeric =
        !w.front().empty() && (std::isdigit(static_cast<unsigned char>(w.front()[0])) || w.front()[0] == '-' ||
                               w.front()[0] == '+' || w.front()[0] == '.');
    if (!starts_numeric) {
      in_header = false;
      section = std::string(line);
      break;
    }
    if (w.size() == 2 && w[1] == "atoms") {
      atom_count = integer(r, w[0], "the number of atoms");
      atom_count_line = r.line();
      if (*atom_count < 1) r.fail("expected at least 1 atom");
      if (static_cast<std::uint64_t>(*atom_count) > request.max_particles)
        r.fail(fmt::format("{} atoms; a scene may have at most {} particles", *atom_count, request.max_particles));
    } else if (w.size() == 3 && w[1] == "atom" && w[2] == "types") {
      type_count = integer(r, w[0], "the number of atom types");
      if (*type_count < 1) r.fail("expected at least 1 atom type");
      if (static_cast<std::uint64_t>(*type_count) > request.type_materials.size()) {
        r.fail(fmt::format("{} atom types, but {} materials to map them to (type k -> particles.type_materials[k-1], "
                           "by default the materials in scene order)",
                           *type_count, request.type_materials.size()));
      }
    } else if (w.size() == 4 && (w[2] == "xlo" || w[2] == "ylo" || w[2] == "zlo")) {
      const char axis = w[2][0];
      if (w[3] != std::string{axis} + "hi") r.fail(fmt::format("expected `{}lo {}hi`", axis, axis));
      const ImportedParticles::Extent e{number(r, w[0], fmt::format("{}lo", axis)),
                                        number(r, w[1], fmt::format("{}hi", axis)), r.line()};
      if (axis == 'x') out.x_box = e;
      if (axis == 'y') out.y_box = e;
    } else if (w.size() == 6 && w[3] == "xy") {
      r.fail("a triclinic box (xy xz yz); dem's box is orthogonal");
    } else if (w.size() >= 2 && (w.back() == "bonds" || w.back() == "angles" || w.back() == "dihedrals" ||
                                 w.back() == "impropers" || (w.size() == 3 && w[2] == "types"))) {
      if (integer(r, w[0], fmt::format("the number of {}", w.back())) != 0)
        r.fail(fmt::format("the file has {}; dem reads atom style sphere, which has none", w.back()));
    } else {
      r.fail(fmt::format("unknown header line `{}` (dem reads atoms, atom types, xlo xhi, ylo yhi, zlo zhi)",
                         shown(line)));
    }
  }
  if (!atom_count) r.fail_file("the header has no `N atoms` line");
  if (!type_count) r.fail_file("the header has no `N atom types` line");
  if (section.empty()) r.fail_file("no Atoms section");

  const auto n = static_cast<std::size_t>(*atom_count);
  std::vector<std::size_t> atom_line(n, 0), velocity_line(n, 0);
  out.particles.resize(n);
  out.lines.resize(n);
  bool atoms_seen = false;
  // Each section: its keyword line, then lines until the next keyword.
  while (!section.empty()) {
    const std::string name(trimmed(std::string_view(section).substr(0, section.find('#'))));
    const std::size_t section_line = r.line();
    std::size_t rows = 0;
    std::vector<std::size_t>* seen = nullptr;
    if (name == "Atoms") {
      const std::string_view style = r.comment();
      if (!style.empty() && style != "sphere")
        r.fail(fmt::format("Atoms of style `{}`; dem reads atom style sphere (Atoms # sphere)", shown(style)));
      atoms_seen = true;
      seen = &atom_line;
    } else if (name == "Velocities") {
      seen = &velocity_line;
    } else if (name != "Masses" && name != "Pair Coeffs" && name != "PairIJ Coeffs") {
      r.fail(fmt::format("section `{}` is not read by dem (it reads Atoms and Velocities of atom style sphere)",
                         shown(name)));
    }
    section.clear();
    while (r.next(line)) {
      const auto w = words(line);
      if (!std::isdigit(static_cast<unsigned char>(w.front()[0])) && w.front()[0] != '-') {
        section = std::string(line);
        break;
      }
      if (seen == nullptr) continue;  // a section dem does not need (masses, pair coefficients)
      const bool atoms = seen == &atom_line;
      if (atoms ? (w.size() != 7 && w.size() != 10) : (w.size() != 4 && w.size() != 7)) {
        r.fail(atoms ? fmt::format("{} fields; an Atoms line of style sphere has 7 (id type diameter density x y z) "
                                   "or 10 (and ix iy iz)",
                                   w.size())
                     : fmt::format("{} fields; a Velocities line has 4 (id vx vy vz) or 7 (and wx wy wz)", w.size()));
      }
      const std::int64_t id = integer(r, w[0], "the atom id");
      if (id < 1 || id > *atom_count)
        r.fail(fmt::format("atom id {} is out of range: the header says {} atoms, so ids 1 to {}", id, n, n));
      const auto k = static_cast<std::size_t>(id - 1);
      if ((*seen)[k] != 0) r.fail(fmt::format("atom id {} is given twice (first on line {})", id, (*seen)[k]));
      (*seen)[k] = r.line();
      ++rows;
      ParticleSpec& p = out.particles[k];
      if (atoms) {
        const std::int64_t type = integer(r, w[1], "the atom type");
        if (type < 1 || type > *type_count)
          r.fail(fmt::format("atom type {} is not one of the header's {} atom types", type, *type_count));
        p.material = request.type_materials[static_cast<std::size_t>(type - 1)];
        const Material& m = materials[p.material];
        const double diameter = number(r, w[2], "the diameter (m)");
        const double density = number(r, w[3], "the density (kg/m^3)");
        // A polydisperse material's atom has its own diameter, within the material's range;
        // any other atom has the material's diameter.
        if (m.diameter_min_m) {
          if (!(diameter >= *m.diameter_min_m * (1.0 - 1e-9) && diameter <= *m.diameter_max_m * (1.0 + 1e-9))) {
            r.fail(fmt::format("atom {} (type {}) has diameter {} m, outside material {}'s diameter_min {} m to "
                               "diameter_max {} m (within a relative 1e-9)",
                               id, type, diameter, m.name, *m.diameter_min_m, *m.diameter_max_m));
          }
          p.diameter_m = std::clamp(diameter, *m.diameter_min_m, *m.diameter_max_m);
        } else if (!equal_within(diameter, m.diameter_m)) {
          r.fail(fmt::format("atom {} (type {}) has diameter {} m, material {} has {} m (they must agree within a "
                             "relative 1e-9)",
                             id, type, diameter, m.name, m.diameter_m));
        } else {
          p.diameter_m = m.diameter_m;
        }
        if (!equal_within(density, m.density_kg_per_m3)) {
          r.fail(fmt::format("atom {} (type {}) has density {} kg/m^3, material {} has {} kg/m^3 (they must agree "
                             "within a relative 1e-9)",
                             id, type, density, m.name, m.density_kg_per_m3));
        }
        p.position_m = Vec3{number(r, w[4], "x (m)"), number(r, w[5], "y (m)"), number(r, w[6], "z (m)")};
        out.lines[k] = r.line();
      } else {
        // Angular velocities (wx wy wz) are not read: dem's spheres are smooth and do not rotate.
        p.velocity_m_per_s =
            Vec3{number(r, w[1], "vx (m/s)"), number(r, w[2], "vy (m/s)"), number(r, w[3], "vz (m/s)")};
      }
    }
    if (seen != nullptr && rows != n) {
      r.fail_at(section_line, fmt::format("the {} section has {} lines, but the header says {} atoms (line {})", name,
                                          rows, n, atom_count_line));
    }
  }
  if (!atoms_seen) r.fail_file("no Atoms section");
  return out;
}

}  // namespace

std::optional<ParticleFileFormat> format_from_extension(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".csv") return ParticleFileFormat::csv;
  if (ext == ".data" || ext == ".lmp" || ext == ".dat") return ParticleFileFormat::lammps_data;
  return std::nullopt;
}

ParticleFileError::ParticleFileError(std::string file, std::size_t line, std::string reason)
    : std::runtime_error(line > 0 ? fmt::format("{}:{}: {}", file, line, reason) : fmt::format("{}: {}", file, reason)),
      line_(line),
      reason_(std::move(reason)) {}

ImportedParticles read_particle_file(const ParticleFileRequest& request, const std::vector<Material>& materials) {
  LineReader reader(request.path);
  return request.format == ParticleFileFormat::csv ? read_csv(reader, request, materials)
                                                   : read_lammps_data(reader, request, materials);
}

}  // namespace dem
