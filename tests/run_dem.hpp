#pragma once
// Running the `dem` executable from a test: its path comes from the DEM_EXE environment
// variable and the source tree from DEM_SOURCE_DIR (ctest sets both, tests/CMakeLists.txt).
#include <doctest/doctest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace dem::test {

struct DemResult {
  int status = -1;     // exit status, -1 if not a normal exit
  std::string output;  // stdout and stderr
};

inline std::string environment(const char* name) {
  const char* v = std::getenv(name);
  REQUIRE_MESSAGE(v != nullptr, std::string(name) << " must be set (ctest sets it)");
  return v;
}

inline std::string shell_quote(const std::string& s) { return "'" + s + "'"; }

// Runs `dem ARGS` and collects its output and exit status; stopped after 60 s (a hang is a
// failure, not a stuck test). `prefix` runs it under another program (e.g. setpriv).
inline DemResult run_dem(const std::string& args, const std::string& prefix = "") {
  const std::string command = "timeout 60 " + prefix + shell_quote(environment("DEM_EXE")) + " " + args + " 2>&1";
  DemResult r;
  FILE* pipe = popen(command.c_str(), "r");
  REQUIRE(pipe != nullptr);
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe)) r.output += buffer.data();
  const int raw = pclose(pipe);
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return r;
}

// A scratch directory of this test process under the system's temporary directory.
inline std::filesystem::path scratch_directory(const std::string& tag) {
  const auto dir = std::filesystem::temp_directory_path() / ("dem_test_" + tag + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace dem::test
