// Scene file (TOML) -> validated dem::Scene. See docs/scene.md for the schema.
//
// Steps: check the text against the limits (text_check.cpp, before toml11 sees it), parse it
// (toml11, tables kept in file order), apply the --set overrides to the document tree
// (overrides.cpp), check every key against the schema (unknown keys, tables that are not
// tables), then read and check every value into a Scene, section by section, while writing
// each default into the tree, and finally serialize the tree (in schema order) as the
// resolved scene (resolved_text.cpp). The schema is assembled here from the fragments each
// section reader declares beside its reading code (sections.hpp).
#include "dem/scene/scene_loader.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <sstream>
#include <system_error>

#include "dem/scene/initial_state.hpp"
#include "document.hpp"
#include "sections.hpp"

namespace dem {

namespace scene_reader {
namespace {

// Every key a scene may have, in the order of the resolved text.
const Schema& scene_schema() {
  static const Schema schema = [] {
    Entries top = {{"description", leaf()}};
    for (Entries (*fragment)() : {domain_schema, materials_schema, contact_schema, walls_schema, particles_schema,
                                  run_control_schema}) {
      for (Schema::Entry& e : fragment()) top.push_back(std::move(e));
    }
    return table(std::move(top));
  }();
  return schema;
}

void read_description(const SceneBuild& b) {
  if (!b.top.has("description")) return;
  const std::string description = req_string(b.top, "description");
  if (description.size() > kMaxDescriptionBytes) {
    b.top.fail("description",
               fmt::format("{} bytes; a description may have at most {} (it is stored with every output)",
                           description.size(), kMaxDescriptionBytes));
  }
}

// The sections in the order their checks depend on one another.
SceneBuild build_scene(Value& root, Reporter& rep) {
  SceneBuild b(rep, root);
  read_description(b);
  read_domain(b);
  read_materials(b);
  read_contact(b);
  read_walls(b);
  read_particles(b);
  read_integrator(b);
  read_neighbor(b);
  read_run(b);
  read_output(b);
  // The resolved scene names the particle file by its absolute path (a resumed run reads it
  // from any folder).
  if (b.from_file) b.top.table("particles")->v->as_table()["from_file"] = Value(b.from_file_path);
  return b;
}

}  // namespace

// The text of the scene file at `path`. Only a regular file is read, so that a directory,
// a FIFO or a device such as /dev/zero is refused instead of blocking or reading forever:
// the file is opened without blocking (a FIFO without a writer would block) and examined
// through the open descriptor. At most kMaxSceneBytes are read.
std::string read_scene_text(const std::string& path) {
  const auto reason_of = [](int error) { return std::error_code(error, std::generic_category()).message(); };
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) throw SceneError(path, "", fmt::format("cannot open file: {}", reason_of(errno)));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};

  struct stat info {};
  if (::fstat(fd, &info) != 0)
    throw SceneError(path, "", fmt::format("cannot read file: {}", reason_of(errno)));
  if (S_ISDIR(info.st_mode)) throw SceneError(path, "", "cannot open file (it is a directory)");
  if (!S_ISREG(info.st_mode)) {
    const char* kind = S_ISFIFO(info.st_mode)   ? "a FIFO"
                       : S_ISCHR(info.st_mode)  ? "a character device"
                       : S_ISBLK(info.st_mode)  ? "a block device"
                       : S_ISSOCK(info.st_mode) ? "a socket"
                                                : "not a regular file";
    throw SceneError(path, "", fmt::format("cannot read file ({}); a scene must be a regular file", kind));
  }
  const SceneError too_large(
      path, "",
      fmt::format("the file is larger than {} bytes ({} MiB), the most a scene may have", kMaxSceneBytes,
                  kMaxSceneBytes >> 20));
  if (static_cast<std::uintmax_t>(info.st_size) > kMaxSceneBytes) throw too_large;

  // Read to the end (a file may grow while it is read), one chunk past the limit at most.
  std::string text;
  std::vector<char> chunk(std::size_t{1} << 16);
  while (text.size() <= kMaxSceneBytes) {
    const ::ssize_t got = ::read(fd, chunk.data(), chunk.size());
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) throw SceneError(path, "", fmt::format("cannot read file: {}", reason_of(errno)));
    if (got == 0) return text;
    text.append(chunk.data(), static_cast<std::size_t>(got));
  }
  throw too_large;
}

}  // namespace scene_reader

// ------------------------------------------------------------------------------------------

Scene load_scene_text(const std::string& toml_text, const std::string& display_name,
                      const std::vector<std::string>& overrides) {
  using namespace scene_reader;
  Reporter rep(display_name);
  check_text(toml_text, display_name);
  Value root;
  try {
    std::istringstream in(toml_text);
    root = parse_toml(in, display_name);
  } catch (const toml::exception& e) {
    throw SceneError(display_name, "", fmt::format("TOML syntax error: {}", readable_toml_message(e.what())),
                     static_cast<unsigned>(e.location().line()));
  } catch (const std::exception& e) {
    throw SceneError(display_name, "", fmt::format("cannot read TOML: {}", readable_toml_message(e.what())));
  }
  if (!root.is_table()) throw SceneError(display_name, "", "the scene is not a TOML table");

  const Schema& schema = scene_schema();
  for (const std::string& o : overrides) apply_override(root, o, rep, schema);
  check_structure(root, schema, "", rep);

  SceneBuild built = build_scene(root, rep);
  Scene& scene = built.scene;
  scene.source_path = display_name;
  scene.overridden_keys.assign(rep.set_keys().begin(), rep.set_keys().end());
  scene.resolved_toml = resolved_text(root, schema, built.comments);
  // Without particles.from_run the initial state is complete here.
  if (!scene.initial_state_path) select_nearest_agglomerate(scene);
  return std::move(scene);
}

Scene load_scene_file(const std::string& path, const std::vector<std::string>& overrides) {
  Scene scene = load_scene_text(scene_reader::read_scene_text(path), path, overrides);
  if (scene.initial_state_path) {
    import_initial_state(scene, *scene.initial_state_path);
    select_nearest_agglomerate(scene);
  }
  return scene;
}

}  // namespace dem
