// `dem export RUN.h5 --format extxyz|lammps-dump|xdmf [--every K] [--out FILE]`: a run's
// snapshots for OVITO, VMD, ase and LAMMPS (extended XYZ, LAMMPS text dump), or the
// ParaView sidecar regenerated (docs/visualisation.md).
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fmt/format.h>
#include <optional>
#include <stdexcept>

#include "commands.hpp"
#include "dem/io/run_writer.hpp"
#include "dem/io/snapshot_file.hpp"
#include "dem/io/xdmf.hpp"
#include "dem/scene/scene_loader.hpp"

namespace dem {
namespace {

namespace fs = std::filesystem;

// The box written with each frame: x and y the periodic lengths, z from the lowest particle
// bottom (or 0, the wall's mean height, if none is lower) to the top wall (or the highest
// particle top, if the scene has no top wall).
struct Box {
  double x_length = 0.0, y_length = 0.0, z_low = 0.0, z_high = 0.0;
};

Box box_of(const Scene& scene, const SnapshotData& s) {
  Box box{scene.x_length_m, scene.y_length_m, 0.0, 0.0};
  double top = 0.0;
  for (std::size_t k = 0; k < s.position_m.size(); ++k) {
    const double d = s.diameter_m.empty() ? scene.materials.at(static_cast<std::size_t>(s.type[k])).diameter_m
                                          : s.diameter_m[k];
    box.z_low = std::min(box.z_low, s.position_m[k].z - 0.5 * d);
    top = std::max(top, s.position_m[k].z + 0.5 * d);
  }
  box.z_high = scene.top_wall ? std::max(scene.top_wall->z_m, top) : top;
  return box;
}

// ase reads `species` as chemical symbols: material k is written as the element of atomic
// number k + 1 (H, He, Li, ...); the `material` column has the scene's name for it.
const char* stand_in_element(std::int32_t material) {
  static constexpr const char* kElements[] = {"H",  "He", "Li", "Be", "B",  "C",  "N",  "O",  "F",  "Ne",
                                              "Na", "Mg", "Al", "Si", "P",  "S",  "Cl", "Ar", "K",  "Ca"};
  constexpr std::int32_t count = sizeof kElements / sizeof kElements[0];
  return material >= 0 && material < count ? kElements[material] : "X";
}

// Numbers are written in the shortest form that reads back to the same double: exact.
void write_extxyz_frame(std::FILE* out, const Scene& scene, const SnapshotData& s, const std::string& name,
                        bool full) {
  const Box b = box_of(scene, s);
  const bool rotates = !s.angular_velocity_rad_per_s.empty();
  fmt::print(out, "{}\n", s.position_m.size());
  fmt::print(out,
             "Lattice=\"{} 0 0 0 {} 0 0 0 {}\" Origin=\"0 0 {}\" Properties=species:S:1:pos:R:3:velocity:R:3{}{}"
             ":type:I:1:material:S:1:id:I:1 Time={} pbc=\"T T F\" snapshot={}\n",
             b.x_length, b.y_length, b.z_high - b.z_low, b.z_low,
             full ? ":diameter:R:1:radius:R:1:kinetic_energy:R:1:bond_count:I:1" : "",
             rotates ? ":angular_velocity:R:3" : "", s.t_s, name);
  for (std::size_t k = 0; k < s.position_m.size(); ++k) {
    const Vec3& x = s.position_m[k];
    const Vec3& v = s.velocity_m_per_s[k];
    fmt::print(out, "{} {} {} {} {} {} {}", stand_in_element(s.type[k]), x.x, x.y, x.z, v.x, v.y, v.z);
    if (full)
      fmt::print(out, " {} {} {} {}", s.diameter_m[k], 0.5 * s.diameter_m[k], s.kinetic_energy_j[k], s.bond_count[k]);
    if (rotates) {
      const Vec3& w = s.angular_velocity_rad_per_s[k];
      fmt::print(out, " {} {} {}", w.x, w.y, w.z);
    }
    fmt::print(out, " {} {} {}\n", s.type[k], scene.materials[static_cast<std::size_t>(s.type[k])].name, k);
  }
}

// LAMMPS ids are 1-based and types positive: id = particle id + 1, type = material + 1.
// TIMESTEP is the snapshot's index in the file; ITEM: TIME gives its time in s.
void write_lammps_frame(std::FILE* out, const Scene& scene, const SnapshotData& s, const std::string& name,
                        bool full) {
  const Box b = box_of(scene, s);
  fmt::print(out, "ITEM: TIME\n{}\nITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{}\n", s.t_s, std::stoull(name),
             s.position_m.size());
  fmt::print(out, "ITEM: BOX BOUNDS pp pp ff\n0 {}\n0 {}\n{} {}\n", b.x_length, b.y_length, b.z_low, b.z_high);
  const bool rotates = !s.angular_velocity_rad_per_s.empty();
  // omegax omegay omegaz: LAMMPS' names for the angular velocity (atom style sphere).
  fmt::print(out, "ITEM: ATOMS id type x y z vx vy vz{}{}\n", full ? " radius diameter kinetic_energy bond_count" : "",
             rotates ? " omegax omegay omegaz" : "");
  for (std::size_t k = 0; k < s.position_m.size(); ++k) {
    const Vec3& x = s.position_m[k];
    const Vec3& v = s.velocity_m_per_s[k];
    fmt::print(out, "{} {} {} {} {} {} {} {}", k + 1, s.type[k] + 1, x.x, x.y, x.z, v.x, v.y, v.z);
    if (full)
      fmt::print(out, " {} {} {} {}", 0.5 * s.diameter_m[k], s.diameter_m[k], s.kinetic_energy_j[k], s.bond_count[k]);
    if (rotates) {
      const Vec3& w = s.angular_velocity_rad_per_s[k];
      fmt::print(out, " {} {} {}", w.x, w.y, w.z);
    }
    fmt::print(out, "\n");
  }
}

// A file written under a temporary name and renamed over the output only once complete.
class AtomicOutput {
 public:
  explicit AtomicOutput(std::string path) : path_(std::move(path)), temporary_(path_ + ".tmp") {
    file_ = std::fopen(temporary_.c_str(), "w");
    if (file_ == nullptr) throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
  }
  ~AtomicOutput() {
    if (file_ != nullptr) std::fclose(file_);
    if (!committed_) ::unlink(temporary_.c_str());
  }
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;
  std::FILE* get() const { return file_; }
  void commit() {
    const bool written = std::fflush(file_) == 0 && std::ferror(file_) == 0 && ::fsync(fileno(file_)) == 0;
    const int error = errno;
    const bool closed = std::fclose(file_) == 0;
    file_ = nullptr;
    if (!written || !closed) throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(error));
    if (std::rename(temporary_.c_str(), path_.c_str()) != 0)
      throw std::runtime_error("cannot write " + path_ + ": rename: " + std::strerror(errno));
    committed_ = true;
  }

 private:
  std::string path_, temporary_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

std::string default_output(const std::string& input, const std::string& format) {
  const char* extension = format == "extxyz" ? ".xyz" : format == "lammps-dump" ? ".lammpstrj" : ".xdmf";
  return fs::path(input).replace_extension(extension).string();
}

// The run file as a sidecar at `output` refers to it: relative to the sidecar's folder.
std::string reference_from(const std::string& output, const std::string& input) {
  std::error_code ec;
  const fs::path folder = fs::absolute(output, ec).parent_path();
  const fs::path relative = fs::relative(fs::absolute(input, ec), folder, ec);
  return ec || relative.empty() ? fs::absolute(input, ec).string() : relative.string();
}

}  // namespace

int export_command(const ExportRequest& request) {
  const std::string& input = request.input_path;
  auto refuse = [&](const std::string& problem) {
    std::fprintf(stderr, "dem export: %s\n", problem.c_str());
    return 2;
  };
  if (request.format != "extxyz" && request.format != "lammps-dump" && request.format != "xdmf")
    return refuse("--format " + request.format + ": expected extxyz, lammps-dump or xdmf");
  if (request.every < 1) return refuse("--every " + std::to_string(request.every) + ": expected an integer >= 1");
  const std::string output = request.output_path.empty() ? default_output(input, request.format) : request.output_path;
  std::error_code ec;
  if (fs::exists(output, ec) && fs::equivalent(output, input, ec))
    return refuse("--out " + output + " is the run file itself");

  // HDF5 can crash on a damaged file rather than report it: a first read in a child.
  if (fs::is_regular_file(input, ec)) {
    const std::optional<std::string> problem = read_problem_in_child(input, false);
    if (problem && problem->find("crashed HDF5") != std::string::npos)
      return refuse("cannot read " + input + ": " + *problem + " (the file is damaged)");
  }
  std::vector<SnapshotEntry> chosen;
  std::uint64_t n_particles = 0, in_file = 0;
  try {
    const SnapshotFile file(input);
    const SnapshotIndex index = file.index();
    in_file = index.entries.size();
    n_particles = index.n_particles;
    if (index.entries.empty())
      return refuse(input + ": no snapshots (the run had no output.snapshot_interval; docs/output.md)");
    for (std::size_t k = 0; k < index.entries.size(); k += static_cast<std::size_t>(request.every))
      chosen.push_back(index.entries[k]);

    if (request.format == "xdmf") {
      try {
        write_file_atomically(output, xdmf_text(reference_from(output, input), {n_particles, chosen}));
      } catch (const std::exception& e) {
        std::fprintf(stderr, "dem export: %s\n", e.what());
        return 1;
      }
    } else {
      const Scene scene = load_scene_text(file.scene_toml(), input + " (scene attribute)");
      const bool full = std::all_of(chosen.begin(), chosen.end(), [](const SnapshotEntry& e) { return e.full; });
      // Every snapshot is read and checked before the output is created.
      std::vector<SnapshotData> frames;
      for (const SnapshotEntry& e : chosen) {
        frames.push_back(file.read(e));
        for (const std::int32_t type : frames.back().type)
          if (type < 0 || static_cast<std::size_t>(type) >= scene.materials.size())
            return refuse(input + ": /snapshots/" + e.name + "/type holds " + std::to_string(type) +
                          ", not a material index of the scene");
      }
      try {
        AtomicOutput out(output);
        for (std::size_t k = 0; k < frames.size(); ++k) {
          if (request.format == "extxyz")
            write_extxyz_frame(out.get(), scene, frames[k], chosen[k].name, full);
          else
            write_lammps_frame(out.get(), scene, frames[k], chosen[k].name, full);
        }
        out.commit();
      } catch (const std::exception& e) {
        std::fprintf(stderr, "dem export: %s\n", e.what());
        return 1;
      }
    }
  } catch (const SnapshotFileError& e) {
    return refuse(e.what());
  } catch (const SceneError& e) {
    return refuse(e.what());
  }
  std::printf("dem export: %s -> %s (%s, %zu of %llu snapshots, %llu particles)\n", input.c_str(), output.c_str(),
              request.format.c_str(), chosen.size(), static_cast<unsigned long long>(in_file),
              static_cast<unsigned long long>(n_particles));
  return 0;
}

}  // namespace dem
