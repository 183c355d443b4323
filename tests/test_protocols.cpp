// The scene choices behind the study's initial-state protocols (docs/scene.md, "Initial-state
// protocols"): the rule that bonds every cohesive pair within the bond's range at t = 0,
// vibration.start = "rest", particles.agglomerate.select = "nearest" and
// particles.from_run_velocity = "zero".
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/io/run_writer.hpp"
#include "dem/periodic_box.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "run_dem.hpp"

namespace fs = std::filesystem;
using dem::test::environment;
using dem::test::run_dem;
using dem::test::shell_quote;

namespace {

std::string scene_file(const char* name) {
  return (fs::path(environment("DEM_SOURCE_DIR")) / "data" / "scenes" / name).string();
}

using Pairs = std::vector<std::pair<std::uint32_t, std::uint32_t>>;

// The bonds formed at t = 0, as (i, j) with i < j.
Pairs initial_bonds(const dem::System& system) {
  Pairs b;
  for (const auto& e : system.bonds()->events())
    if (e.time_s == 0.0 && e.kind == dem::graph::BondEventKind::formed) b.emplace_back(e.i, e.j);
  std::sort(b.begin(), b.end());
  return b;
}

// Two agglomerate particles of the paper's material, no gravity, no walls, at a given gap.
dem::Scene dimer_at_gap(double gap_m) {
  const std::string toml = fmt::format(R"(
[domain]
x_length = 2e-3
y_length = 2e-3
[materials.agglomerate]
diameter = 1.0e-4
density = 1500.0
youngs_modulus = 1.0e8
poisson_ratio = 0.3
cohesive = true
surface_energy = 0.25e-3
[contact.linear]
stiffness = 1540.9512
restitution = 0.9
[contact.jkr]
[[particles.list]]
position = [5e-4, 5e-4, 5e-4]
material = "agglomerate"
[[particles.list]]
position = [{:.17g}, 5e-4, 5e-4]
material = "agglomerate"
[run]
time = 1e-6
)",
                                       5e-4 + 1e-4 + gap_m);
  return dem::load_scene_text(toml, "<dimer>");
}

// The rupture overlap of two particles of the cohesive material `m`.
double jkr_rupture_overlap(const dem::Scene& scene, std::uint32_t m) {
  const dem::PairModel model = dem::pair_model(scene, m, m);
  REQUIRE(model.jkr);
  return dem::HertzJkr(*model.jkr).rupture_overlap();
}

}  // namespace

TEST_CASE("at t = 0 a cohesive pair within the bond's range starts bonded, one beyond it does not") {
  const double rupture = jkr_rupture_overlap(dimer_at_gap(0.0), 0);  // -9.857e-10 m (docs/physics.md)
  REQUIRE(rupture < 0.0);
  // Gaps on both sides of the range, 10 % from its edge (far above the 1e-16 m round-off
  // allowance of a touch), and overlaps; the edge is the rupture overlap itself.
  for (const double gap : {0.0, 1e-12, 0.5 * -rupture, 0.9 * -rupture, -1e-10, -2e-9}) {
    CAPTURE(gap);
    const dem::Scene scene = dimer_at_gap(gap);
    const dem::System system(scene);
    REQUIRE(system.bonds()->bond_count() == 1);
    const auto& e = system.bonds()->events().front();
    CHECK(e.kind == dem::graph::BondEventKind::formed);
    CHECK(e.time_s == 0.0);
    // The overlap the event records is the pair's: -gap to round-off of positions ~5e-4 m.
    CHECK(std::abs(e.overlap_m + gap) < 1e-18);
  }
  for (const double gap : {1.1 * -rupture, 2.0 * -rupture, 1e-6}) {
    CAPTURE(gap);
    const dem::System system(dimer_at_gap(gap));
    CHECK(system.bonds()->bond_count() == 0);
    CHECK(system.bonds()->event_count() == 0);
  }
}

TEST_CASE("the perturbed lattice keeps all 60 bonds of the agglomerate whatever the seed") {
  // The exact lattice: the 60 nearest-neighbour pairs of the 33 particles (6 x 1 + 12 x 2 +
  // 8 x 3 ... counted by the lattice: each particle within 2 d of the centre, pairs at r = d).
  const dem::Scene exact = dem::load_scene_file(scene_file("paper.toml"));
  const Pairs lattice_bonds = initial_bonds(dem::System(exact));
  REQUIRE(lattice_bonds.size() == 60);
  for (const int seed : {1, 2, 3, 7, 1234}) {
    CAPTURE(seed);
    // 1e-12 m: the study's perturbation. Without the rule about half of the pairs open a gap
    // and are found unbonded (30 of 60 for seed 1).
    const dem::Scene scene = dem::load_scene_file(
        scene_file("paper.toml"), {"particles.lattice.jitter=1e-12", fmt::format("particles.lattice.seed={}", seed)});
    const dem::System system(scene);
    CHECK(initial_bonds(system) == lattice_bonds);
    CHECK(system.bonds()->largest_cluster_size() == 33);
    // Some pair really is in tension (a gap), else the rule was not exercised.
    std::size_t in_tension = 0;
    for (const auto& e : system.bonds()->events()) in_tension += e.overlap_m < 0.0 ? 1 : 0;
    CHECK(in_tension > 10);
  }
  // A perturbation beyond the bond's range opens real gaps: those pairs are not bonded.
  const dem::Scene coarse = dem::load_scene_file(scene_file("paper.toml"), {"particles.lattice.jitter=2e-9"});
  const std::size_t coarse_bonds = initial_bonds(dem::System(coarse)).size();
  CHECK(coarse_bonds < 60);
  CHECK(coarse_bonds > 0);
}

TEST_CASE("vibration.start = \"rest\": the wall starts at rest at z = 0, its lowest point") {
  const dem::Scene scene = dem::load_scene_file(scene_file("paper.toml"), {"vibration.start=\"rest\"", "vibration.phi=5"});
  const auto& v = *scene.vibration;
  CHECK(v.phase_rad == doctest::Approx(-0.5 * std::numbers::pi).epsilon(1e-15));
  CHECK(v.offset_m == v.amplitude_m);
  const double omega = 2.0 * std::numbers::pi * v.frequency_hz;
  // z_w(0) = A + A sin(-pi/2) = 0 and dz_w/dt(0) = A omega cos(-pi/2) = 0, to round-off of A.
  CHECK(std::abs(v.offset_m + v.amplitude_m * std::sin(v.phase_rad)) < 1e-18);
  CHECK(std::abs(v.amplitude_m * omega * std::cos(v.phase_rad)) < 1e-15);
  // Its lowest point over a period is z = 0 (offset - A).
  CHECK(v.offset_m - v.amplitude_m == 0.0);
  // A phase or offset given with it is a contradiction, refused with the key.
  for (const char* extra : {"vibration.phase=1", "vibration.offset=0"}) {
    CAPTURE(extra);
    try {
      (void)dem::load_scene_file(scene_file("paper.toml"), {"vibration.start=\"rest\"", extra});
      FAIL("accepted");
    } catch (const dem::SceneError& e) {
      CHECK(std::string(extra).find(e.key()) == 0);
    }
  }
}

TEST_CASE("agglomerate.select = \"nearest\" picks the count particles nearest the centre particle") {
  // On the exact lattice the 33 nearest are the 33 within 2 d: the same set as the radius rule.
  const dem::Scene by_radius = dem::load_scene_file(scene_file("paper.toml"));
  const dem::Scene nearest = dem::load_scene_file(scene_file("paper.toml"), {"particles.agglomerate.select=\"nearest\""});
  REQUIRE(nearest.agglomerate_nearest);
  CHECK(nearest.agglomerate_nearest->count == 33);
  std::size_t same = 0, cohesive = 0;
  for (std::size_t i = 0; i < by_radius.particles.size(); ++i) {
    same += by_radius.particles[i].material == nearest.particles[i].material ? 1 : 0;
    cohesive += nearest.particles[i].material == 1 ? 1 : 0;
  }
  CHECK(same == by_radius.particles.size());
  CHECK(cohesive == 33);
  // count = 7: the centre particle (lattice index (8, 8, 8): id 8 + 16 (8 + 16 8) = 2184) and its six
  // neighbours at distance d.
  const dem::Scene seven = dem::load_scene_file(scene_file("paper.toml"),
                                                {"particles.agglomerate.select=\"nearest\"", "particles.agglomerate.count=7"});
  std::vector<std::uint32_t> ids;
  for (std::uint32_t i = 0; i < seven.particles.size(); ++i)
    if (seven.particles[i].material == 1) ids.push_back(i);
  const std::uint32_t c = 2184;
  CHECK(ids == std::vector<std::uint32_t>{c - 256, c - 16, c - 1, c, c + 1, c + 16, c + 256});
  // count without select = "nearest" is refused.
  CHECK_THROWS_AS(dem::load_scene_file(scene_file("paper.toml"), {"particles.agglomerate.count=7"}), dem::SceneError);
}

TEST_CASE("settled: a settled bed's state, the 33 nearest particles bonded where they touch, at rest") {
  // The 6 x 6 x 6 bed collapsed and settled for 8 ms, with restitution 0.3 so that it settles
  // within that time (with the paper's 0.9 it takes some 40 ms): a disordered state to check
  // the selection and the bonds on. Small and short so that it stays within the 60 s a run
  // may take under the sanitizers (1 s in Release).
  const std::vector<std::string> small = {"particles.lattice.counts=[6,6,6]", "domain.x_length=6e-4",
                                          "domain.y_length=6e-4"};
  const fs::path dir = dem::test::scratch_directory("protocols");
  const fs::path prepared = dir / "settled.h5";
  fs::remove(prepared);
  std::string args;
  for (const std::string& o : small) args += " --set " + shell_quote(o);
  const auto r = run_dem("run " + shell_quote(scene_file("settling.toml")) + args + " --set contact.linear.restitution=0.3 --set run.time=0.008 --quiet --out " +
                         shell_quote(prepared.string()));
  REQUIRE_MESSAGE(r.status == 0, r.output);
  std::vector<std::string> settled = {fmt::format("particles.from_run=\"{}\"", prepared.string()),
                                      "particles.from_run_velocity=\"zero\"", "particles.agglomerate.select=\"nearest\"",
                                      "vibration.start=\"rest\"", "particles.agglomerate.centre_index=[3,3,3]"};
  settled.insert(settled.end(), small.begin(), small.end());
  const dem::Scene scene = dem::load_scene_file(scene_file("paper.toml"), settled);
  // Every particle at rest; 33 cohesive; they are the 33 nearest the centre particle's new
  // position (lattice index (3, 3, 3): id 3 + 6 (3 + 6 3) = 129).
  std::vector<std::pair<double, std::uint32_t>> by_distance;
  const dem::Vec3 centre = scene.particles[129].position_m;
  CHECK(centre.z < 3.4e-4);  // it has moved down from the lattice's 3.5 d
  for (std::uint32_t i = 0; i < scene.particles.size(); ++i) {
    CHECK(dem::norm(scene.particles[i].velocity_m_per_s) == 0.0);
    by_distance.emplace_back(
        dem::norm(dem::minimum_image(scene.particles[i].position_m - centre, scene.x_length_m, scene.y_length_m)), i);
  }
  std::sort(by_distance.begin(), by_distance.end());
  for (std::size_t k = 0; k < by_distance.size(); ++k) {
    CAPTURE(k);
    CHECK((scene.particles[by_distance[k].second].material == 1) == (k < 33));
  }
  // The bonds at t = 0 are exactly the agglomerate pairs within the bond's range.
  const dem::System system(scene);
  const double rupture = jkr_rupture_overlap(scene, 1);
  Pairs expected;
  for (std::uint32_t i = 0; i < scene.particles.size(); ++i)
    for (std::uint32_t j = i + 1; j < scene.particles.size(); ++j) {
      if (scene.particles[i].material != 1 || scene.particles[j].material != 1) continue;
      const double r_ij = dem::norm(dem::minimum_image(scene.particles[i].position_m - scene.particles[j].position_m,
                                                       scene.x_length_m, scene.y_length_m));
      if (1e-4 - r_ij > rupture) expected.emplace_back(i, j);
    }
  CHECK(expected.size() > 10);  // a collapsed bed touches (18 pairs): not an empty comparison
  CHECK(initial_bonds(system) == expected);
  // dem run --resume of such a run: the agglomerate's members need the imported state again
  // (the checkpoint holds positions, not materials). Split at a sample, resumed, it equals the
  // uninterrupted run bit for bit: every event and the final positions and velocities.
  std::string run_args = " --set output.series_interval=1e-6 --set vibration.phi=5 --quiet";
  for (const std::string& o : settled) run_args += " --set " + shell_quote(o);
  const fs::path full = dir / "full.h5", split = dir / "split.h5";
  fs::remove(full);
  fs::remove(split);
  REQUIRE(run_dem("run " + shell_quote(scene_file("paper.toml")) + run_args + " --set run.periods=0.004 --out " +
                  shell_quote(full.string()))
              .status == 0);
  REQUIRE(run_dem("run " + shell_quote(scene_file("paper.toml")) + run_args + " --set run.periods=0.002 --out " +
                  shell_quote(split.string()))
              .status == 0);
  const auto resumed = run_dem("run --resume " + shell_quote(split.string()) + " --set run.periods=0.004 --quiet");
  REQUIRE_MESSAGE(resumed.status == 0, resumed.output);
  const dem::RunFile a = dem::read_run_file(full.string()), b = dem::read_run_file(split.string());
  REQUIRE(a.events.size() == b.events.size());
  CHECK(a.events.size() > expected.size());  // events after t = 0 as well
  for (std::size_t k = 0; k < a.events.size(); ++k) {
    CAPTURE(k);
    CHECK(a.events[k].time_s == b.events[k].time_s);
    CHECK(a.events[k].i == b.events[k].i);
    CHECK(a.events[k].j == b.events[k].j);
    CHECK(a.events[k].overlap_m == b.events[k].overlap_m);
  }
  REQUIRE(a.checkpoint);
  REQUIRE(b.checkpoint);
  const auto xa = a.checkpoint->system.get<std::vector<dem::Vec3>>("position");
  const auto xb = b.checkpoint->system.get<std::vector<dem::Vec3>>("position");
  const auto va = a.checkpoint->system.get<std::vector<dem::Vec3>>("velocity");
  const auto vb = b.checkpoint->system.get<std::vector<dem::Vec3>>("velocity");
  REQUIRE(xa.size() == xb.size());
  std::size_t differing = 0;
  for (std::size_t k = 0; k < xa.size(); ++k)
    differing += (xa[k].x != xb[k].x || xa[k].y != xb[k].y || xa[k].z != xb[k].z || va[k].x != vb[k].x ||
                  va[k].y != vb[k].y || va[k].z != vb[k].z)
                     ? 1
                     : 0;
  CHECK(differing == 0);

  // from_run_velocity without from_run is refused with its key.
  try {
    (void)dem::load_scene_file(scene_file("paper.toml"), {"particles.from_run_velocity=\"zero\""});
    FAIL("accepted");
  } catch (const dem::SceneError& e) {
    CHECK(e.key() == "particles.from_run_velocity");
  }
}
