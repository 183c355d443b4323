// The run layer (dem/integrators/run_loop.hpp) with a test's own observer: the sample times
// (k * interval and the end time, bit for bit), every bond event handed exactly once and in
// order, a loop resumed from a Position continuing the schedule, and the state at a sample
// being the state at the sample's time, for every integrator.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "dem/integrators/integrator.hpp"
#include "dem/integrators/multirate.hpp"
#include "dem/integrators/run_loop.hpp"
#include "dem/scene/scene_loader.hpp"
#include "dem/system.hpp"
#include "run_dem.hpp"

namespace fs = std::filesystem;

namespace {

struct Recorder final : dem::RunObserver {
  std::vector<double> times;
  std::vector<dem::graph::BondEvent> events;
  void on_sample(const dem::System& system, std::span<const dem::graph::BondEvent> new_events) override {
    times.push_back(system.time());
    events.insert(events.end(), new_events.begin(), new_events.end());
  }
};

std::string scene_file(const std::string& name) {
  return (fs::path(dem::test::environment("DEM_SOURCE_DIR")) / "data" / "scenes" / name).string();
}

dem::Scene small_paper_bed(const std::string& kind, std::vector<std::string> more = {}) {
  std::vector<std::string> overrides = {"particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4",
                                        "domain.y_length=8e-4", "particles.agglomerate.centre_index=[4,4,4]",
                                        "run.periods=0.0025", "integrator.kind=\"" + kind + "\""};
  overrides.insert(overrides.end(), more.begin(), more.end());  // later overrides win
  return dem::load_scene_file(scene_file("paper.toml"), overrides);
}

}  // namespace

TEST_CASE("RunLoop: samples at k * interval and at the end, every bond event once, for every integrator") {
  for (const std::string kind : {"fixed", "multirate", "hybrid"}) {
    CAPTURE(kind);
    const dem::Scene scene = small_paper_bed(kind);
    dem::System system(scene);
    auto integrator = dem::make_integrator(scene, system);
    // 2.5e-5 s in intervals of 1e-5 s: samples at 0, 1e-5, 2e-5 and the end 2.5e-5.
    const double interval = 1e-5, end = scene.end_time_s;
    REQUIRE(end == doctest::Approx(2.5e-5).epsilon(1e-12));
    Recorder recorder;
    dem::RunLoop loop(system, *integrator, interval, end);
    loop.add_observer(recorder);
    loop.run_to_end(1000);
    REQUIRE(recorder.times.size() == 4);
    // Exactly on the grid and the end: the step reaching each is shortened to end there.
    for (int k = 0; k < 3; ++k) CHECK(recorder.times[k] == k * interval);
    CHECK(recorder.times[3] == end);
    // Every event of the bond network, handed once, in the network's order.
    const auto all = system.bonds()->events();
    REQUIRE(recorder.events.size() == all.size());
    CHECK(all.size() > 60);  // the 60 bonds at t = 0 and the shock's ruptures
    for (std::size_t k = 0; k < all.size(); ++k) {
      CHECK(recorder.events[k].time_s == all[k].time_s);
      CHECK(recorder.events[k].i == all[k].i);
      CHECK(recorder.events[k].j == all[k].j);
    }
    CHECK(loop.position().samples_taken == 4);
    CHECK(loop.position().events_handed == all.size());
    // Finished: a further call takes no step and no sample.
    CHECK(loop.advance(1000) == dem::RunLoop::Step::finished);
    CHECK(recorder.times.size() == 4);
  }
}

TEST_CASE("RunLoop: a loop started from a Position continues the schedule of the uninterrupted one") {
  const dem::Scene scene = small_paper_bed("multirate");
  const double interval = 1e-5;
  // Uninterrupted.
  dem::System a(scene);
  auto ia = dem::make_integrator(scene, a);
  Recorder ra;
  dem::RunLoop la(a, *ia, interval, scene.end_time_s);
  la.add_observer(ra);
  la.run_to_end();
  // Two samples, then a new loop over the same System from the first one's Position: the
  // schedule and the events continue (what `dem run --resume` does after loading a checkpoint).
  dem::System b(scene);
  auto ib = dem::make_integrator(scene, b);
  Recorder rb;
  {
    dem::RunLoop first(b, *ib, interval, scene.end_time_s);
    first.add_observer(rb);
    first.take_sample();
    while (first.advance(1000) != dem::RunLoop::Step::sampled) {
    }
    dem::RunLoop second(b, *ib, interval, scene.end_time_s, first.position());
    second.add_observer(rb);
    while (second.advance(1000) != dem::RunLoop::Step::finished) {
    }
  }
  CHECK(rb.times == ra.times);
  REQUIRE(rb.events.size() == ra.events.size());
  for (std::size_t k = 0; k < ra.events.size(); ++k) CHECK(rb.events[k].time_s == ra.events[k].time_s);
}

TEST_CASE("RunLoop: an interval that is no multiple of the step: samples at k * interval and the end bit for bit") {
  // dt = 3.17e-8 s (the paper's t_c/50 rounded) and interval 1e-4 s: 3154.57 steps per
  // interval; the end 2.55e-4 s is 2.55 intervals. Every sample needs a cut step.
  const double dt = 3.17e-8, interval = 1e-4;
  for (const std::string kind : {"fixed", "multirate", "hybrid"}) {
    CAPTURE(kind);
    const dem::Scene scene = small_paper_bed(kind, {"run.periods=0.0255", "integrator.dt=3.17e-8"});
    const double end = scene.end_time_s;  // run.periods / vibration.frequency = 0.0255 / 100 Hz
    dem::System system(scene);
    auto integrator = dem::make_integrator(scene, system);
    Recorder recorder;
    dem::RunLoop loop(system, *integrator, interval, end);
    loop.add_observer(recorder);
    loop.run_to_end(1000);  // chunks of 1000 steps: several blocks between two samples
    REQUIRE(recorder.times.size() == 4);
    for (int k = 0; k < 3; ++k) CHECK(recorder.times[k] == k * interval);  // ==: bit for bit
    CHECK(recorder.times[3] == end);
    CHECK(system.time() == end);
    // The steps keep their grid n * dt: the grid step a sample falls in is split in two at
    // the sample (a step to it, then the rest to the grid point) and the others are whole.
    // So the run takes the ceil(end / dt) grid steps, the last one cut at the end, plus one
    // per sample before the end. Restarting whole steps at each sample instead would take
    // ceil((t_k - t_k-1) / dt) per interval, another count here: the samples lie more than
    // 1% of a step from grid points (far above the 1e-6 step absorbed at a landing). In this
    // dense bed the linear contacts never let the adaptive macro step grow, so all three
    // take the same steps.
    for (const double t : {interval, 2 * interval, end}) {
      const double on_grid = t / dt;
      CHECK(on_grid - std::floor(on_grid) > 0.01);  // 3154.57, 6309.15, 8044.16 steps
      CHECK(on_grid - std::floor(on_grid) < 0.99);
    }
    const auto expected = static_cast<std::uint64_t>(std::ceil(end / dt)) + 2;
    if (const auto* multirate = dynamic_cast<const dem::Multirate*>(integrator.get())) {
      REQUIRE(multirate->grown_steps() == 0);
      // The next macro step is the rest of the one cut at the end, to the grid point
      // (accumulated in 8045 steps: round-off far below the 1e-9 relative asked).
      const double rest = (std::ceil(end / dt) - end / dt) * dt;
      CHECK(multirate->rest_of_cut_step() == doctest::Approx(rest).epsilon(1e-9));
      CHECK(multirate->next_step_size() == dt);  // the step size stepped with: the base step
    }
    CHECK(integrator->stats().macro_steps == expected);
  }
}

TEST_CASE("RunLoop: the state at a sample is the state at the sample's time (free fall, exact for every integrator)") {
  // A particle falling from rest under gravity, 1e-5 m above the wall at rest (contact after
  // 1.43e-3 s): every integrator here is exact for a constant acceleration (velocity
  // Verlet's kicks and drift, with any step lengths; the hybrid's ballistic flight), so at a
  // sample time t the particle is at z0 - g t^2 / 2 with velocity -g t up to round-off.
  // Positions and velocities at a time other than the sample's (a step past it, say) would
  // be off by about g t dt = 3e-10 m.
  for (const std::string kind : {"fixed", "multirate", "hybrid"}) {
    CAPTURE(kind);
    const dem::Scene scene =
        dem::load_scene_file(scene_file("wall_bounce.toml"), {"run.time=1.25e-3", "integrator.kind=\"" + kind + "\""});
    dem::System system(scene);
    auto integrator = dem::make_integrator(scene, system);
    const double z0 = system.particles().position[0].z, g = -system.gravity().z;
    REQUIRE(system.particles().velocity[0].z == 0.0);
    struct FreeFall final : dem::RunObserver {
      std::vector<double> t, z, vz;
      void on_sample(const dem::System& s, std::span<const dem::graph::BondEvent>) override {
        t.push_back(s.time());
        z.push_back(s.particles().position[0].z);
        vz.push_back(s.particles().velocity[0].z);
      }
    } fall;
    const double interval = 1e-4;  // 3154.57 steps of 3.17e-8 s
    dem::RunLoop loop(system, *integrator, interval, scene.end_time_s);
    loop.add_observer(fall);
    loop.run_to_end();
    REQUIRE(fall.t.size() == 14);  // 0, 1e-4, ..., 1.2e-3 and the end 1.25e-3
    for (std::size_t k = 0; k < fall.t.size(); ++k) {
      CAPTURE(k);
      CHECK(fall.t[k] == (k < 13 ? static_cast<double>(k) * interval : scene.end_time_s));
      // Round-off: up to 4e4 steps, each off by a few ulps of v (1e-2 m/s: 2e-18) and of z
      // (6e-5 m: 1e-20): at most about 1e-13 m/s and 1e-16 m; bounds 10x that.
      CHECK(std::abs(fall.z[k] - (z0 - 0.5 * g * fall.t[k] * fall.t[k])) < 1e-15);
      CHECK(std::abs(fall.vz[k] - (-g * fall.t[k])) < 1e-12);
    }
  }
}

TEST_CASE("RunLoop: samples during a contact leave the collision as it was: the steps keep their grid") {
  // data/scenes/binary_collision.toml: two spheres meet head-on at 0.1 m/s at 2e-7 s, a
  // linear contact of e = 0.9 lasting t_c = 1.59e-6 s, stepped at t_c/50. The fixed step's
  // error where the force jumps (touch, separation) depends at first order on where the
  // step grid falls there, and only one grid through the whole contact lets the two ends'
  // errors cancel: steps restarted at a sample inside the contact moved e by up to 2.8e-3
  // (measured, relative; 52edd58's multirate and hybrid did that). With the sample's grid
  // step split in two and the grid kept, the change is that of one split step, second
  // order: measured at most 3.7e-5 with up to 7 samples in the contact. The bound 2.5e-4
  // lies between the two.
  for (const std::string kind : {"fixed", "multirate", "hybrid"}) {
    CAPTURE(kind);
    const dem::Scene scene =
        dem::load_scene_file(scene_file("binary_collision.toml"), {"integrator.kind=\"" + kind + "\""});
    auto restitution = [&](double interval) {
      dem::System system(scene);
      auto integrator = dem::make_integrator(scene, system);
      const auto& v = system.particles().velocity;
      const double approach = v[0].x - v[1].x;
      dem::RunLoop loop(system, *integrator, interval, scene.end_time_s);
      loop.run_to_end();
      return (v[1].x - v[0].x) / approach;
    };
    const double unsampled = restitution(1e-5);  // samples at 0 and 1e-5 s only, none in the contact
    CHECK(std::abs(unsampled - 0.9) < 0.9e-3);    // the bound at t_c/50 (test_integrators_shared)
    for (const double interval : {1e-6, 7e-7, 5e-7, 2.3e-7}) {  // 1, 2, 3 and 7 samples in the contact
      CAPTURE(interval);
      CHECK(std::abs(restitution(interval) - unsampled) < 2.5e-4 * unsampled);
    }
  }
}

TEST_CASE("RunLoop: an end time an ulp off the grid ends on the grid, and a run extended from it is the longer run") {
  // run.periods = 0.002 at 100 Hz: the end time 0.002 / 100 = 2e-5 s, while the 20th sample
  // time is 20 * 1e-6 = 1.9999999999999998e-5 s: the same time computed two ways. The run
  // ends on the grid time, so that extending it (a new loop from its Position, as
  // `dem run --resume --set run.periods=...` does) continues exactly as the longer run.
  const double interval = 1e-6;
  for (const std::string kind : {"fixed", "multirate", "hybrid"}) {
    CAPTURE(kind);
    const dem::Scene shorter = small_paper_bed(kind, {"run.periods=0.002"});
    const dem::Scene longer = small_paper_bed(kind, {"run.periods=0.004"});
    REQUIRE(shorter.end_time_s != 20 * interval);  // the premise: an ulp apart
    REQUIRE(std::abs(shorter.end_time_s - 20 * interval) < 1e-12 * shorter.end_time_s);
    dem::System a(longer);
    auto ia = dem::make_integrator(longer, a);
    Recorder ra;
    dem::RunLoop la(a, *ia, interval, longer.end_time_s);
    la.add_observer(ra);
    la.run_to_end();

    dem::System b(longer);
    auto ib = dem::make_integrator(longer, b);
    Recorder rb;
    dem::RunLoop first(b, *ib, interval, shorter.end_time_s);
    first.add_observer(rb);
    first.run_to_end();
    CHECK(b.time() == 20 * interval);
    REQUIRE(rb.times.size() == 21);
    dem::RunLoop extended(b, *ib, interval, longer.end_time_s, first.position());
    extended.add_observer(rb);
    extended.run_to_end();
    CHECK(rb.times == ra.times);
    std::size_t differing = 0;
    for (std::size_t i = 0; i < a.particles().size(); ++i)
      differing += a.particles().position[i] != b.particles().position[i] ||
                   a.particles().velocity[i] != b.particles().velocity[i];
    CHECK(differing == 0);
  }
}
