// The `dem` program end to end: bad input (tests/data/bad_scenes, tests/data/hostile, paths
// that are not regular files) is refused with exit status 2, a message naming the file and
// the key, and no output file.
#include <doctest/doctest.h>

#include "run_dem.hpp"
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

using Result = dem::test::DemResult;
using dem::test::environment;

std::string env(const char* name) { return environment(name); }
std::string quote(const std::string& s) { return dem::test::shell_quote(s); }
Result run(const std::string& args, const std::string& prefix = "") { return dem::test::run_dem(args, prefix); }
fs::path scratch_dir() { return dem::test::scratch_directory("cli"); }

// "# expect-key: a.b.c" on one of the first lines of a bad scene file.
std::string expected_key(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string line;
  for (int n = 0; n < 10 && std::getline(in, line); ++n) {
    const std::string tag = "# expect-key:";
    if (n == 0 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a byte-order mark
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

// A second per file in an optimised build; sanitizers and unoptimised builds get ten.
#if defined(NDEBUG) && !defined(__SANITIZE_ADDRESS__)
constexpr double kSecondsPerFile = 1.0;
#else
constexpr double kSecondsPerFile = 10.0;
#endif

// `dem run SCENE` is refused with exit status 2, a message naming the file and `key` (if
// any), no output file, and in time. `prefix` runs dem under another program.
void check_refused(const fs::path& scene, const std::string& key, const std::string& prefix = "") {
  CAPTURE(scene.string());
  const fs::path out = scratch_dir() / "refused.h5";
  fs::remove(out);
  const auto start = std::chrono::steady_clock::now();
  const Result r = run("run " + quote(scene.string()) + " --quiet --out " + quote(out.string()), prefix);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  CAPTURE(r.output);
  CHECK(r.status == 2);
  CHECK(r.output.find(scene.filename().string()) != std::string::npos);  // names the file
  if (!key.empty()) CHECK(r.output.find(key) != std::string::npos);      // and the key
  CHECK_FALSE(fs::exists(out));
  CHECK(seconds < kSecondsPerFile);
}

// check_refused() on every .toml file of tests/data/FOLDER; returns how many.
int check_folder(const std::string& folder) {
  const fs::path dir = fs::path(env("DEM_SOURCE_DIR")) / "tests" / "data" / folder;
  int checked = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    check_refused(entry.path(), expected_key(entry.path()));
    ++checked;
  }
  return checked;
}

// The largest resident set of the children waited for so far, in bytes.
long children_max_rss_bytes() {
  rusage usage{};
  getrusage(RUSAGE_CHILDREN, &usage);
  return usage.ru_maxrss * 1024L;
}

}  // namespace

TEST_CASE("every malformed scene in tests/data/bad_scenes is refused with exit status 2 and no output") {
  CHECK(check_folder("bad_scenes") >= 25);
}

TEST_CASE("every hostile scene in tests/data/hostile is refused with exit status 2, in time and memory") {
  CHECK(check_folder("hostile") >= 30);
  // Each is refused before anything large is allocated. (Under sanitizers, with their shadow.)
  CHECK(children_max_rss_bytes() < 400L * 1024 * 1024);
}

TEST_CASE("scene paths that are not regular files are refused without hanging") {
  const fs::path dir = scratch_dir() / "special";
  fs::create_directories(dir);
  check_refused(dir, "");
  check_refused("/dev/zero", "");           // would read forever
  const fs::path fifo = dir / "fifo.toml";  // would block in open(), for want of a writer
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  check_refused(fifo, "");
  const fs::path loop = dir / "loop.toml";
  fs::create_symlink(loop, loop);
  check_refused(loop, "");
  const fs::path empty = dir / "empty.toml";
  std::ofstream{empty};
  check_refused(empty, "domain");

  // An unreadable file. Root reads any file: drop to nobody with setpriv, where it exists.
  const fs::path unreadable = dir / "unreadable.toml";
  fs::copy_file(fs::path(env("DEM_SOURCE_DIR")) / "data" / "scenes" / "binary_collision.toml", unreadable);
  fs::permissions(unreadable, fs::perms::none);
  if (::access(unreadable.c_str(), R_OK) != 0) {
    check_refused(unreadable, "");
  } else if (std::system("setpriv --version >/dev/null 2>&1") == 0) {
    fs::permissions(scratch_dir(), fs::perms::all);  // nobody reaches the file, and finds no output
    fs::permissions(dir, fs::perms::all);
    check_refused(unreadable, "", "setpriv --reuid=65534 --regid=65534 --clear-groups ");
  } else {
    MESSAGE("root without setpriv: the unreadable-file case is skipped");
  }
  fs::remove_all(dir);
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

TEST_CASE("dem study breakage refuses a bad phi or option before running anything (exit 2, no report)") {
  const fs::path scene = fs::path(env("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml";
  const fs::path dir = scratch_dir() / "breakage_refused";
  fs::remove_all(dir);
  // The bad value is the last of the list: it must be found before the first run.
  const Result bad_phi = run("study breakage --scene " + quote(scene.string()) + " --phi 5,-1 --periods 0.01 --report '' --out-dir " +
                             quote(dir.string()));
  CAPTURE(bad_phi.output);
  CHECK(bad_phi.status == 2);
  CHECK(bad_phi.output.find("vibration.phi") != std::string::npos);
  CHECK(bad_phi.output.find("[1/") == std::string::npos);  // no run was started
  CHECK(bad_phi.output.find("preparing") == std::string::npos);  // nor a preparation
  CHECK_FALSE(fs::exists(dir / "kinetics.csv"));
  const Result bad_key = run("study breakage --scene " + quote(scene.string()) + " --set vibration.phii=3 --report '' --out-dir " +
                             quote(dir.string()));
  CHECK(bad_key.status == 2);
  CHECK(bad_key.output.find("did you mean `vibration.phi`") != std::string::npos);
  CHECK(run("study breakage --periods 0 --report '' --out-dir " + quote(dir.string())).status == 2);
  CHECK(run("study breakage --protocol poured --report '' --out-dir " + quote(dir.string())).status == 2);
  // A bad key of the settled protocol's preparation, too, before anything runs.
  const Result bad_settling = run("study breakage --scene " + quote(scene.string()) +
                                  " --protocol settled --settling-scene " +
                                  quote((scene.parent_path() / "settling.toml").string()) +
                                  " --set-settling run.tim=1 --report '' --out-dir " + quote(dir.string()));
  CAPTURE(bad_settling.output);
  CHECK(bad_settling.status == 2);
  CHECK(bad_settling.output.find("run.tim") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "prepared"));
  CHECK_FALSE(fs::exists(dir / "kinetics.csv"));
}

// --- issue 9: overrides and their messages, through `dem run` ------------------------------

TEST_CASE("an override of run.time replaces the scene's run.periods") {
  const fs::path scene = fs::path(env("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml";
  const fs::path out = scratch_dir() / "run_time.h5";
  fs::remove(out);
  const Result r = run("run " + quote(scene.string()) + " --set run.time=0.0002 --quiet --out " + quote(out.string()));
  CAPTURE(r.output);
  CHECK(r.status == 0);
  CHECK(fs::exists(out));
  fs::remove(out);
  const Result both = run("run " + quote(scene.string()) + " --set run.time=0.0002 --set run.periods=1 --quiet --out " +
                          quote(out.string()));
  CHECK(both.status == 2);
  CHECK(both.output.find("(--set): run.time: run.periods and run.time are both given") != std::string::npos);
  CHECK_FALSE(fs::exists(out));
}

TEST_CASE("every message caused by --set names the key set, with the (--set) origin") {
  const fs::path scene = fs::path(env("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml";
  const fs::path out = scratch_dir() / "blamed.h5";
  struct Case {
    std::string set, key, must_contain;
  };
  const Case cases[] = {
      {"integrator.dt=3.17", "integrator.dt", "shorter than one step"},           // was blamed on run.periods
      {"vibration.frequency=0.1", "vibration.frequency", "walls.top.z"},          // was blamed on walls.top.z
      {"output.dump_interval=1", "output.dump_interval", "[output] has: series_interval, snapshot_interval"},
      {"run.steps=10", "run.steps", "unknown key; [run] has: periods, time"},
      {"vibration.frequency=100 Hz", "vibration.frequency", "write --set vibration.frequency=100"},
      {"integrator.dt=1e-5", "integrator.dt", "stability limit"},                 // checked by the integrator
      {"particles.from_run=no_such_run.h5", "particles.from_run", "no such file"},  // a bare path is a string
      {"particles.from_run=runs/a.h5", "particles.from_run", "no such file"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.set);
    fs::remove(out);
    const Result r =
        run("run " + quote(scene.string()) + " --set " + quote(c.set) + " --quiet --out " + quote(out.string()));
    CAPTURE(r.output);
    CHECK(r.status == 2);
    CHECK(r.output.find(scene.string() + " (--set): " + c.key + ": ") != std::string::npos);
    CHECK(r.output.find(c.must_contain) != std::string::npos);
    CHECK_FALSE(fs::exists(out));
  }
  // The suggested override works.
  const Result fixed =
      run("run " + quote(scene.string()) + " --set vibration.frequency=100 --set run.periods=0.02 --quiet --out " +
          quote(out.string()));
  CHECK(fixed.status == 0);
  fs::remove(out);
}

TEST_CASE("checks made after loading (integrator, neighbour range) blame the key set with --set too") {
  const fs::path paper = fs::path(env("DEM_SOURCE_DIR")) / "data" / "scenes" / "paper.toml";
  const fs::path dir = scratch_dir();
  // paper.toml with its (commented) integrator.dt given in the file.
  const fs::path scene = dir / "paper_dt.toml";
  {
    std::ifstream in(paper);
    std::ofstream out(scene);
    for (std::string line; std::getline(in, line);)
      out << (line.rfind("# dt = 3.17e-8", 0) == 0 ? "dt = 3.17e-8" : line) << '\n';
  }
  const fs::path out = dir / "after_loading.h5";
  struct Case {
    std::string set, key;
  };
  const Case cases[] = {
      {"contact.linear.stiffness=1e7", "contact.linear.stiffness"},  // the file's dt above the new limit
      {"materials.agglomerate.surface_energy=10", "materials.agglomerate.surface_energy"},  // skin below 10 ruptures
      {"neighbor.skin=1e-9", "neighbor.skin"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.set);
    fs::remove(out);
    const Result r = run("run " + quote(scene.string()) + " --set " + c.set + " --quiet --out " + quote(out.string()));
    CAPTURE(r.output);
    CHECK(r.status == 2);
    CHECK(r.output.find(scene.string() + " (--set): " + c.key + ": ") != std::string::npos);
    CHECK_FALSE(fs::exists(out));
  }
  fs::remove(scene);
}
