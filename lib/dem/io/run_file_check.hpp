#pragma once
// Reading a run file back whole: every attribute and every dataset of every group
// (/series, /events, /snapshots/*, /checkpoint/*), so that HDF5 checks the Fletcher32
// checksum of every chunk the writer wrote (docs/output.md, "Checksums"). `dem verify`
// reports the result; `dem run --resume` refuses a file that does not pass.
#include <cstdint>
#include <optional>
#include <string>

namespace dem {

// What a file that reads back whole holds.
struct RunFileContents {
  std::size_t datasets = 0;     // every dataset, empty ones included
  std::size_t with_data = 0;    // datasets with at least one element
  std::size_t checksummed = 0;  // of those, the ones with the Fletcher32 filter
  std::size_t attributes = 0;
  std::uint64_t bytes = 0;      // raw data read, as stored in the file (checksums included)
  int complete = 0;             // the root attribute
};

// Why a file does not pass.
struct RunFileProblem {
  enum class Kind {
    not_a_run_file,  // no such file, not HDF5, not written by dem: bad input
    damaged,         // an object or its data does not read (or reading it crashed HDF5)
  };
  Kind kind = Kind::damaged;
  std::string object;  // full HDF5 path of the first object that failed ("" for the file itself)
  std::string reason;  // e.g. "checksum mismatch (the raw data is damaged)"
  // "object: reason", or the reason alone for the file itself.
  std::string text() const { return object.empty() ? reason : object + ": " + reason; }
};

struct RunFileCheck {
  RunFileContents contents;              // meaningful when there is no problem
  std::optional<RunFileProblem> problem;
};

// Reads `path` whole in this process. HDF5 can crash on a damaged file instead of reporting
// it: use check_run_file_in_child unless a crash does not matter.
RunFileCheck check_run_file(const std::string& path);

// check_run_file in a forked child process. A crash of HDF5 is reported as damage to the
// object the child was reading ("reading it crashed HDF5 (signal 11)"). Not from a process
// with threads running.
RunFileCheck check_run_file_in_child(const std::string& path);

}  // namespace dem
