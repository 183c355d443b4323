// particles.from_run: a scene that starts from an earlier run's last checkpoint
// (dem/scene/initial_state.hpp). The earlier run is made by `dem run` (DEM_EXE), the new
// scene loaded in-process.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "dem/io/run_writer.hpp"
#include "dem/scene/initial_state.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "run_dem.hpp"

namespace fs = std::filesystem;
using dem::test::environment;
using dem::test::run_dem;
using dem::test::shell_quote;

namespace {

std::string paper() { return (fs::path(environment("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml").string(); }

// The 8 x 8 x 8 paper bed (wall, gravity, the 33-particle agglomerate), as in test_restart.
std::vector<std::string> small_bed(std::vector<std::string> extra) {
  std::vector<std::string> o = {"particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4", "domain.y_length=8e-4",
                                "particles.agglomerate.centre_index=[4,4,4]"};
  o.insert(o.end(), extra.begin(), extra.end());
  return o;
}

std::string as_args(const std::vector<std::string>& overrides) {
  std::string a;
  for (const std::string& o : overrides) a += " --set " + shell_quote(o);
  return a;
}

// The earlier run: the shaken small bed for 0.002 periods (the shock has broken bonds and
// left others in tension), its last checkpoint at the end.
fs::path earlier_run() {
  const fs::path out = dem::test::scratch_directory("initial_state") / "earlier.h5";
  if (!fs::exists(out)) {
    const auto r = run_dem("run " + shell_quote(paper()) + as_args(small_bed({"run.periods=0.002"})) + " --quiet --out " +
                           shell_quote(out.string()));
    REQUIRE_MESSAGE(r.status == 0, r.output);
  }
  return out;
}

}  // namespace

TEST_CASE("from_run takes every position, velocity and bond of the earlier run's last checkpoint, bit for bit") {
  const fs::path earlier = earlier_run();
  const dem::RunFile file = dem::read_run_file(earlier.string());
  REQUIRE(file.checkpoint);
  const dem::StateRecord& saved = file.checkpoint->system;
  const auto& id = saved.get<std::vector<std::uint32_t>>("id");
  const auto& position = saved.get<std::vector<dem::Vec3>>("position");
  const auto& velocity = saved.get<std::vector<dem::Vec3>>("velocity");
  const auto& bond_i = saved.get<std::vector<std::uint32_t>>("bond_i");
  const auto& bond_j = saved.get<std::vector<std::uint32_t>>("bond_j");
  const auto& bond_max = saved.get<std::vector<double>>("bond_max_overlap");
  REQUIRE(saved.real("time") > 0.0);

  // The new run: the same bed at rest on a wall that does not move, from the earlier state.
  const dem::Scene scene =
      dem::load_scene_file(paper(), small_bed({"vibration.phi=0", "particles.from_run=\"" + earlier.string() + "\""}));
  REQUIRE(scene.particles.size() == id.size());
  for (std::size_t k = 0; k < id.size(); ++k) {
    CHECK(scene.particles[id[k]].position_m == position[k]);
    CHECK(scene.particles[id[k]].velocity_m_per_s == velocity[k]);
  }
  const dem::System system(scene);
  CHECK(system.time() == 0.0);
  const auto bonds = system.bonds()->current_bonds();
  REQUIRE(bonds.size() == bond_i.size());
  std::size_t in_tension = 0;
  for (std::size_t k = 0; k < bonds.size(); ++k) {
    CHECK(bonds[k].i == bond_i[k]);
    CHECK(bonds[k].j == bond_j[k]);
    CHECK(bonds[k].bond.max_overlap_m == bond_max[k]);  // the loading history carried over
  }
  // Every bond is logged as formed at t = 0, with the overlap it has then; the ones in
  // tension (overlap < 0) would not have been found by touch: they are why bonds are carried.
  std::size_t formed_at_start = 0;
  for (const auto& e : system.bonds()->events()) {
    CHECK(e.time_s == 0.0);
    CHECK(e.kind == dem::graph::BondEventKind::formed);
    ++formed_at_start;
    in_tension += e.overlap_m < 0.0;
  }
  // No other pair was found touching at the join: every touching cohesive pair of the
  // earlier run's last state was bonded there.
  CHECK(formed_at_start == bonds.size());
  MESSAGE(bonds.size() << " bonds carried over (" << in_tension << " in tension), " << id.size()
                       << " particles, earlier run ended at t = " << saved.real("time") << " s");
}

TEST_CASE("from_run keeps a bond in tension, which a fresh start would not find") {
  // data/scenes/jkr_head_on.toml: pair A (particles 0, 1) sticks and oscillates undamped; at
  // t = 1e-4 s it is stretched, overlap -6.5e-10 m, between the rupture overlap -9.857e-10 m
  // and touch: bonded, but not touching.
  const std::string scene_path = (fs::path(environment("DEM_SOURCE_DIR")) / "data" / "scenes" / "jkr_head_on.toml").string();
  const fs::path earlier = dem::test::scratch_directory("initial_state") / "head_on.h5";
  const auto r = run_dem("run " + shell_quote(scene_path) + " --set run.time=1e-4 --quiet --out " + shell_quote(earlier.string()));
  REQUIRE_MESSAGE(r.status == 0, r.output);
  const dem::Scene scene = dem::load_scene_file(scene_path, {"particles.from_run=\"" + earlier.string() + "\""});
  const dem::System system(scene);
  REQUIRE(system.bonds()->bonded(0, 1));
  REQUIRE(system.bonds()->events().size() == 1);
  const auto& e = system.bonds()->events().front();
  CHECK(e.time_s == 0.0);
  CHECK(e.overlap_m < 0.0);
  CHECK(e.overlap_m > -9.857e-10);  // above the rupture overlap: it stays a bond
  MESSAGE("pair (0, 1) carried over at overlap " << e.overlap_m << " m");
  // The same state as a fresh scene (positions and velocities only) has no bond: the pair
  // does not touch.
  dem::Scene fresh = scene;
  fresh.initial_bonds.clear();
  const dem::System without(fresh);
  CHECK_FALSE(without.bonds()->bonded(0, 1));
}

TEST_CASE("from_run: a file that cannot serve is refused with the key, in-process and through dem run (exit 2, no file)") {
  const fs::path earlier = earlier_run();
  auto refused = [&](const std::vector<std::string>& overrides, const std::string& expected) {
    CAPTURE(expected);
    try {
      dem::load_scene_file(paper(), overrides);
      FAIL("not refused");
    } catch (const dem::SceneError& e) {
      CHECK(e.key() == "particles.from_run");
      CHECK(std::string(e.what()).find(expected) != std::string::npos);
    }
  };
  refused(small_bed({"particles.from_run=\"/nonexistent/earlier.h5\""}), "/nonexistent/earlier.h5: cannot take the initial state");
  refused(small_bed({"particles.from_run=\"" + paper() + "\""}), "not an HDF5 file");
  // The paper's full bed has 4096 + 0 particles, the earlier run 512.
  refused({"particles.from_run=\"" + earlier.string() + "\""}, "holds 512 particles, this scene 4096");
  // The earlier bed's bonds have nowhere to go in a bed without cohesion.
  try {
    dem::Scene no_cohesion = dem::load_scene_file(
        (fs::path(environment("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper_no_cohesion.toml").string(),
        {"particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4", "domain.y_length=8e-4"});
    dem::import_initial_state(no_cohesion, earlier.string());
    FAIL("not refused");
  } catch (const dem::SceneError& e) {
    CHECK(e.key() == "particles.from_run");
    CHECK(std::string(e.what()).find("which are not both cohesive in this scene") != std::string::npos);
  }
  refused(small_bed({"particles.from_run=\"\""}), "expected the path of an earlier run's HDF5 file");

  const fs::path out = dem::test::scratch_directory("initial_state") / "refused.h5";
  fs::remove(out);
  const auto r = run_dem("run " + shell_quote(paper()) + " --set 'particles.from_run=\"/nonexistent/earlier.h5\"' --quiet --out " +
                         shell_quote(out.string()));
  CHECK(r.status == 2);
  CHECK(r.output.find("particles.from_run") != std::string::npos);
  CHECK_FALSE(fs::exists(out));
}

TEST_CASE("a run started from an earlier run's state resumes bit for bit like any other") {
  // The resumed run reads its scene from the file (the import is not repeated) and its state
  // from the checkpoint: N = N/2 + N/2 as in test_restart.
  const std::string scene_path = (fs::path(environment("DEM_SOURCE_DIR")) / "data" / "scenes" / "jkr_head_on.toml").string();
  const fs::path dir = dem::test::scratch_directory("initial_state");
  const fs::path earlier = dir / "head_on_for_resume.h5", full = dir / "from_full.h5", split = dir / "from_split.h5";
  REQUIRE(run_dem("run " + shell_quote(scene_path) + " --set run.time=1e-4 --quiet --out " + shell_quote(earlier.string())).status == 0);
  const std::string from = " --set " + shell_quote("particles.from_run=\"" + earlier.string() + "\"");
  REQUIRE(run_dem("run " + shell_quote(scene_path) + from + " --set run.time=4e-5 --quiet --out " + shell_quote(full.string())).status == 0);
  REQUIRE(run_dem("run " + shell_quote(scene_path) + from + " --set run.time=2e-5 --quiet --out " + shell_quote(split.string())).status == 0);
  const auto resumed = run_dem("run --resume " + shell_quote(split.string()) + " --set run.time=4e-5 --quiet");
  REQUIRE_MESSAGE(resumed.status == 0, resumed.output);
  const dem::RunFile a = dem::read_run_file(full.string()), b = dem::read_run_file(split.string());
  REQUIRE(a.checkpoint);
  REQUIRE(b.checkpoint);
  CHECK(a.checkpoint->system.get<std::vector<dem::Vec3>>("position") == b.checkpoint->system.get<std::vector<dem::Vec3>>("position"));
  CHECK(a.checkpoint->system.get<std::vector<dem::Vec3>>("velocity") == b.checkpoint->system.get<std::vector<dem::Vec3>>("velocity"));
  CHECK(a.checkpoint->system.real("time") == b.checkpoint->system.real("time"));
  REQUIRE(a.events.size() == b.events.size());
  for (std::size_t k = 0; k < a.events.size(); ++k) {
    CHECK(a.events[k].time_s == b.events[k].time_s);
    CHECK(a.events[k].overlap_m == b.events[k].overlap_m);
  }
}

TEST_CASE("a damaged earlier file is refused with a message (from_run and --resume)") {
  // The run file cut at several lengths (a full disk, a kill of its writer) and with its
  // metadata overwritten at several offsets. Each is read first in a child process
  // (read_problem_in_child: HDF5 may crash on a damaged file instead of reporting it; none of
  // these makes it crash, so that path is not exercised here) and refused: exit status 2.
  const fs::path earlier = earlier_run();
  const fs::path dir = dem::test::scratch_directory("initial_state");
  const auto size = fs::file_size(earlier);
  std::vector<fs::path> damaged;
  for (const double fraction : {0.1, 0.3, 0.5, 0.7, 0.9, 0.99}) {
    const fs::path cut = dir / ("cut_" + std::to_string(static_cast<int>(fraction * 100)) + ".h5");
    fs::copy_file(earlier, cut, fs::copy_options::overwrite_existing);
    fs::resize_file(cut, static_cast<std::uintmax_t>(fraction * static_cast<double>(size)));
    damaged.push_back(cut);
  }
  // 256 bytes of 0xff over the root group, its attributes and /series (measured: each of
  // these offsets makes the read fail; overwritten raw data further on goes unnoticed, as
  // HDF5 1.10 keeps no checksums of raw data).
  for (const long offset : {512L, 1024L, 2048L, 8192L}) {
    const fs::path hit = dir / ("overwritten_" + std::to_string(offset) + ".h5");
    fs::copy_file(earlier, hit, fs::copy_options::overwrite_existing);
    std::FILE* f = std::fopen(hit.c_str(), "r+b");
    REQUIRE(f != nullptr);
    std::fseek(f, offset, SEEK_SET);
    const std::vector<unsigned char> junk(256, 0xff);
    REQUIRE(std::fwrite(junk.data(), 1, junk.size(), f) == junk.size());
    std::fclose(f);
    damaged.push_back(hit);
  }
  for (const fs::path& file : damaged) {
    CAPTURE(file.string());
    try {
      dem::load_scene_file(paper(), small_bed({"particles.from_run=\"" + file.string() + "\""}));
      FAIL("a damaged file was taken as an initial state");
    } catch (const dem::SceneError& e) {
      CHECK(e.key() == "particles.from_run");
      CHECK(std::string(e.what()).find("cannot take the initial state") != std::string::npos);
    }
    const auto resumed = run_dem("run --resume " + shell_quote(file.string()) + " --quiet");
    CAPTURE(resumed.output);
    CHECK(resumed.status == 2);
    CHECK(resumed.output.find("cannot resume") != std::string::npos);
  }
  MESSAGE(damaged.size() << " damaged files refused as initial states and by --resume");
}
