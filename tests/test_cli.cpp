// The `dem` program end to end: bad input is refused with exit status 2, a message naming
// the file and the key, and no output file.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

struct Result {
  int status = -1;
  std::string output;  // stdout and stderr
};

std::string env(const char* name) {
  const char* v = std::getenv(name);
  REQUIRE_MESSAGE(v != nullptr, name << " must be set (ctest sets it)");
  return v;
}

std::string quote(const std::string& s) { return "'" + s + "'"; }

Result run(const std::string& args) {
  const std::string command = quote(env("DEM_EXE")) + " " + args + " 2>&1";
  Result r;
  FILE* pipe = popen(command.c_str(), "r");
  REQUIRE(pipe != nullptr);
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), buffer.size(), pipe)) r.output += buffer.data();
  const int raw = pclose(pipe);
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return r;
}

fs::path scratch_dir() {
  fs::path dir = fs::temp_directory_path() / ("dem_test_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

// "# expect-key: a.b.c" on one of the first lines of a bad scene file.
std::string expected_key(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  for (int n = 0; n < 10 && std::getline(in, line); ++n) {
    const std::string tag = "# expect-key:";
    if (line.rfind(tag, 0) == 0) {
      std::string key = line.substr(tag.size());
      key.erase(0, key.find_first_not_of(' '));
      key.erase(key.find_last_not_of(" \r") + 1);
      return key;
    }
  }
  FAIL("no '# expect-key:' line in " << file);
  return {};
}

}  // namespace

TEST_CASE("every malformed scene in tests/data/bad_scenes is refused with exit status 2 and no output") {
  const fs::path dir = fs::path(env("DEM_SOURCE_DIR")) / "tests" / "data" / "bad_scenes";
  const fs::path out = scratch_dir() / "bad.h5";
  int checked = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    CAPTURE(entry.path().filename().string());
    const std::string key = expected_key(entry.path());
    fs::remove(out);
    const Result r = run("run " + quote(entry.path().string()) + " --quiet --out " + quote(out.string()));
    CAPTURE(r.output);
    CHECK(r.status == 2);
    CHECK(r.output.find(entry.path().filename().string()) != std::string::npos);  // names the file
    if (!key.empty()) CHECK(r.output.find(key) != std::string::npos);              // and the key
    CHECK_FALSE(fs::exists(out));
    ++checked;
  }
  CHECK(checked >= 25);
}

TEST_CASE("bad command lines and overrides are refused with exit status 2") {
  const fs::path scene = fs::path(env("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml";
  const fs::path out = scratch_dir() / "override.h5";
  struct Case {
    std::string args, must_mention;
  };
  const Case cases[] = {
      {"--set vibration.phii=17", "vibration.phii"},
      {"--set run.periods=abc", "run.periods"},
      {"--set materials.bed.diameter=-1e-4", "materials.bed.diameter"},
      {"--set contact.linear.restitution=1.5", "contact.linear.restitution"},
      {"--set vibration.amplitude=1e-4", "vibration"},  // phi and amplitude both given
      {"--set integrator.dt=1e-5", "integrator.dt"},    // above the stability limit
      {"--set novalue", "novalue"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.args);
    fs::remove(out);
    const Result r = run("run " + quote(scene.string()) + " " + c.args + " --quiet --out " + quote(out.string()));
    CAPTURE(r.output);
    CHECK(r.status == 2);
    CHECK(r.output.find(c.must_mention) != std::string::npos);
    CHECK_FALSE(fs::exists(out));
  }
  const Result missing = run("run /nonexistent/scene.toml --quiet --out " + quote(out.string()));
  CHECK(missing.status == 2);
  CHECK(missing.output.find("/nonexistent/scene.toml") != std::string::npos);
  CHECK_FALSE(fs::exists(out));
  CHECK(run("run").status == 2);                 // no scene
  CHECK(run("frobnicate").status == 2);          // unknown subcommand
  CHECK(run("run " + quote(scene.string()) + " --bogus").status == 2);
  const Result help = run("--help");
  CHECK(help.status == 0);
  CHECK(help.output.find("run") != std::string::npos);
  CHECK(run("run --help").status == 0);
}

TEST_CASE("an unwritable output path is a runtime failure (exit 1) and leaves no file") {
  const fs::path scene = fs::path(env("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml";
  const Result r = run("run " + quote(scene.string()) + " --set run.periods=0.001 --quiet --out /nonexistent_dir/x.h5");
  CAPTURE(r.output);
  CHECK(r.status == 1);
  CHECK(r.output.find("/nonexistent_dir/x.h5") != std::string::npos);
  CHECK_FALSE(fs::exists("/nonexistent_dir/x.h5"));
}
