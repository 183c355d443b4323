#pragma once
// The batch log of `dem run`: a header, then one thermo-style line per sample (LAMMPS-like),
// to stdout when it is not a terminal and to the --log file. The values are those of the
// Sample the writer records in /series (docs/output.md, "The batch log").
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "dem/observables.hpp"

namespace dem {

class RunLog {
 public:
  // `to_stdout`: also write to stdout. `file_path` (empty: none): created (truncated) here;
  // throws std::runtime_error naming it if it cannot be.
  RunLog(bool to_stdout, const std::string& file_path);
  bool enabled() const { return !outputs_.empty(); }

  void header();
  // One line for `sample`; `macro_steps` is the integrator's count so far (for steps/s since
  // the previous line).
  void line(const Sample& sample, std::uint64_t macro_steps);

 private:
  struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  std::unique_ptr<std::FILE, FileCloser> file_;
  std::vector<std::FILE*> outputs_;
  bool has_previous_ = false;
  std::uint64_t previous_steps_ = 0;
  std::chrono::steady_clock::time_point previous_wall_{};
};

}  // namespace dem
