// Restart and crash safety through the `dem` program (docs/reliability.md, "Restart and
// crash safety"; issue 4, points 1-3). Files are read back through the HDF5 C API and
// compared byte for byte: /series, /events, /snapshots, the final checkpoint's positions,
// velocities and forces, and the integrator's statistics.
//
//   - a run of N steps equals N/2 steps resumed for N/2 more, for every integrator;
//   - SIGKILL at random moments: every file opens, says complete = 0 and resumes to the
//     uninterrupted run's final state, bit for bit;
//   - SIGINT / SIGTERM: a checkpoint, a message, exit status 130 / 143, and the resumed run
//     is the uninterrupted one;
//   - a full disk (RLIMIT_FSIZE; a 1 MB tmpfs when the test may mount one) and an
//     unwritable path: exit status 1, a message, and a file that is complete = 0, reads
//     back whole and resumes once there is room.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <hdf5.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "integrator_kinds.hpp"
#include "run_file_content.hpp"

namespace fs = std::filesystem;
using namespace dem::test;  // FileContent, read_content, check_identical (run_file_content.hpp)

namespace {

std::string env(const char* name) {
  const char* v = std::getenv(name);
  REQUIRE_MESSAGE(v != nullptr, std::string(name) << " must be set (ctest sets it)");
  return v;
}

fs::path scratch_dir() {
  const fs::path dir = fs::temp_directory_path() / ("dem_test_restart_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

fs::path scratch_file(const std::string& name) {
  const fs::path file = scratch_dir() / name;
  fs::remove(file);
  return file;
}

// ---------------------------------------------------------------------------------------
// Running `dem`: fork and exec, stdout and stderr into one pipe. Reading the pipe to its end
// also waits for the writer process, which holds the pipe until it has closed the file.

struct Launched {
  pid_t pid = -1;
  int output = -1;
};

struct Finished {
  int raw = 0;
  std::string output;
  bool exited() const { return WIFEXITED(raw); }
  int status() const { return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1; }
  bool killed_by(int sig) const { return WIFSIGNALED(raw) && WTERMSIG(raw) == sig; }
};

Launched launch(const std::vector<std::string>& args, rlim_t file_size_limit = RLIM_INFINITY,
                const char* set_env = nullptr) {
  const std::string exe = env("DEM_EXE");
  int fds[2];
  REQUIRE(::pipe(fds) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::setpgid(0, 0);  // dem leads a process group of its own, as a shell's job does
    ::dup2(fds[1], STDOUT_FILENO);
    ::dup2(fds[1], STDERR_FILENO);
    ::close(fds[0]);
    ::close(fds[1]);
    if (set_env != nullptr) ::setenv(set_env, "1", 1);
    if (file_size_limit != RLIM_INFINITY) {
      const rlimit limit{file_size_limit, file_size_limit};
      ::setrlimit(RLIMIT_FSIZE, &limit);
    }
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(exe.c_str()));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(exe.c_str(), argv.data());
    std::_Exit(127);
  }
  ::setpgid(pid, pid);  // also here, as a shell does, so that a kill of the group cannot come first
  ::close(fds[1]);
  return {pid, fds[0]};
}

Finished collect(const Launched& l) {
  Finished f;
  std::array<char, 4096> buffer{};
  for (;;) {
    const ssize_t n = ::read(l.output, buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    f.output.append(buffer.data(), static_cast<std::size_t>(n));
  }
  ::close(l.output);
  REQUIRE(::waitpid(l.pid, &f.raw, 0) == l.pid);
  // The writer's output is in the pipe too: a sanitizer report from either process fails.
  CHECK_MESSAGE(f.output.find("runtime error:") == std::string::npos, f.output);
  CHECK_MESSAGE(f.output.find("Sanitizer") == std::string::npos, f.output);
  return f;
}

Finished run_dem(const std::vector<std::string>& args, rlim_t file_size_limit = RLIM_INFINITY,
                 const char* set_env = nullptr) {
  return collect(launch(args, file_size_limit, set_env));
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}


// Resumes the killed run in `out` to its end (arguments `resume_args`) and compares the
// finished file with the uninterrupted run's: returns 1 if identical byte for byte.
int resume_to_end_and_compare(const std::vector<std::string>& resume_args, const fs::path& out,
                              const FileContent& reference) {
  const Finished f = run_dem(resume_args);
  CAPTURE(f.output);
  REQUIRE(f.status() == 0);
  const FileContent c = read_content(out);
  CHECK(c.complete == 1);
  check_identical(reference, c);
  return c.data == reference.data ? 1 : 0;
}

std::string source(const std::string& relative) { return (fs::path(env("DEM_SOURCE_DIR")) / relative).string(); }

// The paper's bed at 8 x 8 x 8 with its 33-particle agglomerate, plus `extra` settings.
std::vector<std::string> small_paper(const std::string& kind, std::vector<std::string> extra) {
  std::vector<std::string> a = {"run",
                                source("data/scenes/paper.toml"),
                                "--quiet",
                                "--set",
                                "particles.lattice.counts=[8,8,8]",
                                "--set",
                                "domain.x_length=8e-4",
                                "--set",
                                "domain.y_length=8e-4",
                                "--set",
                                "particles.agglomerate.centre_index=[4,4,4]",
                                "--set",
                                "integrator.kind=" + kind};
  for (const std::string& e : extra) {
    a.push_back("--set");
    a.push_back(e);
  }
  return a;
}

// --force: some cases run onto the same file again (the signal case, until its signal lands).
std::vector<std::string> with_out(std::vector<std::string> args, const fs::path& out) {
  args.push_back("--force");
  args.push_back("--out");
  args.push_back(out.string());
  return args;
}

std::vector<std::string> resume(const fs::path& file, std::vector<std::string> sets = {}) {
  std::vector<std::string> a = {"run", "--resume", file.string(), "--quiet"};
  for (const std::string& s : sets) {
    a.push_back("--set");
    a.push_back(s);
  }
  return a;
}

double attribute_of(const fs::path& path, const char* name) {
  double v = -1.0;
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file >= 0) {
    read_double_attribute(file, "/", name, v);
    H5Fclose(file);
  }
  return v;
}

#ifdef DEM_TEST_SHORT
constexpr int kKillTrials = 12;          // under the sanitizers: shorter runs, 12 to 18 kills
const char* const kKillPeriods = "0.01";
#else
constexpr int kKillTrials = 24;          // 30 to 40 kills
const char* const kKillPeriods = "0.05";
#endif

}  // namespace

// Issue 4, point 1. The split falls on a sample: k series intervals equal the end time
// exactly in floating point (2e-5 s = 16 x 1.25e-6 s), so the uninterrupted run has a
// sample, and so a block boundary of every integrator, at the same place.
TEST_CASE_TEMPLATE("dem run: N steps equal N/2 steps resumed for N/2 more, bit for bit", K, DEM_INTEGRATOR_KINDS) {
  struct Case {
    const char* name;
    std::vector<std::string> args;
    const char* half;
    const char* full;
  };
  const std::string kind = K::name;
  const std::vector<Case> cases = {
      // Wall, gravity, cohesion: 134 bond events in 4e-5 s, 48 of them after the split.
      {"small paper bed", small_paper(kind, {"output.series_interval=1.25e-6"}), "run.periods=0.002",
       "run.periods=0.004"},
      // The granular gas: the hybrid integrator's event-driven path (97% of particle-steps).
      {"granular gas",
       {"run", source("data/scenes/granular_gas.toml"), "--quiet", "--set", "particles.lattice.counts=[4,4,16]", "--set",
        "domain.x_length=8e-4", "--set", "domain.y_length=8e-4", "--set", "output.series_interval=1e-5", "--set",
        "integrator.kind=" + kind},
       "run.periods=0.02", "run.periods=0.04"},
  };
  for (const Case& c : cases) {
    CAPTURE(std::string(c.name));
    const fs::path full = scratch_file(kind + "_full.h5");
    const fs::path split = scratch_file(kind + "_split.h5");
    auto args = c.args;
    args.insert(args.end(), {"--set", c.full});
    const Finished a = run_dem(with_out(args, full));
    CAPTURE(a.output);
    REQUIRE(a.status() == 0);
    args = c.args;
    args.insert(args.end(), {"--set", c.half});
    const Finished b = run_dem(with_out(args, split));
    CAPTURE(b.output);
    REQUIRE(b.status() == 0);
    const FileContent at_half = read_content(split);
    const double half_steps = attribute_of(split, "integrator_macro_steps");
    const Finished r = run_dem(resume(split, {c.full}));
    CAPTURE(r.output);
    REQUIRE(r.status() == 0);
    const FileContent x = read_content(full), y = read_content(split);
    CHECK(x.complete == 1);
    check_identical(x, y);
    const double steps = attribute_of(full, "integrator_macro_steps");
    CHECK(steps > half_steps);
    CHECK(half_steps > 0.4 * steps);
    MESSAGE(kind << ", " << std::string(c.name) << ": " << steps << " steps, split after " << half_steps << "; "
                 << x.event_lengths.front() << " events (" << at_half.event_lengths.front() << " before the split), "
                 << x.series_lengths.front() << " samples: identical");
  }
}

// Issue 4, point 2.
TEST_CASE("dem run killed with SIGKILL at random moments: every file opens, is incomplete and resumes exactly") {
  const std::vector<std::string> kinds = {"fixed", "multirate", "hybrid"};
  // Dense output: a sample every 63 steps (a flush each), a checkpoint every 5 samples, a
  // snapshot every 10: most of the run's time is spent near the writer.
  auto scene = [&](const std::string& kind) {
    return small_paper(kind, {"output.series_interval=2e-6", "output.checkpoint_interval=1e-5",
                              "output.snapshot_interval=2e-5", std::string("run.periods=") + kKillPeriods});
  };
  std::map<std::string, FileContent> reference;
  std::map<std::string, double> wall;
  for (const std::string& kind : kinds) {
    const fs::path ref = scratch_file("kill_reference_" + kind + ".h5");
    const auto t0 = std::chrono::steady_clock::now();
    const Finished f = run_dem(with_out(scene(kind), ref));
    wall[kind] = seconds_since(t0);
    REQUIRE(f.status() == 0);
    reference[kind] = read_content(ref);
    REQUIRE(reference[kind].complete == 1);
  }
  std::mt19937 random(20261213u);
  int kills = 0, no_file = 0, finished_first = 0, resumes = 0, identical = 0, attempts = 0, from_checkpoint = 0,
      complete_after_kill = 0, group_kills = 0;
  const auto t_start = std::chrono::steady_clock::now();
  for (int trial = 0; trial < kKillTrials && attempts < 4 * kKillTrials; ++attempts) {
    const std::string kind = kinds[static_cast<std::size_t>(trial) % kinds.size()];
    CAPTURE(kind);
    CAPTURE(trial);
    const fs::path out = scratch_file("killed_" + std::to_string(trial) + ".h5");
    std::uniform_real_distribution<double> moment(0.0, wall[kind]);
    // The first kill, at a random moment of the run.
    // Half the first kills go to dem's process group (`kill -9 -PGID` of the job): the
    // writer is in a group of its own, so they must leave the same whole files.
    Launched l = launch(with_out(scene(kind), out));
    const bool whole_group = trial % 4 >= 2;
    std::this_thread::sleep_for(std::chrono::duration<double>(moment(random)));
    ::kill(whole_group ? -l.pid : l.pid, SIGKILL);
    Finished f = collect(l);
    if (!f.killed_by(SIGKILL)) {  // it had finished: not a kill
      ++finished_first;
      continue;
    }
    ++kills;
    group_kills += whole_group;
    if (!fs::exists(out)) {  // killed before the writer created the file: nothing to check
      ++no_file;
      continue;
    }
    FileContent c = read_content(out);
    if (c.opened && c.complete == 1) {
      // Killed after it had sent its last call: the writer finished the file. Then it must
      // be the uninterrupted run's.
      ++complete_after_kill;
      check_identical(reference[kind], c);
      identical += c.data == reference[kind].data;
      ++trial;
      continue;
    }
    check_incomplete_file(c);
    from_checkpoint += c.has_checkpoint;
    // Every other trial: resume, and kill the resumed run too.
    if (trial % 2 == 1) {
      l = launch(resume(out));
      std::this_thread::sleep_for(std::chrono::duration<double>(0.5 * moment(random)));
      ::kill(l.pid, SIGKILL);
      f = collect(l);
      if (f.killed_by(SIGKILL)) {
        ++kills;
        const FileContent second = read_content(out);
        if (second.opened && second.complete == 1)
          ++complete_after_kill;  // killed after its last call; checked against the reference below
        else
          check_incomplete_file(second);
      }
      ++resumes;
    }
    // Resume to the end.
    ++resumes;
    identical += resume_to_end_and_compare(resume(out), out, reference[kind]);
    ++trial;
  }
  MESSAGE(kills << " SIGKILLs (" << group_kills << " of them to the process group, " << no_file << " before the file existed, " << from_checkpoint
                << " files with a checkpoint, " << complete_after_kill
                << " killed after their last call: complete and identical), " << resumes << " resumes, " << identical
                << " resumed runs identical to the uninterrupted one; " << finished_first
                << " launches finished before their kill; reference runs "
                << wall["fixed"] << " / " << wall["multirate"] << " / " << wall["hybrid"] << " s; "
                << seconds_since(t_start) << " s in all");
  CHECK(kills >= kKillTrials);  // every trial killed at least once (a launch that finished first is retried)
  CHECK(identical == kKillTrials);
}

// Issue 11, point 1: the SIGKILL test with 2 threads. The killed and resumed runs use two
// threads, the uninterrupted reference one: the files must be the same bit for bit (results
// do not depend on the thread count, docs/performance.md, "Threads"). The paper's full bed
// (4096 particles, about 12000 listed pairs): large enough for the threaded loops, which the
// 8^3 bed above is not (it runs on one thread whatever --threads says).
#ifdef DEM_TEST_SHORT
constexpr int kThreadKillTrials = 3;
const char* const kThreadKillPeriods = "0.004";
#else
constexpr int kThreadKillTrials = 6;
const char* const kThreadKillPeriods = "0.02";
#endif
TEST_CASE("dem run --threads 2 killed with SIGKILL at random moments resumes to the one-thread run's file exactly") {
  const std::vector<std::string> kinds = {"fixed", "multirate", "hybrid"};
  auto scene = [&](const std::string& kind, const char* threads) {
    std::vector<std::string> a = {"run", source("data/scenes/paper.toml"), "--quiet", "--threads", threads};
    for (const std::string& e : {"integrator.kind=" + kind, std::string("output.series_interval=1e-5"),
                                 std::string("output.checkpoint_interval=5e-5"),
                                 std::string("output.snapshot_interval=1e-4"),
                                 std::string("run.periods=") + kThreadKillPeriods}) {
      a.push_back("--set");
      a.push_back(e);
    }
    return a;
  };
  auto resume_on_2 = [&](const fs::path& out) {
    std::vector<std::string> a = resume(out);
    a.push_back("--threads");
    a.push_back("2");
    return a;
  };
  std::map<std::string, FileContent> reference;
  std::map<std::string, double> wall;
  for (const std::string& kind : kinds) {
    const fs::path ref = scratch_file("thread_kill_reference_" + kind + ".h5");
    const auto t0 = std::chrono::steady_clock::now();
    const Finished f = run_dem(with_out(scene(kind, "1"), ref));
    wall[kind] = seconds_since(t0);
    REQUIRE(f.status() == 0);
    reference[kind] = read_content(ref);
    REQUIRE(reference[kind].complete == 1);
  }
  std::mt19937 random(20261215u);
  int kills = 0, identical = 0, attempts = 0, from_checkpoint = 0, finished_first = 0;
  // The kill moments are drawn from the one-thread run's wall time; on a loaded machine the
  // 2-thread run can be the faster one, so each launch that finishes before its kill
  // shortens the later moments by a quarter (else the attempts could run out).
  double moment_scale = 1.0;
  for (int trial = 0; trial < kThreadKillTrials && attempts < 4 * kThreadKillTrials; ++attempts) {
    const std::string kind = kinds[static_cast<std::size_t>(trial) % kinds.size()];
    CAPTURE(kind);
    CAPTURE(trial);
    const fs::path out = scratch_file("thread_killed_" + std::to_string(trial) + ".h5");
    // Killed between 30 % and 100 % of the one-thread run's wall time: past the writer's start.
    std::uniform_real_distribution<double> moment(0.3 * wall[kind], wall[kind]);
    Launched l = launch(with_out(scene(kind, "2"), out));
    std::this_thread::sleep_for(std::chrono::duration<double>(moment_scale * moment(random)));
    ::kill(l.pid, SIGKILL);
    Finished f = collect(l);
    if (!f.killed_by(SIGKILL)) {  // it had finished: not a kill, try again, earlier
      ++finished_first;
      moment_scale *= 0.75;
      continue;
    }
    if (!fs::exists(out)) continue;       // killed before the file existed: nothing to resume
    ++kills;
    const FileContent c = read_content(out);
    if (c.opened && c.complete == 1) {  // killed after its last call: the writer finished the file
      check_identical(reference[kind], c);
      identical += c.data == reference[kind].data;
    } else {
      check_incomplete_file(c);
      from_checkpoint += c.has_checkpoint;
      identical += resume_to_end_and_compare(resume_on_2(out), out, reference[kind]);
    }
    ++trial;
  }
  MESSAGE(kills << " SIGKILLs of 2-thread runs (" << from_checkpoint << " files with a checkpoint), " << identical
                << " resumed on 2 threads identical to the uninterrupted 1-thread run; " << finished_first
                << " launches finished before their kill; reference runs "
                << wall["fixed"] << " / " << wall["multirate"] << " / " << wall["hybrid"] << " s");
  CHECK(identical == kThreadKillTrials);
}

// Issue 4, point 3: SIGINT and SIGTERM.
TEST_CASE("dem run stopped by SIGINT or SIGTERM writes a checkpoint, exits 130 / 143 with a message, and resumes exactly") {
  // A checkpoint only at t = 0 on schedule (every 100 samples = 1e-3 s, after the end): the
  // checkpoint the resume starts from is the one the signal wrote.
  const auto args = small_paper("fixed", {"output.series_interval=1e-5", "run.periods=0.05"});
  const fs::path ref = scratch_file("signal_reference.h5");
  const auto t0 = std::chrono::steady_clock::now();
  REQUIRE(run_dem(with_out(args, ref)).status() == 0);
  const double wall = seconds_since(t0);
  const FileContent reference = read_content(ref);
  for (const int sig : {SIGINT, SIGTERM}) {
    const std::string name = sig == SIGINT ? "SIGINT" : "SIGTERM";
    CAPTURE(name);
    const fs::path out = scratch_file("signal_" + name + ".h5");
    Finished f;
    for (double delay = 0.5 * wall; delay > 1e-3; delay *= 0.5) {  // until the signal lands mid-run
      const Launched l = launch(with_out(args, out));
      std::this_thread::sleep_for(std::chrono::duration<double>(delay));
      ::kill(l.pid, sig);
      f = collect(l);
      if (f.status() != 0) break;
    }
    CAPTURE(f.output);
    CHECK(f.status() == 128 + sig);
    CHECK(f.output.find(name + ": stopped at t = ") != std::string::npos);
    CHECK(f.output.find("with a checkpoint") != std::string::npos);
    CHECK(f.output.find("dem run --resume " + out.string()) != std::string::npos);
    const FileContent c = read_content(out);
    check_incomplete_file(c);
    CHECK(c.series_lengths.front() >= 2);
    REQUIRE(c.has_checkpoint);
    CHECK(c.checkpoint_time > 0.0);
    CHECK(c.checkpoint_time == c.last_sample_time);  // at the last sample, not at t = 0
    const Finished r = run_dem(resume(out));
    CAPTURE(r.output);
    REQUIRE(r.status() == 0);
    check_identical(reference, read_content(out));
    MESSAGE(name << ": stopped at t = " << c.checkpoint_time << " s (" << c.series_lengths.front()
                 << " samples), exit status " << f.status() << "; resumed run identical");
  }
}

// Issue 4, point 3: a full disk, simulated by RLIMIT_FSIZE (any user).
TEST_CASE("dem run on a full disk (RLIMIT_FSIZE): exit status 1, a message, an incomplete file that resumes") {
  const auto args = small_paper("multirate", {"run.periods=0.1", "output.series_interval=1e-5",
                                              "output.snapshot_interval=1e-5", "output.checkpoint_interval=1e-4"});
  const fs::path ref = scratch_file("fsize_reference.h5");
  REQUIRE(run_dem(with_out(args, ref)).status() == 0);
  const FileContent reference = read_content(ref);
  const fs::path out = scratch_file("fsize.h5");
  const rlim_t limit = 1500 * 1024;  // the whole file needs 3.2 MB; the writer keeps 512 kB spare
  const Finished f = run_dem(with_out(args, out), limit);
  CAPTURE(f.output);
  CHECK(f.status() == 1);
  CHECK(f.output.find("no space left") != std::string::npos);
  CHECK(f.output.find("RLIMIT_FSIZE") != std::string::npos);
  CHECK(f.output.find("dem run --resume " + out.string()) != std::string::npos);
  CHECK_FALSE(fs::exists(out.string() + ".damaged"));
  CHECK(fs::file_size(out) <= limit);
  const FileContent c = read_content(out);
  check_incomplete_file(c);
  CHECK(c.has_checkpoint);
  CHECK(c.series_lengths.front() < reference.series_lengths.front());
  const Finished r = run_dem(resume(out));  // room again: no limit
  CAPTURE(r.output);
  REQUIRE(r.status() == 0);
  check_identical(reference, read_content(out));
  MESSAGE("RLIMIT_FSIZE " << limit / 1024 << " kB: stopped with " << c.series_lengths.front() << " of "
                          << reference.series_lengths.front() << " samples, " << fs::file_size(ref) / 1024
                          << " kB needed; resumed without the limit: identical");
}

// The fallback behind the space check: if a write fails anyway (another process filled the
// disk, an I/O error), HDF5 1.10 usually leaves a damaged file (measured without the space
// check, RLIMIT_FSIZE 300 to 2000 kB: 17 of 18 files did not read back whole). The writer
// reads the file back and, if it does not read back, renames it to FILE.h5.damaged: no
// damaged file stays under the output's name.
TEST_CASE("a write that fails inside HDF5 leaves either a whole file or none under the output's name") {
  const auto args = small_paper("fixed", {"run.periods=0.1", "output.series_interval=1e-5",
                                          "output.snapshot_interval=1e-5"});
  int damaged = 0, whole = 0;
  for (const rlim_t kb : {400, 700, 1000, 1300}) {
    CAPTURE(kb);
    const fs::path out = scratch_file("hdf5_failed_" + std::to_string(kb) + ".h5");
    fs::remove(out.string() + ".damaged");
    const Finished f = run_dem(with_out(args, out), kb * 1024, "DEM_TEST_SKIP_SPACE_CHECK");
    CAPTURE(f.output);
    CHECK(f.status() == 1);
    CHECK(f.output.find("File too large") != std::string::npos);
    if (fs::exists(out)) {
      CHECK(f.output.find("read back whole") != std::string::npos);
      check_incomplete_file(read_content(out));
      ++whole;
    } else {
      CHECK(fs::exists(out.string() + ".damaged"));
      CHECK(f.output.find("renamed to " + out.string() + ".damaged") != std::string::npos);
      ++damaged;
    }
  }
  MESSAGE("HDF5 failing inside a flush (no space check): " << damaged << " files damaged and renamed, " << whole
                                                           << " read back whole");
}

// Issue 4, point 3: a really full file system, a 1.1 MB tmpfs (needs root; skipped otherwise).
TEST_CASE("dem run on a full 1.1 MB tmpfs: exit status 1, a message, an incomplete file that resumes once there is room") {
  const fs::path dir = scratch_dir() / "tmpfs";
  fs::create_directories(dir);
  // 1100 kB: the first checkpoint fits beside the first snapshot (with its per-particle
  // extras and the XDMF sidecar, issue 9), the second snapshot does not.
  if (::geteuid() != 0 || ::mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=1100k") != 0) {
    MESSAGE("skipped: cannot mount a tmpfs here (" << std::strerror(errno) << "); the RLIMIT_FSIZE test covers it");
    return;
  }
  struct Unmount {
    fs::path dir;
    ~Unmount() { ::umount2(dir.c_str(), MNT_DETACH); }
  } unmount{dir};
  const auto args = small_paper("fixed", {"run.periods=0.1", "output.snapshot_interval=1e-5"});
  const fs::path ref = scratch_file("tmpfs_reference.h5");
  REQUIRE(run_dem(with_out(args, ref)).status() == 0);
  const FileContent reference = read_content(ref);
  const fs::path out = dir / "full.h5";
  const Finished f = run_dem(with_out(args, out));
  CAPTURE(f.output);
  CHECK(f.status() == 1);
  CHECK(f.output.find("no space left") != std::string::npos);
  CHECK(f.output.find("free on the file system") != std::string::npos);
  const FileContent c = read_content(out);
  check_incomplete_file(c);
  CHECK(c.has_checkpoint);
  CHECK_FALSE(fs::exists(out.string() + ".damaged"));
  REQUIRE(::mount("tmpfs", dir.c_str(), "tmpfs", MS_REMOUNT, "size=64m") == 0);  // room again
  const Finished r = run_dem(resume(out));
  CAPTURE(r.output);
  REQUIRE(r.status() == 0);
  check_identical(reference, read_content(out));
  MESSAGE("1.1 MB tmpfs: stopped with " << c.series_lengths.front() << " of " << reference.series_lengths.front()
                                      << " samples and " << c.snapshots << " of " << reference.snapshots
                                      << " snapshots; resumed on 64 MB: identical");
}

// Bad input since issue 9: found before anything is computed (exit 2), the reason given.
TEST_CASE("dem run with an unusable output path: exit status 2, a message naming it and why, no file") {
  const fs::path not_a_dir = scratch_file("plain_file");
  { std::FILE* f = std::fopen(not_a_dir.c_str(), "w"); std::fclose(f); }
  const struct {
    fs::path out;
    std::string why;
  } cases[] = {{"/nonexistent_dem_dir/x.h5", "folder /nonexistent_dem_dir does not exist"},
               {not_a_dir / "x.h5", not_a_dir.string() + " is not a folder"},
               {scratch_dir(), "it is a folder"}};
  for (const auto& c : cases) {
    CAPTURE(c.out);
    const Finished f = run_dem(with_out(small_paper("fixed", {"run.periods=0.01"}), c.out));
    CAPTURE(f.output);
    CHECK(f.status() == 2);
    CHECK(f.output.find("--out " + c.out.string() + ": " + c.why) != std::string::npos);
    CHECK(f.output.find("particles ") == std::string::npos);  // no run report: nothing was computed
    if (c.out != scratch_dir()) CHECK_FALSE(fs::exists(c.out));
  }
}

TEST_CASE("dem run --resume refuses what it cannot continue exactly") {
  const fs::path done = scratch_file("resume_done.h5");
  REQUIRE(run_dem(with_out(small_paper("fixed", {"run.periods=0.01"}), done)).status() == 0);
  auto status_and = [](const Finished& f, int status, const std::string& text) {
    CAPTURE(f.output);
    CHECK(f.status() == status);
    CHECK(f.output.find(text) != std::string::npos);
  };
  status_and(run_dem(resume(done)), 0, "nothing to do");
  status_and(run_dem(resume(done, {"integrator.kind=multirate"})), 2, "only run.periods or run.time");
  status_and(run_dem(resume(done, {"run.periods=0.005"})), 2, "after the end time");
  status_and(run_dem(resume(scratch_file("absent.h5"))), 2, "no such file");
  const fs::path text = scratch_file("text.h5");
  { std::FILE* f = std::fopen(text.c_str(), "w"); std::fputs("no\n", f); std::fclose(f); }
  status_and(run_dem(resume(text)), 2, "not an HDF5 file");
  status_and(run_dem({"run", source("data/scenes/paper.toml"), "--resume", done.string()}), 2, "not both");
  status_and(run_dem({"run", "--resume", done.string(), "--out", text.string()}), 2, "no --out");
  status_and(run_dem({"run"}), 2, "--resume");
  // Extending a complete run is allowed and continues it (exactness: the first test case).
  status_and(run_dem(resume(done, {"run.periods=0.02"})), 0, "resumed from the checkpoint at t = ");
  CHECK(read_content(done).complete == 1);
}

// Issue 9, points 4, 5 and 2: checkpoints by wall-clock time, the resume's report, and an
// incomplete file refused as an output.
std::vector<std::string> wall_clock_run() {
  return {"run", source("data/scenes/paper.toml"), "--quiet", "--set", "run.periods=0.4"};
}
// Release build only: the case needs a run of several seconds three times over (44 s under
// the sanitizers); the checkpoint it takes is written by the same code as every other
// checkpoint, which the cases above run under the sanitizers.
#ifndef DEM_TEST_SHORT
TEST_CASE("dem run --checkpoint-every 1: a kill -9 after ~4 s loses about a second; the resume says where it resumed") {
  // A sample every 1e-5 s; the simulated-time checkpoints after the end (1 s), so every
  // checkpoint after t = 0 is a wall-clock one.
  std::vector<std::string> args = wall_clock_run();
  args.insert(args.end(), {"--set", "output.series_interval=1e-5", "--set", "output.checkpoint_interval=1"});
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = args;
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  const fs::path ref = scratch_file("wall_clock_reference.h5");
  const auto t0 = std::chrono::steady_clock::now();
  const Finished full = run_dem(with({"--checkpoint-every", "0", "--out", ref.string()}));
  const double wall = seconds_since(t0);
  CAPTURE(full.output);
  REQUIRE(full.status() == 0);
  // The kill after 4 s, or earlier on a machine fast enough to finish before.
  const double kill_after = std::min(4.0, 0.6 * wall);
  REQUIRE_MESSAGE(kill_after > 2.0, "the run is too short for the test: " << wall << " s");
  const FileContent reference = read_content(ref);

  const fs::path out = scratch_file("wall_clock.h5");
  const Launched l = launch(with({"--checkpoint-every", "1", "--out", out.string()}));
  std::this_thread::sleep_for(std::chrono::duration<double>(kill_after));
  ::kill(l.pid, SIGKILL);
  const Finished killed = collect(l);
  CAPTURE(killed.output);
  REQUIRE(killed.killed_by(SIGKILL));
  const FileContent c = read_content(out);
  check_incomplete_file(c);
  REQUIRE(c.has_checkpoint);
  CHECK(c.checkpoint_time > 0.0);
  // Work lost: the simulated time after the checkpoint, in wall seconds at the killed run's
  // own pace (its last sample after kill_after seconds; counting its start-up in the pace
  // overestimates the loss a little). At most the 1 s schedule plus one sample (0.02 to
  // 0.06 s here); allowed 2.5 s for the pace varying within the run on a shared machine.
  const double lost_s = (c.last_sample_time - c.checkpoint_time) / c.last_sample_time * kill_after;
  CHECK(lost_s < 2.5);

  // The file is not replaced by a new run without --force.
  const Finished refused = run_dem(with({"--out", out.string()}));
  CAPTURE(refused.output);
  CHECK(refused.status() == 2);
  CHECK(refused.output.find(out.string() + ": it exists and holds an incomplete run") != std::string::npos);
  CHECK(refused.output.find("--force") != std::string::npos);
  CHECK(refused.output.find("dem run --resume " + out.string()) != std::string::npos);
  CHECK(read_content(out).data == c.data);

  // The resume names the checkpoint and the samples it recomputes.
  const Finished resumed = run_dem(resume(out));
  CAPTURE(resumed.output);
  REQUIRE(resumed.status() == 0);
  const std::string tag = "resumed from the checkpoint at t = ";
  const std::size_t at = resumed.output.find(tag);
  REQUIRE(at != std::string::npos);
  double t = 0.0;
  unsigned long long sample = 0, held = 0, recomputed = 0;
  REQUIRE(std::sscanf(resumed.output.c_str() + at + tag.size(),
                      "%lf s (sample %llu; the file held %llu samples, %llu after the checkpoint are recomputed)", &t,
                      &sample, &held, &recomputed) == 4);
  CHECK(t == doctest::Approx(c.checkpoint_time).epsilon(1e-8));  // printed to 9 digits
  CHECK(held == c.series_lengths.front());
  CHECK(sample >= 1);
  CHECK(recomputed == held - sample);
  check_identical(reference, read_content(out));
  MESSAGE("reference " << wall << " s; killed after " << kill_after << " s with a checkpoint at t = " << c.checkpoint_time << " s ("
                       << sample << " of " << held << " samples), " << lost_s << " s of work lost; resumed run identical");
}
#endif  // DEM_TEST_SHORT
