// Scene loading: the paper's scene, --set overrides, the resolved text, and every bad
// scene in tests/data/bad_scenes/ (each names the key its error must name).
#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "dem/scene/scene.hpp"
#include "dem/scene/scene_loader.hpp"

namespace {

std::filesystem::path source_dir() {
  if (const char* env = std::getenv("DEM_SOURCE_DIR"); env != nullptr && *env != '\0') return env;
#ifdef DEM_SOURCE_DIR
  return DEM_SOURCE_DIR;
#else
  return std::filesystem::current_path();
#endif
}

std::string paper_path() { return (source_dir() / "data/scenes/paper.toml").string(); }

bool rel_close(double a, double b, double rel) { return std::abs(a - b) <= rel * std::abs(b); }

std::size_t count_material(const dem::Scene& s, const std::string& name) {
  return static_cast<std::size_t>(
      std::count_if(s.particles.begin(), s.particles.end(),
                    [&](const dem::ParticleSpec& p) { return s.materials[p.material].name == name; }));
}

double paper_amplitude(double phi) {
  const double d = 1e-4, gamma = 0.25e-3, rho = 1500.0, f = 100.0;
  const double m = rho * std::numbers::pi * d * d * d / 6.0;
  return std::sqrt(phi * std::numbers::pi * d * d * gamma / m) / (2.0 * std::numbers::pi * f);
}

// Every field of two scenes except source_path and resolved_toml.
void check_same_scene(const dem::Scene& a, const dem::Scene& b) {
  CHECK(a.x_length_m == b.x_length_m);
  CHECK(a.y_length_m == b.y_length_m);
  CHECK(a.gravity_m_per_s2 == b.gravity_m_per_s2);
  REQUIRE(a.materials.size() == b.materials.size());
  for (std::size_t i = 0; i < a.materials.size(); ++i) {
    const auto& ma = a.materials[i];
    const auto& mb = b.materials[i];
    CHECK(ma.name == mb.name);
    CHECK(ma.diameter_m == mb.diameter_m);
    CHECK(ma.density_kg_per_m3 == mb.density_kg_per_m3);
    CHECK(ma.youngs_modulus_pa == mb.youngs_modulus_pa);
    CHECK(ma.poisson_ratio == mb.poisson_ratio);
    CHECK(ma.cohesive == mb.cohesive);
    CHECK(ma.surface_energy_j_per_m2 == mb.surface_energy_j_per_m2);
  }
  CHECK(a.linear.stiffness_n_per_m == b.linear.stiffness_n_per_m);
  CHECK(a.linear.restitution == b.linear.restitution);
  REQUIRE(a.jkr.has_value() == b.jkr.has_value());
  if (a.jkr) {
    CHECK(a.jkr->rupture == b.jkr->rupture);
    CHECK(a.jkr->damping == b.jkr->damping);
    CHECK(a.jkr->restitution == b.jkr->restitution);
    CHECK(a.jkr->modulus_mixing == b.jkr->modulus_mixing);
  }
  REQUIRE(a.bottom_wall.has_value() == b.bottom_wall.has_value());
  if (a.bottom_wall) CHECK(a.bottom_wall->stiffness_n_per_m == b.bottom_wall->stiffness_n_per_m);
  REQUIRE(a.vibration.has_value() == b.vibration.has_value());
  if (a.vibration) {
    CHECK(a.vibration->frequency_hz == b.vibration->frequency_hz);
    CHECK(a.vibration->amplitude_m == b.vibration->amplitude_m);
    CHECK(a.vibration->phase_rad == b.vibration->phase_rad);
    CHECK(a.vibration->offset_m == b.vibration->offset_m);
    CHECK(a.vibration->phi == b.vibration->phi);
  }
  REQUIRE(a.top_wall.has_value() == b.top_wall.has_value());
  if (a.top_wall) CHECK(a.top_wall->z_m == b.top_wall->z_m);
  REQUIRE(a.particles.size() == b.particles.size());
  bool same_particles = true;
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    same_particles = same_particles && a.particles[i].position_m == b.particles[i].position_m &&
                     a.particles[i].velocity_m_per_s == b.particles[i].velocity_m_per_s &&
                     a.particles[i].material == b.particles[i].material;
  }
  CHECK(same_particles);
  CHECK(a.integrator == b.integrator);
  CHECK(a.dt_s == b.dt_s);
  CHECK(a.skin_m == b.skin_m);
  CHECK(a.end_time_s == b.end_time_s);
  CHECK(a.series_interval_s == b.series_interval_s);
  CHECK(a.snapshot_interval_s == b.snapshot_interval_s);
}

// Reloads the resolved text: the same scene, and the same text again.
void check_round_trip(const dem::Scene& s) {
  const dem::Scene again = dem::load_scene_text(s.resolved_toml, "resolved.toml");
  check_same_scene(s, again);
  CHECK(again.resolved_toml == s.resolved_toml);
}

dem::SceneError error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    (void)dem::load_scene_text(text, "x.toml", overrides);
  } catch (const dem::SceneError& e) {
    return e;
  }
  FAIL("expected a SceneError");
  return dem::SceneError("", "", "");
}

// A small valid scene without cohesion: two particles from a list, no walls.
const char* kPairScene = R"(
[domain]
x_length = 1.0e-3
y_length = 1.0e-3

[materials.bed]
diameter = 1.0e-4
density = 1500.0

[contact.linear]
stiffness = 1500.0
restitution = 0.9

[[particles.list]]
position = [2.0e-4, 5.0e-4, 5.0e-4]
velocity = [1, 0.0, 0.0]
material = "bed"

[[particles.list]]
position = [4.0e-4, 5.0e-4, 5.0e-4]
material = "bed"

[run]
time = 2.0e-3
)";

}  // namespace

TEST_CASE("paper.toml loads with the paper's numbers and the documented defaults") {
  const dem::Scene s = dem::load_scene_file(paper_path());
  CHECK(s.source_path == paper_path());
  CHECK(s.x_length_m == doctest::Approx(1.6e-3));
  CHECK(s.y_length_m == doctest::Approx(1.6e-3));
  REQUIRE(s.gravity_m_per_s2.has_value());
  CHECK(*s.gravity_m_per_s2 == doctest::Approx(9.81));

  // Materials keep the file's order.
  REQUIRE(s.materials.size() == 2);
  CHECK(s.materials[0].name == "bed");
  CHECK(s.materials[1].name == "agglomerate");
  CHECK_FALSE(s.materials[0].cohesive);
  CHECK(s.materials[1].cohesive);
  CHECK(s.materials[1].surface_energy_j_per_m2 == doctest::Approx(0.25e-3));
  CHECK(s.materials[0].mass_kg() == doctest::Approx(7.8540e-10).epsilon(1e-4));
  REQUIRE(s.cohesive_material() != nullptr);
  CHECK(s.cohesive_material()->name == "agglomerate");
  CHECK(s.has_cohesion());

  CHECK(s.linear.stiffness_n_per_m == doctest::Approx(1540.9512));
  CHECK(s.linear.restitution == doctest::Approx(0.9));
  REQUIRE(s.jkr.has_value());
  CHECK(s.jkr->rupture == dem::RuptureCriterion::force_minimum);
  CHECK(s.jkr->damping == dem::JkrDamping::tsuji);
  CHECK(s.jkr->restitution == doctest::Approx(0.9));
  CHECK(s.jkr->modulus_mixing == dem::ModulusMixing::standard);

  REQUIRE(s.bottom_wall.has_value());
  CHECK(s.bottom_wall->stiffness_n_per_m == s.linear.stiffness_n_per_m);  // default
  REQUIRE(s.top_wall.has_value());
  CHECK(s.top_wall->z_m == doctest::Approx(0.2));

  REQUIRE(s.vibration.has_value());
  CHECK(s.vibration->frequency_hz == doctest::Approx(100.0));
  REQUIRE(s.vibration->phi.has_value());
  CHECK(*s.vibration->phi == doctest::Approx(17.0));
  CHECK(rel_close(s.vibration->amplitude_m, paper_amplitude(17.0), 1e-4));
  CHECK(rel_close(s.vibration->amplitude_m, 6.5623e-4, 1e-4));
  CHECK(s.vibration->phase_rad == 0.0);
  CHECK(s.vibration->offset_m == 0.0);

  REQUIRE(s.particles.size() == 4096);
  CHECK(count_material(s, "agglomerate") == 33);
  const std::size_t centre = 8 + 16 * (8 + 16 * 8);
  CHECK(s.materials[s.particles[centre].material].name == "agglomerate");
  CHECK(rel_close(s.particles[centre].position_m.x, 8.5e-4, 1e-15));
  CHECK(rel_close(s.particles[centre].position_m.y, 8.5e-4, 1e-15));
  CHECK(rel_close(s.particles[centre].position_m.z, 8.5e-4, 1e-15));
  double z_sum = 0.0;
  bool all_at_rest = true;
  for (const auto& p : s.particles) {
    z_sum += p.position_m.z;
    all_at_rest = all_at_rest && p.velocity_m_per_s == dem::Vec3{};
  }
  CHECK(rel_close(z_sum / static_cast<double>(s.particles.size()), 8.0e-4, 1e-12));
  CHECK(all_at_rest);
  // i fastest: particle 1 is one spacing along x, particle 16 one along y, 256 one along z.
  CHECK(s.particles[1].position_m.x == doctest::Approx(1.5e-4));
  CHECK(s.particles[16].position_m.y == doctest::Approx(1.5e-4));
  CHECK(s.particles[256].position_m.z == doctest::Approx(1.5e-4));
  CHECK(s.particles[16].position_m.x == doctest::Approx(0.5e-4));

  CHECK(s.integrator == dem::IntegratorKind::fixed);
  CHECK_FALSE(s.dt_s.has_value());
  CHECK(s.skin_m == doctest::Approx(1e-5));
  CHECK(s.end_time_s == doctest::Approx(0.01));
  CHECK(s.series_interval_s == doctest::Approx(1e-4));
  CHECK_FALSE(s.snapshot_interval_s.has_value());
}

TEST_CASE("defaults are filled in when the keys are absent") {
  const dem::Scene s = dem::load_scene_text(kPairScene, "pair.toml");
  CHECK_FALSE(s.gravity_m_per_s2.has_value());
  CHECK_FALSE(s.jkr.has_value());
  CHECK_FALSE(s.bottom_wall.has_value());
  CHECK_FALSE(s.top_wall.has_value());
  CHECK_FALSE(s.vibration.has_value());
  CHECK(s.cohesive_material() == nullptr);
  CHECK_FALSE(s.has_cohesion());
  REQUIRE(s.particles.size() == 2);
  CHECK(s.particles[0].velocity_m_per_s == dem::Vec3{1.0, 0.0, 0.0});  // integer accepted as a float
  CHECK(s.particles[1].velocity_m_per_s == dem::Vec3{});
  CHECK(s.skin_m == doctest::Approx(1e-5));
  CHECK(s.end_time_s == doctest::Approx(2e-3));
  CHECK(s.series_interval_s == doctest::Approx(2e-5));  // end_time / 100 without vibration
  CHECK(s.integrator == dem::IntegratorKind::fixed);
  CHECK(s.resolved_toml.find("kind = \"fixed\"") != std::string::npos);
  CHECK(s.resolved_toml.find("skin = 1e-05") != std::string::npos);
  CHECK(s.resolved_toml.find("series_interval = 2e-05") != std::string::npos);
  CHECK(s.resolved_toml.find("cohesive = false") != std::string::npos);
  check_round_trip(s);
}

TEST_CASE("materials keep their order of appearance; lattice and list particles combine") {
  const std::string text = std::string(kPairScene) + R"(
[materials.zinc]
diameter = 2.0e-4
density = 7000

[particles.lattice]
counts = [2, 3, 1]
spacing = 2.0e-4
origin = [1.0e-4, 1.0e-4, 3.0e-4]
material = "zinc"
)";
  const dem::Scene s = dem::load_scene_text(text, "mixed.toml");
  REQUIRE(s.materials.size() == 2);
  CHECK(s.materials[0].name == "bed");
  CHECK(s.materials[1].name == "zinc");
  REQUIRE(s.particles.size() == 8);  // 6 lattice particles first, then the 2 listed
  CHECK(s.particles[0].material == 1);
  CHECK(s.particles[1].position_m.x == doctest::Approx(3.0e-4));
  CHECK(s.particles[2].position_m.y == doctest::Approx(3.0e-4));
  CHECK(s.particles[6].material == 0);
  CHECK(s.particles[6].position_m.x == doctest::Approx(2.0e-4));
  CHECK(s.skin_m == doctest::Approx(1e-5));  // 0.1 * the smallest diameter in use
  check_round_trip(s);
}

TEST_CASE("quoted keys and escaped strings survive the resolved text") {
  const std::string text =
      "description = \"a \\\"quoted\\\" line\\nand tab\\t\"\n" + std::string(kPairScene) + R"(
[materials."fine powder"]
diameter = 1.0e-4
density = 1500.0
cohesive = true
youngs_modulus = 1e8
poisson_ratio = 0.3
surface_energy = 0.25e-3

[contact.jkr]
damping = "none"

[[particles.list]]
position = [6.0e-4, 5.0e-4, 5.0e-4]
velocity = [0, 0, -0.5]
material = "fine powder"
)";
  const dem::Scene s = dem::load_scene_text(text, "quoted.toml");
  REQUIRE(s.materials.size() == 2);
  CHECK(s.materials[1].name == "fine powder");
  REQUIRE(s.jkr.has_value());
  CHECK(s.jkr->damping == dem::JkrDamping::none);
  CHECK(s.resolved_toml.find("[materials.\"fine powder\"]") != std::string::npos);
  // With damping = "none" no JKR restitution is written (it would be refused on reload).
  CHECK(s.resolved_toml.find(
            "[contact.jkr]\nrupture = \"force_minimum\"\ndamping = \"none\"\nmodulus_mixing") !=
        std::string::npos);
  check_round_trip(s);
}

TEST_CASE("the agglomerate radius selects lattice neighbours") {
  SUBCASE("radius d: the centre and its 6 face neighbours") {
    const dem::Scene s = dem::load_scene_file(paper_path(), {"particles.agglomerate.radius=1e-4"});
    CHECK(count_material(s, "agglomerate") == 7);
  }
  SUBCASE("radius sqrt(2) d, exactly on a lattice distance, keeps the 12 edge neighbours") {
    const dem::Scene s =
        dem::load_scene_file(paper_path(), {"particles.agglomerate.radius=1.4142135623730951e-4"});
    CHECK(count_material(s, "agglomerate") == 19);
  }
}

TEST_CASE("--set overrides are applied before validation") {
  SUBCASE("run.periods") {
    const dem::Scene s = dem::load_scene_file(paper_path(), {"run.periods=0.05"});
    CHECK(s.end_time_s == doctest::Approx(5e-4));
    check_round_trip(s);
  }
  SUBCASE("vibration.phi changes the amplitude") {
    const dem::Scene s = dem::load_scene_file(paper_path(), {"vibration.phi=4"});
    REQUIRE(s.vibration.has_value());
    CHECK(*s.vibration->phi == 4.0);
    CHECK(rel_close(s.vibration->amplitude_m, paper_amplitude(4.0), 1e-12));
    check_round_trip(s);
  }
  SUBCASE("a bare word is a string; a later --set wins") {
    const dem::Scene s = dem::load_scene_file(
        paper_path(), {"integrator.kind=fixed", "integrator.dt=1e-8", "integrator.dt=3.17e-8"});
    CHECK(s.integrator == dem::IntegratorKind::fixed);
    REQUIRE(s.dt_s.has_value());
    CHECK(*s.dt_s == 3.17e-8);
    const dem::Scene quoted = dem::load_scene_file(paper_path(), {"contact.jkr.rupture=\"fixed_grip\""});
    CHECK(quoted.jkr->rupture == dem::RuptureCriterion::fixed_grip);
    check_round_trip(s);
  }
  SUBCASE("arrays") {
    const dem::Scene s = dem::load_scene_file(
        paper_path(), {"particles.lattice.counts=[8,8,8]", "particles.agglomerate.centre_index=[4, 4, 4]"});
    CHECK(s.particles.size() == 512);
    CHECK(count_material(s, "agglomerate") == 33);
    check_round_trip(s);
  }
  SUBCASE("a material property and a new table") {
    const dem::Scene s = dem::load_scene_file(
        paper_path(),
        {"materials.bed.diameter=2e-4", "output.snapshot_interval=1e-3", "walls.bottom.stiffness=3000"});
    CHECK(s.materials[0].diameter_m == 2e-4);
    CHECK(s.skin_m == 1e-5);  // given in the file
    REQUIRE(s.snapshot_interval_s.has_value());
    CHECK(*s.snapshot_interval_s == 1e-3);
    CHECK(s.bottom_wall->stiffness_n_per_m == 3000.0);
    check_round_trip(s);
  }
  SUBCASE("amplitude instead of phi, periods instead of time") {
    std::string text = kPairScene;
    text.replace(text.find("time = 2.0e-3"), 13, "periods = 2");
    const dem::Scene s = dem::load_scene_text(
        text, "pair.toml",
        {"walls.bottom.stiffness=1500", "vibration.frequency=50", "vibration.amplitude=2e-4"});
    REQUIRE(s.vibration.has_value());
    CHECK_FALSE(s.vibration->phi.has_value());
    CHECK(s.vibration->amplitude_m == 2e-4);
    CHECK(s.end_time_s == doctest::Approx(0.04));
    CHECK(s.series_interval_s == doctest::Approx(2e-4));  // period / 100
    check_round_trip(s);
  }
}

TEST_CASE("--set errors name the key") {
  SUBCASE("unknown key, with a suggestion") {
    const auto e = error_of(kPairScene, {"run.tme=1"});
    CHECK(e.key() == "run.tme");
    CHECK(e.file() == "x.toml (--set)");
    CHECK(std::string(e.what()).find("did you mean `run.time`?") != std::string::npos);
  }
  SUBCASE("unknown key below a value") {
    CHECK(error_of(kPairScene, {"domain.x_length.foo=1"}).key() == "domain.x_length.foo");
  }
  SUBCASE("unknown table") { CHECK(error_of(kPairScene, {"nothing.here=1"}).key() == "nothing.here"); }
  SUBCASE("no '='") {
    const auto e = error_of(kPairScene, {"run.time"});
    CHECK(e.key().empty());
    CHECK(e.reason().find("malformed") != std::string::npos);
  }
  SUBCASE("a value that is not TOML and not a bare word") {
    CHECK(error_of(kPairScene, {"run.time=1e-3 s"}).key() == "run.time");
    CHECK(error_of(kPairScene, {"run.time="}).key() == "run.time");
  }
  SUBCASE("entries of [[particles.list]]") {
    const auto e = error_of(kPairScene, {"particles.list.position=[0,0,0]"});
    CHECK(e.key() == "particles.list.position");
    CHECK(e.reason().find("cannot be set") != std::string::npos);
  }
  SUBCASE("a bad value from --set is reported as --set, without a line") {
    const auto e = error_of(kPairScene, {"materials.bed.diameter=-1e-4"});
    CHECK(e.key() == "materials.bed.diameter");
    CHECK(e.line() == 0);
    CHECK(std::string(e.what()) ==
          "x.toml (--set): materials.bed.diameter: expected a positive length in m, got -0.0001");
  }
  SUBCASE("amplitude set on a scene with phi") {
    try {
      (void)dem::load_scene_file(paper_path(), {"vibration.amplitude=1e-4"});
      FAIL("expected a SceneError");
    } catch (const dem::SceneError& e) {
      CHECK(e.key() == "vibration.amplitude");
      CHECK(e.reason().find("vibration.phi") != std::string::npos);
    }
  }
  SUBCASE("adaptive settings with the fixed step are refused") {
    const auto e = error_of(kPairScene, {"integrator.tolerance=1e-6"});
    CHECK(e.key() == "integrator.tolerance");
    CHECK(e.reason().find("multirate") != std::string::npos);
  }
  SUBCASE("a tolerance out of range is refused") {
    const auto e = error_of(kPairScene, {"integrator.kind=multirate", "integrator.tolerance=2"});
    CHECK(e.key() == "integrator.tolerance");
  }
}

TEST_CASE("the resolved text round-trips") {
  const dem::Scene s = dem::load_scene_file(paper_path());
  check_round_trip(s);
  // phi is kept; the amplitude appears only as a comment.
  CHECK(s.resolved_toml.find("phi = 17.0") != std::string::npos);
  CHECK(s.resolved_toml.find("\namplitude") == std::string::npos);
  CHECK(s.resolved_toml.find("derived amplitude") != std::string::npos);
  // The lattice stays a lattice.
  CHECK(s.resolved_toml.find("[particles.lattice]") != std::string::npos);
  CHECK(s.resolved_toml.find("[[particles.list]]") == std::string::npos);
  // Defaults written out.
  CHECK(s.resolved_toml.find("[walls.bottom]\nstiffness = 1540.9512") != std::string::npos);

  const dem::Scene listed = dem::load_scene_text(kPairScene, "pair.toml");
  CHECK(listed.resolved_toml.find("[[particles.list]]") != std::string::npos);
  check_round_trip(listed);
}

TEST_CASE("error messages: file, line, key, reason") {
  const std::string text =
      std::string(kPairScene)
          .replace(std::string(kPairScene).find("diameter = 1.0e-4"), 17, "diameter = -1.0e-4");
  const auto e = error_of(text);
  CHECK(e.file() == "x.toml");
  CHECK(e.key() == "materials.bed.diameter");
  CHECK(e.line() == 7);
  CHECK(std::string(e.what()) ==
        "x.toml:7: materials.bed.diameter: expected a positive length in m, got -0.0001");

  SUBCASE("wrong type") {
    const std::string t =
        std::string(kPairScene).replace(std::string(kPairScene).find("1.0e-4"), 6, "\"1e-4\"");
    CHECK(error_of(t).reason().find("expected a number (m), got a string") == 0);
  }
  SUBCASE("missing file") {
    try {
      (void)dem::load_scene_file((source_dir() / "no/such/scene.toml").string());
      FAIL("expected a SceneError");
    } catch (const dem::SceneError& err) {
      CHECK(err.key().empty());
      CHECK(err.reason() == "cannot open file: No such file or directory");
    }
  }
  SUBCASE("TOML syntax error keeps toml11's line and column") {
    const auto err = error_of("[domain]\nx_length = = 1\n");
    CHECK(err.key().empty());
    CHECK(err.line() == 2);
    CHECK(err.reason().find(" 2 | x_length = = 1") != std::string::npos);
  }
}

namespace {

// ------------------------------------------------------------------------------------------
// The files of tests/data/bad_scenes and tests/data/hostile: each begins with
// "# expect-key: KEY" (KEY empty when no key applies) and "# why: ...".

struct RefusedFile {
  std::filesystem::path path;
  std::string expected_key;
  std::string body;  // the text after the two header lines
};

std::string read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The text up to the next '\n' (without a '\r' before it), removed from `text`.
std::string take_line(std::string& text) {
  const std::size_t end = std::min(text.find('\n'), text.size());
  std::string line = text.substr(0, end);
  text.erase(0, std::min(end + 1, text.size()));
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return line;
}

std::vector<RefusedFile> refused_files(const std::string& folder) {
  const auto dir = source_dir() / "tests/data" / folder;
  REQUIRE(std::filesystem::is_directory(dir));
  std::vector<RefusedFile> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    CAPTURE(entry.path().string());
    std::string text = read_bytes(entry.path());
    if (text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);  // a byte-order mark
    const std::string first_line = take_line(text);
    const std::string second_line = take_line(text);
    const std::string tag = "# expect-key:";
    REQUIRE(first_line.rfind(tag, 0) == 0);
    CHECK(second_line.rfind("# why:", 0) == 0);
    std::string expected = first_line.substr(tag.size());
    expected.erase(0, expected.find_first_not_of(' '));
    expected.erase(expected.find_last_not_of(' ') + 1);
    files.push_back({entry.path(), expected, text});
  }
  std::sort(files.begin(), files.end(),
            [](const RefusedFile& a, const RefusedFile& b) { return a.path < b.path; });
  return files;
}

// The parts of a dotted key as they may appear in the file: `particles.list[0].position`
// -> particles, list, position; `materials."a b"` -> materials, a b.
std::vector<std::string> key_parts(const std::string& key) {
  std::vector<std::string> parts;
  std::string part;
  bool quoted = false;
  for (std::size_t i = 0; i < key.size(); ++i) {
    const char c = key[i];
    if (c == '\\' && quoted && i + 1 < key.size()) {
      part += c;
      part += key[++i];
    } else if (c == '"') {
      quoted = !quoted;
    } else if (c == '.' && !quoted) {
      parts.push_back(part);
      part.clear();
    } else {
      part += c;
    }
  }
  parts.push_back(part);
  for (std::string& p : parts) {
    if (const auto bracket = p.find('['); bracket != std::string::npos) p.erase(bracket);
    if (p.size() > 3 && p.compare(p.size() - 3, 3, "...") == 0) p.erase(p.size() - 3);
  }
  return parts;
}

// Line `n` (1-based) of `text`.
std::string line_of(const std::string& text, unsigned n) {
  std::string rest = text;
  std::string line;
  for (unsigned i = 0; i < n && !rest.empty(); ++i) line = take_line(rest);
  return line;
}

// A second per file in an optimised build; sanitizers and unoptimised builds get ten.
#if defined(NDEBUG) && !defined(__SANITIZE_ADDRESS__)
constexpr double kSecondsPerFile = 1.0;
#else
constexpr double kSecondsPerFile = 10.0;
#endif

// Loads every file of `folder`: each must be refused with a SceneError naming the file and
// the expected key, quickly.
void check_refused(const std::string& folder, std::size_t at_least) {
  const std::vector<RefusedFile> files = refused_files(folder);
  CHECK(files.size() >= at_least);
  for (const RefusedFile& f : files) {
    CAPTURE(f.path.string());
    const auto start = std::chrono::steady_clock::now();
    bool threw = false;
    try {
      (void)dem::load_scene_file(f.path.string());
    } catch (const dem::SceneError& e) {
      threw = true;
      CAPTURE(e.what());
      CHECK(e.key() == f.expected_key);
      CHECK(e.file() == f.path.string());
      CHECK(std::string(e.what()).find('\r') == std::string::npos);
    }
    CHECK(threw);
    CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < kSecondsPerFile);
  }
}

// Where the key (or the table it belongs in) is in the file, the error names its line, and
// that line mentions a part of the key. Text and TOML errors (no key) always have a line.
// Returns how many files had their line checked.
std::size_t check_lines(const std::string& folder) {
  std::size_t checked = 0;
  for (const RefusedFile& f : refused_files(folder)) {
    CAPTURE(f.path.string());
    try {
      (void)dem::load_scene_file(f.path.string());
    } catch (const dem::SceneError& e) {
      CAPTURE(e.what());
      const std::string full_text = read_bytes(f.path);
      if (f.expected_key.empty()) {
        CHECK(e.line() > 0);
        ++checked;
        continue;
      }
      const std::vector<std::string> parts = key_parts(f.expected_key);
      const bool in_file = std::any_of(parts.begin(), parts.end(), [&](const std::string& p) {
        return f.body.find(p) != std::string::npos;
      });
      if (!in_file) continue;
      REQUIRE(e.line() > 0);
      const std::string line = line_of(full_text, e.line());
      CAPTURE(line);
      CHECK(std::any_of(parts.begin(), parts.end(),
                        [&](const std::string& p) { return line.find(p) != std::string::npos; }));
      ++checked;
    }
  }
  return checked;
}

}  // namespace

TEST_CASE("every scene in tests/data/bad_scenes is refused with the expected key") {
  check_refused("bad_scenes", 25);
}

TEST_CASE("every scene in tests/data/hostile is refused with the expected key, in time") {
  check_refused("hostile", 30);
}

TEST_CASE("errors name the line of the key, or of its table, wherever it is in the file") {
  // All but the files whose missing key is not in them (missing_run, missing_materials,
  // only_comments).
  CHECK(check_lines("bad_scenes") >= refused_files("bad_scenes").size() - 2);
  CHECK(check_lines("hostile") >= refused_files("hostile").size() - 1);
}

TEST_CASE("a byte-order mark and CRLF line ends are accepted; a lone CR is not") {
  const dem::Scene plain = dem::load_scene_text(kPairScene, "pair.toml");
  std::string crlf;
  for (const char c : std::string(kPairScene)) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  check_same_scene(plain, dem::load_scene_text("\xEF\xBB\xBF" + crlf, "pair.toml"));
  check_same_scene(plain, dem::load_scene_text("\xEF\xBB\xBF" + std::string(kPairScene), "pair.toml"));
  std::string lone_cr = kPairScene;
  lone_cr.at(lone_cr.find("\nx_length")) = '\r';  // after [domain], on line 2
  const auto lone = error_of(lone_cr);
  CHECK(lone.line() == 2);
  CHECK(lone.reason().find("carriage return") != std::string::npos);
}

TEST_CASE("text that is not a scene is refused at its line and column, before toml11 reads it") {
  CHECK(error_of("").key() == "domain");  // an empty text is an empty scene
  SUBCASE("a NUL byte") {
    const auto e = error_of(std::string("[domain]\nx_length = 1\0", 22) + "\n");
    CHECK(e.line() == 2);
    CHECK(e.reason() ==
          "column 13: control character U+0000 (NUL) in the text; TOML allows none but tab (a "
          "binary file?)");
  }
  SUBCASE("invalid UTF-8, and valid UTF-8 counted as one column per character") {
    const auto e = error_of("# é \xFF\n");
    CHECK(e.line() == 1);
    CHECK(e.reason().rfind("column 5: invalid UTF-8 (byte 0xFF)", 0) == 0);
  }
  SUBCASE("deep nesting and long dotted keys, but not inside strings or comments") {
    CHECK(error_of("a = " + std::string(17, '[') + std::string(17, ']') + "\n")
              .reason()
              .find("nested more than 16") != std::string::npos);
    CHECK(error_of("a = " + std::string(16, '[') + std::string(16, ']') + "\n").key() == "a");  // unknown key
    CHECK(error_of("a.b.c.d.e.f.g.h.i = 1\n").reason().find("more than 8 parts") != std::string::npos);
    CHECK(error_of("[a.b.c.d.e.f.g.h.i]\n").reason().find("more than 8 parts") != std::string::npos);
    CHECK(error_of("x = { a.b.c.d.e.f.g.h.i = 1 }\n").reason().find("more than 8 parts") !=
          std::string::npos);
    const std::string brackets(1000, '[');
    for (const std::string& quoted :
         {"\"" + brackets + "\"", "'" + brackets + "'", "\"\"\"" + brackets + "\"\"\"",
          "'''\n" + brackets + "\n'''", "\"\\\"" + brackets + "\""}) {
      CAPTURE(quoted);
      CHECK(error_of("description = " + quoted + " # " + brackets + "\n" + "a = 1\n").key() == "a");
    }
    // Dots in floats and in quoted keys are no key parts.
    CHECK(error_of("x = [1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5, 8.5, 9.5]\n").key() == "x");
    CHECK(error_of("\"a.b.c.d.e.f.g.h.i\" = 1\n").key() == "\"a.b.c.d.e.f.g.h.i\"");
  }
  SUBCASE("more than 128 values on a line") {
    std::string line = "a = [0";
    for (int i = 0; i < 200; ++i) line += ", 0";
    CHECK(error_of(line + "]\n").reason().find("more than 128 values on one line") != std::string::npos);
  }
  SUBCASE("more than 1 MiB") {
    const auto e = error_of(std::string(kPairScene) + "#" + std::string(std::size_t{1} << 20, 'x') + "\n");
    CHECK(e.key().empty());
    CHECK(e.reason().find("at most 1048576 bytes") != std::string::npos);
  }
  SUBCASE("a TOML error quoting a long line is shortened") {
    const auto e = error_of("description = \"" + std::string(100000, 'x') + "\" x\n");
    CHECK(e.line() == 1);
    CHECK(std::string(e.what()).size() < 2000);
  }
}

TEST_CASE("numbers that toml11 would silently change are refused, from the file and from --set") {
  const auto with = [](const std::string& from, const std::string& to) {
    std::string text = kPairScene;
    return text.replace(text.find(from), from.size(), to);
  };
  CHECK(error_of(with("density = 1500.0", "density = 1e400")).reason().find("too large for a double") !=
        std::string::npos);
  CHECK(error_of(with("density = 1500.0", "density = 1_0e-4_00")).reason().find("too small") !=
        std::string::npos);
  CHECK(error_of(with("density = 1500.0", "density = 4.9e-324")).reason().find("subnormal") !=
        std::string::npos);
  const auto e = error_of(kPairScene, {"particles.lattice.counts=[9223372036854775808, 1, 1]"});
  CHECK(e.key() == "particles.lattice.counts");
  CHECK(e.file() == "x.toml (--set)");
  CHECK(e.reason().find("out of range") != std::string::npos);
  CHECK(error_of(kPairScene, {"run.time=-1e400"}).reason().find("too large") != std::string::npos);
  CHECK(error_of(kPairScene, {"run.time=" + std::string(40, '[') + std::string(40, ']')})
            .reason()
            .find("nested more than 16") != std::string::npos);
  // Large but representable numbers are read as they are.
  CHECK(dem::load_scene_text(with("stiffness = 1500.0", "stiffness = 1.7976931348623157e308"), "x.toml")
            .linear.stiffness_n_per_m == std::numeric_limits<double>::max());
}

TEST_CASE(
    "only regular files are read: directories, FIFOs, devices, loops and unreadable files are refused") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("dem_test_scene_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto refusal = [](const fs::path& path) {
    try {
      (void)dem::load_scene_file(path.string());
    } catch (const dem::SceneError& e) {
      CHECK(e.file() == path.string());
      CHECK(e.key().empty());
      return e.reason();
    }
    FAIL("expected a SceneError for " << path);
    return std::string();
  };
  CHECK(refusal(dir) == "cannot open file (it is a directory)");
  CHECK(refusal("/dev/zero").find("a character device") != std::string::npos);  // would read forever

  const fs::path fifo = dir / "fifo.toml";  // would block without a writer
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  CHECK(refusal(fifo).find("a FIFO") != std::string::npos);

  const fs::path loop = dir / "loop.toml";
  fs::create_symlink(loop, loop);
  CHECK(refusal(loop).find("cannot open file: Too many levels of symbolic links") == 0);

  const fs::path large = dir / "large.toml";
  std::ofstream(large) << std::string(kPairScene) << '#' << std::string(std::size_t{2} << 20, 'x') << '\n';
  CHECK(refusal(large).find("larger than 1048576 bytes") != std::string::npos);

  const fs::path unreadable = dir / "unreadable.toml";
  std::ofstream(unreadable) << kPairScene;
  fs::permissions(unreadable, fs::perms::none);
  if (::access(unreadable.c_str(), R_OK) == 0) {
    MESSAGE("running with permission to read any file (root?): the unreadable case is skipped");
  } else {
    CHECK(refusal(unreadable) == "cannot open file: Permission denied");
  }

  const fs::path empty = dir / "empty.toml";
  std::ofstream{empty};
  try {
    (void)dem::load_scene_file(empty.string());
    FAIL("expected a SceneError");
  } catch (const dem::SceneError& e) {
    CHECK(e.key() == "domain");
  }
  fs::remove_all(dir);
}
