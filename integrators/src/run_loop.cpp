// The run layer (dem/integrators/run_loop.hpp).
#include "dem/integrators/run_loop.hpp"

#include "dem/integrators/integrator.hpp"
#include "dem/system.hpp"

namespace dem {

RunLoop::RunLoop(System& system, Integrator& integrator, double sample_interval_s, double end_time_s, Position from)
    : system_(system), integrator_(integrator), sample_interval_s_(sample_interval_s), end_time_s_(end_time_s),
      position_(from) {}

void RunLoop::take_sample() {
  system_.check_speeds();
  std::span<const graph::BondEvent> events;
  if (const graph::BondNetwork* bonds = system_.bonds()) {
    events = bonds->events().subspan(position_.events_handed);
    position_.events_handed = bonds->event_count();
  }
  for (RunObserver* o : observers_) o->on_sample(system_, events);
  position_.last_sample_time_s = system_.time();
  ++position_.samples_taken;
}

// A grid time within 1e-12 (relative) of the end time is the same time computed another
// way (0.002 / 100 Hz = 2e-5 s against 20 * 1e-6 s = 1.9999999999999998e-5 s): the run
// ends on the grid time, so that a run extended from its end is the longer run bit for bit.
double RunLoop::next_sample_time() const {
  const double grid = static_cast<double>(position_.samples_taken) * sample_interval_s_;
  return grid < end_time_s_ * (1.0 + 1e-12) ? grid : end_time_s_;
}

RunLoop::Step RunLoop::advance(std::uint64_t max_steps) {
  const double target = next_sample_time();
  integrator_.advance_to(system_, target, max_steps);
  if (system_.time() < target) return Step::advanced;  // max_steps taken on the way
  // On the target (exactly: advance_to sets the time to it), or past it on entry.
  if (target >= end_time_s_ * (1.0 - 1e-12)) {  // the last sample
    if (!at_sample()) take_sample();
    return Step::finished;
  }
  take_sample();
  return Step::sampled;
}

void RunLoop::run_to_end(std::uint64_t steps_per_call) {
  if (position_.samples_taken == 0) take_sample();
  while (advance(steps_per_call) != Step::finished) {
  }
}

bool RunLoop::at_sample() const { return position_.last_sample_time_s == system_.time(); }

}  // namespace dem
