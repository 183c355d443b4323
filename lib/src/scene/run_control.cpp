// [integrator], [neighbor], [run] and [output] (docs/scene.md): how the run advances, how
// pairs are found, when it ends and what it writes.
#include <algorithm>
#include <cmath>

#include "dem/neighbor/neighbor_search.hpp"
#include "dem/parallel/parallel_for.hpp"
#include "sections.hpp"

namespace dem::scene_reader {
namespace {

// The key of [run] that sets the end time, and the others that do besides it.
const char* end_time_key(const SceneBuild& b) { return b.end_by_periods ? "periods" : "time"; }
std::vector<std::string> other_end_time_keys(const SceneBuild& b) {
  return b.end_by_periods ? std::vector<std::string>{"vibration.frequency"} : std::vector<std::string>{};
}

}  // namespace

Entries run_control_schema() {
  return {
      {"integrator", table({{"kind", leaf()}, {"dt", leaf()}, {"max_dt", leaf()}, {"tolerance", leaf()},
                            {"min_dt", leaf()}})},
      {"neighbor", table({{"skin", leaf()}, {"reorder", leaf()}, {"reorder_every", leaf()}})},
      {"run", table({{"periods", leaf()}, {"time", leaf()}, {"threads", leaf()}})},
      {"output", table({{"series_interval", leaf()}, {"snapshot_interval", leaf()}, {"checkpoint_interval", leaf()}})},
  };
}

void read_integrator(SceneBuild& b) {
  Scene& s = b.scene;
  {
    const Node integrator = b.top.ensure_table("integrator");
    const std::string kind = choice(integrator, "kind", {"fixed", "multirate", "hybrid"}, "fixed");
    s.integrator = kind == "fixed" ? IntegratorKind::fixed
                   : kind == "multirate" ? IntegratorKind::multirate
                                         : IntegratorKind::hybrid;
    if (auto dt = opt_number(integrator, "dt", "s"))
      s.dt_s = positive(integrator, "dt", *dt, "time step in s");
    if (s.integrator == IntegratorKind::fixed) {
      // The adaptive settings mean nothing to the fixed step: refuse them, not ignore them.
      for (const char* key : {"max_dt", "tolerance", "min_dt"})
        if (integrator.find(key) != nullptr)
          integrator.fail(key, "is a setting of the adaptive integrators (kind = \"multirate\" or \"hybrid\"), "
                               "not of kind = \"fixed\"");
    } else {
      if (auto max_dt = opt_number(integrator, "max_dt", "s")) {
        s.max_dt_s = positive(integrator, "max_dt", *max_dt, "time step in s");
        if (s.dt_s && *s.max_dt_s < *s.dt_s)
          integrator.fail_derived("max_dt", {integrator.key("dt")},
                                  fmt::format("must be at least integrator.dt = {}", num(*s.dt_s)));
      }
      s.tolerance = number_or(integrator, "tolerance", "", s.tolerance);
      require(s.tolerance > 0.0 && s.tolerance < 1.0, integrator, "tolerance",
              "a relative tolerance with 0 < tolerance < 1", s.tolerance);
      s.min_dt_s = positive(integrator, "min_dt", number_or(integrator, "min_dt", "s", s.min_dt_s), "time step in s");
    }
  }
}

// The skin, and the box against the engine's neighbour grid.
void read_neighbor(SceneBuild& b) {
  Scene& s = b.scene;
  const Node neighbor = b.top.ensure_table("neighbor");
  s.skin_m = positive(neighbor, "skin", number_or(neighbor, "skin", "m", 0.1 * b.smallest_diameter_m), "length in m");
  // neighbor.reorder and neighbor.reorder_every: read only when given, so that a scene without
  // them resolves (and its output file reads) as before the keys existed.
  if (neighbor.has("reorder")) {
    const std::string reorder = choice(neighbor, "reorder", {"none", "cells"}, "none");
    s.reorder = reorder == "cells" ? Scene::ParticleReorder::cells : Scene::ParticleReorder::none;
  }
  if (const Value* x = neighbor.find("reorder_every")) {
    constexpr std::int64_t kMostBuilds = 1'000'000;
    if (!x->is_integer() || x->as_integer() < 1 || x->as_integer() > kMostBuilds)
      neighbor.fail("reorder_every", fmt::format("expected an integer from 1 to {} (neighbour builds per "
                                                 "reordering), got {}",
                                                 kMostBuilds, describe(*x)));
    if (s.reorder == Scene::ParticleReorder::none)
      neighbor.fail("reorder_every", "is a setting of neighbor.reorder = \"cells\"; the scene's order is kept "
                                     "(neighbor.reorder is \"none\" or absent)");
    s.reorder_every = static_cast<std::uint32_t>(x->as_integer());
  }
  const std::vector<std::string> grid_keys = joined({"neighbor.skin"}, b.diameter_keys);  // what sizes the cells
  const Node domain = *b.top.table("domain");
  // The engine's neighbour grid (dem/neighbor/neighbor_search.hpp) is dense: cells of (largest
  // diameter + skin) across the box in x and y and across the particles' extent in z. The
  // box must fit its stencil, and its size at t = 0 is bounded here.
  const auto by_z = [](const ParticleSpec& p, const ParticleSpec& q) { return p.position_m.z < q.position_m.z; };
  const auto [lowest, highest] = std::minmax_element(s.particles.begin(), s.particles.end(), by_z);
  const NeighborGridShape grid = NeighborSearch::grid_shape(s.x_length_m, s.y_length_m, b.largest_diameter_m,
                                                            s.skin_m, highest->position_m.z - lowest->position_m.z);
  const double cell = grid.cell_m;
  switch (grid.problem) {
    case NeighborGridShape::Problem::none:
      return;
    case NeighborGridShape::Problem::x_too_narrow:
      domain.fail_derived("x_length", grid_keys,
                          fmt::format("the box is too small for the neighbour grid: need x_length >= 3 * "
                                      "(largest diameter + neighbor.skin) = {} m, got {} m",
                                      num(grid.min_length_m), num(s.x_length_m)));
    case NeighborGridShape::Problem::y_too_narrow:
      domain.fail_derived("y_length", grid_keys,
                          fmt::format("the box is too small for the neighbour grid: need y_length >= 3 * "
                                      "(largest diameter + neighbor.skin) = {} m, got {} m",
                                      num(grid.min_length_m), num(s.y_length_m)));
    case NeighborGridShape::Problem::too_many_cells_across:
      domain.fail_derived(
          grid.cells_x >= grid.cells_y ? "x_length" : "y_length", grid_keys,
          fmt::format("the box is too large for the neighbour grid: {:.3g} x {:.3g} cells of (largest "
                      "diameter + neighbor.skin) = {} m in x and y; at most {:.0e} cells",
                      grid.cells_x, grid.cells_y, num(cell), NeighborGridShape::kMaxCells));
    case NeighborGridShape::Problem::too_many_cells:
      break;
  }
  const std::string reason = fmt::format(
      "the particles span z = {} to {} m: the neighbour grid would have {:.3g} x {:.3g} x {:.3g} cells "
      "of {} m; "
      "at most {:.0e} cells",
      num(lowest->position_m.z), num(highest->position_m.z), grid.cells_x, grid.cells_y, grid.cells_z, num(cell),
      NeighborGridShape::kMaxCells);
  // Named at what placed the highest particle: the lattice or a list entry.
  const auto index = static_cast<std::size_t>(highest - s.particles.begin());
  const Node particles = *b.top.table("particles");
  if (b.from_file) particles.fail_derived("from_file", grid_keys, reason);
  const std::size_t lattice_count = s.particles.size() - static_cast<std::size_t>(b.list_count);
  if (index < lattice_count)
    b.lattice->fail_derived("origin", joined({b.lattice->key("counts"), b.lattice->key("spacing")}, grid_keys),
                            reason);
  const std::size_t entry = index - lattice_count;
  Node{&b.rep, &b.list->as_array()[entry], fmt::format("{}[{}]", particles.key("list"), entry)}.fail_derived(
      "position", grid_keys, reason);
}

void read_run(SceneBuild& b) {
  Scene& s = b.scene;
  const Node run = b.top.required_table("run");
  const auto periods = opt_number(run, "periods", "");
  const auto time = opt_number(run, "time", "s");
  if (periods && time) run.fail("time", "run.periods and run.time are both given; give exactly one of them");
  if (!periods && !time) run.fail_self("give exactly one of run.periods (vibration periods) or run.time (s)");
  b.end_by_periods = periods.has_value();
  const char* const run_key = end_time_key(b);
  const std::vector<std::string> end_time_keys = other_end_time_keys(b);
  if (periods) {
    positive(run, "periods", *periods, "number of periods");
    if (!s.vibration) {
      run.fail("periods",
               "run.periods counts vibration periods, but the scene has no [vibration]; use run.time (s)");
    }
    s.end_time_s = *periods / s.vibration->frequency_hz;
    if (!(s.end_time_s > 0.0 && std::isfinite(s.end_time_s))) {
      run.fail_derived("periods", {"vibration.frequency"},
               fmt::format("gives an end time run.periods / vibration.frequency = {} s, not a usable number",
                           num(s.end_time_s)));
    }
    b.comments[run.key("periods")] = fmt::format("end time = {} s", num(s.end_time_s));
  } else {
    s.end_time_s = positive(run, "time", *time, "time in s");
  }
  // run.threads: the threads of the process that runs the scene (docs/performance.md,
  // "Threads"). Results do not depend on it, bit for bit: it is a property of the process,
  // not of the run, so it is taken out of the document tree here and the resolved scene
  // stored in the output never holds it (a resumed run uses its own --threads).
  if (const Value* x = run.find("threads")) {
    if (!x->is_integer() || x->as_integer() < 1 || x->as_integer() > kMaxThreadCount)
      run.fail("threads", fmt::format("expected an integer from 1 to {} (threads of this process), got {}",
                                      kMaxThreadCount, describe(*x)));
    s.threads = static_cast<int>(x->as_integer());
    run.v->as_table().erase("threads");
  }
  if (s.integrator == IntegratorKind::fixed && s.dt_s) {
    // A fixed step is known here: a run must take at least one, and not so many that the
    // time, a double, could no longer advance by one (t + dt == t beyond about 1e15 steps).
    const double steps = s.end_time_s / *s.dt_s;
    if (steps < 1.0) {
      run.fail_derived(run_key, joined({"integrator.dt"}, end_time_keys),
               fmt::format("the run (end time {} s) is shorter than one step of integrator.dt = {} s; it "
                           "would take no step",
                           num(s.end_time_s), num(*s.dt_s)));
    }
    if (steps > kMaxSteps) {
      run.fail_derived(run_key, joined({"integrator.dt"}, end_time_keys),
               fmt::format("the run (end time {} s) would take {:.3g} steps of integrator.dt = {} s; at most "
                           "{:.0e}",
                           num(s.end_time_s), steps, num(*s.dt_s), kMaxSteps));
    }
  }
}

void read_output(SceneBuild& b) {
  Scene& s = b.scene;
  {
    const Node run = *b.top.table("run");
    const bool periods = b.end_by_periods;
    const char* const run_key = end_time_key(b);
    const std::vector<std::string> end_time_keys = other_end_time_keys(b);
    const Node output = b.top.ensure_table("output");
    const bool interval_given = output.has("series_interval");
    const double period = s.vibration ? 1.0 / s.vibration->frequency_hz : 0.0;
    const double fallback = s.vibration ? period / 100.0 : s.end_time_s / 100.0;
    s.series_interval_s = positive(output, "series_interval",
                                   number_or(output, "series_interval", "s", fallback), "interval in s");
    // An interval longer than the run is allowed: /series then holds the first and last state.
    const double rows = s.end_time_s / s.series_interval_s;
    if (rows > kMaxSeriesRows) {
      const std::string reason = fmt::format(
          "the run (end time {} s) would write {:.3g} rows of /series at output.series_interval = {} s{}; "
          "at most {:.0e}",
          num(s.end_time_s), rows, num(s.series_interval_s),
          interval_given ? "" : (s.vibration ? " (the default, period / 100)" : " (the default)"),
          kMaxSeriesRows);
      // With the default interval of period / 100 and run.time, the frequency sets the rows.
      if (interval_given) output.fail_derived("series_interval", joined({run.key(run_key)}, end_time_keys), reason);
      run.fail_derived(
          run_key,
          periods || !s.vibration ? std::vector<std::string>{} : std::vector<std::string>{"vibration.frequency"},
          reason);
    }
    if (auto snap = opt_number(output, "snapshot_interval", "s")) {
      s.snapshot_interval_s = positive(output, "snapshot_interval", *snap, "interval in s");
      const double snapshots = s.end_time_s / *s.snapshot_interval_s;
      if (snapshots > kMaxSnapshots) {
        output.fail_derived("snapshot_interval", joined({run.key(run_key)}, end_time_keys),
                    fmt::format("the run (end time {} s) would write {:.3g} snapshots; at most {:.0e}",
                                num(s.end_time_s), snapshots, kMaxSnapshots));
      }
    }
    s.checkpoint_interval_s =
        positive(output, "checkpoint_interval",
                 number_or(output, "checkpoint_interval", "s", 100.0 * s.series_interval_s), "interval in s");
  }
}

}  // namespace dem::scene_reader
