// The run layer (dem/integrators/run_loop.hpp) with a test's own observer: the sample times,
// the final sample at the end time, every bond event handed exactly once and in order, and
// a loop resumed from a Position continuing the schedule, for every integrator.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "dem/integrators/integrator.hpp"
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

dem::Scene small_paper_bed(const std::string& kind) {
  const std::string paper = (fs::path(dem::test::environment("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml").string();
  return dem::load_scene_file(paper, {"particles.lattice.counts=[8,8,8]", "domain.x_length=8e-4", "domain.y_length=8e-4",
                                      "particles.agglomerate.centre_index=[4,4,4]", "run.periods=0.0025",
                                      "integrator.kind=\"" + kind + "\""});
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
    // A sample falls at the first step at or after its time: no later than one macro step
    // (the fixed step, or the multirate base step near contacts) past it.
    const double step = system.default_time_step();
    for (int k = 0; k < 3; ++k) {
      CHECK(recorder.times[k] >= k * interval * (1 - 1e-12));
      CHECK(recorder.times[k] < k * interval + 1.0001 * step);
    }
    CHECK(recorder.times[3] >= end * (1 - 1e-12));
    CHECK(recorder.times[3] < end + 1.0001 * step);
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
