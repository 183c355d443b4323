// The run layer (dem/integrators/run_loop.hpp).
#include "dem/integrators/run_loop.hpp"

#include <algorithm>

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

RunLoop::Step RunLoop::advance(std::uint64_t max_steps) {
  const double next_sample = static_cast<double>(position_.samples_taken) * sample_interval_s_;
  if (integrator_.advance_to(system_, std::min(next_sample, end_time_s_), max_steps) == 0) {
    // Nothing left to do: the end time is reached.
    if (!at_sample()) take_sample();
    return Step::finished;
  }
  if (system_.time() >= next_sample * (1.0 - 1e-12)) {
    take_sample();
    return Step::sampled;
  }
  return Step::advanced;
}

void RunLoop::run_to_end(std::uint64_t steps_per_call) {
  if (position_.samples_taken == 0) take_sample();
  while (advance(steps_per_call) != Step::finished) {
  }
}

bool RunLoop::at_sample() const { return position_.last_sample_time_s == system_.time(); }

}  // namespace dem
