// Scene loading: the paper's scene, --set overrides, the resolved text, and every bad
// scene in tests/data/bad_scenes/ (each names the key its error must name).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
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

TEST_CASE("every scene in tests/data/bad_scenes is refused with the expected key") {
  const auto dir = source_dir() / "tests/data/bad_scenes";
  REQUIRE(std::filesystem::is_directory(dir));
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() == ".toml") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  CHECK(files.size() >= 25);
  for (const auto& path : files) {
    CAPTURE(path.string());
    std::ifstream in(path);
    std::string first_line, second_line;
    std::getline(in, first_line);
    std::getline(in, second_line);
    const std::string tag = "# expect-key:";
    REQUIRE(first_line.rfind(tag, 0) == 0);
    CHECK(second_line.rfind("# why:", 0) == 0);
    std::string expected = first_line.substr(tag.size());
    expected.erase(0, expected.find_first_not_of(' '));
    expected.erase(expected.find_last_not_of(" \r") + 1);
    bool threw = false;
    try {
      (void)dem::load_scene_file(path.string());
    } catch (const dem::SceneError& e) {
      threw = true;
      CAPTURE(e.what());
      CHECK(e.key() == expected);
      CHECK(e.file() == path.string());
    }
    CHECK(threw);
  }
}
