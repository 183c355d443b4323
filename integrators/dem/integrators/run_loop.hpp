#pragma once
// The run layer: a System advanced by its integrator from sample to sample, each sample and
// the bond events since the previous one handed to observers (the HDF5 writer of `dem run`,
// the accumulators of `dem study breakage`, tests). One loop for every caller.
//
// Samples fall exactly at t_k = k * interval (k = 0, 1, ...; the product, not a sum of
// intervals) and at the end time: the integrator's step that reaches one is cut to end on
// it and the system's time is set to it (Integrator::advance_to), so /series/t is the grid
// bit for bit and the run ends at the end time bit for bit; the steps keep their own grid
// through a sample (velocity_verlet.hpp). One exception: an end time within 1e-12
// (relative) of a grid time is that grid time computed another way, and the run ends on
// the grid time (one sample, not two an ulp apart, and a run extended from there goes on
// as the longer run would). Before each sample the speeds are checked
// (System::check_speeds: an energy blow-up stops the run with a NumericalError naming the
// particle and the time).
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "dem/graph/bond_network.hpp"

namespace dem {

class System;
class Integrator;

class RunObserver {
 public:
  virtual ~RunObserver() = default;
  // The system at a sample time, and the bond events recorded since the previous sample
  // (at the first sample: every event so far, the bonds present at t = 0 among them).
  virtual void on_sample(const System& system, std::span<const graph::BondEvent> new_events) = 0;
};

class RunLoop {
 public:
  // Where a loop stands: restored from a checkpoint when a run is resumed.
  struct Position {
    std::uint64_t samples_taken = 0;
    double last_sample_time_s = -1.0;  // -1: no sample yet
    std::size_t events_handed = 0;     // events already handed to the observers
  };
  enum class Step { advanced, sampled, finished };

  RunLoop(System& system, Integrator& integrator, double sample_interval_s, double end_time_s, Position from);
  RunLoop(System& system, Integrator& integrator, double sample_interval_s, double end_time_s)
      : RunLoop(system, integrator, sample_interval_s, end_time_s, Position{}) {}

  // Observers are called in the order they were added; they must outlive the loop's use.
  void add_observer(RunObserver& observer) { observers_.push_back(&observer); }

  // Hands a sample of the current state to the observers (the first one, at the start).
  void take_sample();
  // At most `max_steps` integrator steps towards the next sample time; takes the sample when
  // it is reached. `finished`: the end time is reached and its sample taken.
  Step advance(std::uint64_t max_steps);
  // Runs to the end: the first sample if none was taken yet, then every other.
  void run_to_end(std::uint64_t steps_per_call = 1'000'000);

  bool at_sample() const;
  // Where the next sample falls: t_k for the k-th (k = samples taken), or the end time.
  double next_sample_time() const;
  const Position& position() const { return position_; }
  double end_time() const { return end_time_s_; }

 private:
  System& system_;
  Integrator& integrator_;
  double sample_interval_s_, end_time_s_;
  Position position_;
  std::vector<RunObserver*> observers_;
};

}  // namespace dem
