#include "run_log.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fmt/format.h>
#include <stdexcept>

namespace dem {

RunLog::RunLog(bool to_stdout, const std::string& file_path) {
  if (to_stdout) outputs_.push_back(stdout);
  if (!file_path.empty()) {
    file_.reset(std::fopen(file_path.c_str(), "w"));
    if (!file_) throw std::runtime_error(fmt::format("--log {}: cannot create it: {}", file_path, std::strerror(errno)));
    outputs_.push_back(file_.get());
  }
}

void RunLog::header() {
  const std::string text = fmt::format("#{:>11} {:>10} {:>6} {:>11} {:>14} {:>7} {:>14} {:>9} {:>9}\n", "t_s", "t_star",
                                       "bonds", "N/N0_bonds", "N/N0_contacts", "COM/d", "KE_J", "contacts", "steps/s");
  for (std::FILE* out : outputs_) {
    std::fputs(text.c_str(), out);
    std::fflush(out);
  }
}

void RunLog::line(const Sample& s, std::uint64_t macro_steps) {
  const auto now = std::chrono::steady_clock::now();
  // Steps per wall second since the previous line; none before the first (nan: still a number
  // for numpy.loadtxt and pandas).
  double rate = std::nan("");
  if (has_previous_) {
    const double seconds = std::chrono::duration<double>(now - previous_wall_).count();
    rate = static_cast<double>(macro_steps - previous_steps_) / std::max(seconds, 1e-9);
  }
  has_previous_ = true;
  previous_steps_ = macro_steps;
  previous_wall_ = now;
  const std::string text =
      fmt::format(" {:>11.5e} {:>10.5f} {:>6.0f} {:>11.4f} {:>14.4f} {:>7.3f} {:>14.6e} {:>9.0f} {:>9.3g}\n", s.t_s,
                  s.t_star, s.bond_count, s.cluster_fraction_bonds, s.cluster_fraction_contacts, s.com_z_over_d,
                  s.kinetic_energy_j, s.contacts, rate);
  // Flushed at once: a batch log is read while the run goes on (tail -f), and survives a kill.
  for (std::FILE* out : outputs_) {
    std::fputs(text.c_str(), out);
    std::fflush(out);
  }
}

}  // namespace dem
