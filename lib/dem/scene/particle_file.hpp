#pragma once
// Particles imported from a file (the scene key particles.from_file, docs/scene.md): a CSV
// table with a header naming its columns, or a LAMMPS data file of atom style sphere (as
// LAMMPS's write_data writes it, units si). The reader checks the file's own structure
// (numbers, columns, counts, ids, types, the materials' diameter and density; an atom of a
// polydisperse material keeps its own diameter, within the material's range); the scene
// loader checks the particles against the scene (box, walls, limits).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/scene/scene.hpp"

namespace dem {

enum class ParticleFileFormat { csv, lammps_data };

// The format a file name implies: .csv -> csv; .data, .lmp, .dat -> lammps_data; otherwise none.
std::optional<ParticleFileFormat> format_from_extension(const std::string& path);

// A problem in a particle file: what() reads "file:line: reason" ("file: reason" without a line).
class ParticleFileError : public std::runtime_error {
 public:
  ParticleFileError(std::string file, std::size_t line, std::string reason);
  std::size_t line() const { return line_; }  // 1-based, 0 if no line applies
  const std::string& reason() const { return reason_; }

 private:
  std::size_t line_ = 0;
  std::string reason_;
};

struct ParticleFileRequest {
  std::string path;  // the file to read, as it is opened
  ParticleFileFormat format = ParticleFileFormat::csv;
  // LAMMPS: the material of atom type k is type_materials[k - 1] (index into the materials).
  std::vector<std::uint32_t> type_materials;
  std::size_t max_particles = 0;  // more is refused (at the line that exceeds it, or the header's count)
};

struct ImportedParticles {
  std::vector<ParticleSpec> particles;  // CSV: in row order; LAMMPS: in atom id order (id k -> k - 1)
  std::vector<std::size_t> lines;       // the line that gives each particle's position
  // LAMMPS: the box of the header (xlo xhi, ylo yhi), with the lines that give it.
  struct Extent {
    double lo = 0.0, hi = 0.0;
    std::size_t line = 0;
  };
  std::optional<Extent> x_box, y_box;
};

// Limits of a particle file (docs/scene.md, "Limits"): it is read line by line, so memory
// is that of the particles; a line longer than kMaxParticleFileLineBytes is refused.
inline constexpr std::uintmax_t kMaxParticleFileBytes = std::uintmax_t{4} << 30;  // 4 GiB
inline constexpr std::size_t kMaxParticleFileLineBytes = 4096;

// Throws ParticleFileError naming the file, the line and the reason.
ImportedParticles read_particle_file(const ParticleFileRequest& request, const std::vector<Material>& materials);

}  // namespace dem
