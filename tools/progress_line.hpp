#pragma once
// A one-line progress report, redrawn in place on a terminal and silent otherwise.
#include <chrono>
#include <cstdio>
#include <string>

#include <unistd.h>

namespace dem {

class ProgressLine {
 public:
  explicit ProgressLine(bool enabled) : enabled_(enabled && isatty(fileno(stderr))) {}
  ~ProgressLine() { finish(); }

  bool enabled() const { return enabled_; }
  // Redraws at most every half second.
  template <class MakeText>
  void update(MakeText&& make_text) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (drawn_ && now - last_ < std::chrono::milliseconds(500)) return;
    last_ = now;
    drawn_ = true;
    const std::string text = make_text();
    std::fprintf(stderr, "\r\033[K%s", text.c_str());
    std::fflush(stderr);
  }
  void finish() {
    if (enabled_ && drawn_) std::fprintf(stderr, "\r\033[K");
    drawn_ = false;
  }

 private:
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace dem
