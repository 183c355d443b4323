#pragma once
// The checks `dem run` makes on its output paths (the .h5 file, the --log file) before it
// computes anything: the folder exists and is writable, the name is not a folder, and an
// existing run file is not replaced without --force (docs/reliability.md).
#include <optional>
#include <string>

namespace dem {

// Why nothing can be written at `path`, as "folder nodir does not exist", or nothing.
// `path` in messages is as the user gave it.
std::optional<std::string> folder_problem(const std::string& path);

// Why the folder `dir` cannot be used for output (created if missing, with its parents), or
// nothing: it is not a folder or not writable, or the nearest existing parent is not.
std::optional<std::string> output_folder_problem(const std::string& dir);

// Why `dem run` must not write its run file at `path`, or nothing: folder_problem(), a
// folder under that name, or (unless `force`) an existing file, described (a complete or
// incomplete run, or not a run file) with the ways out. Forks a child to read an existing
// file (HDF5 may crash on a damaged one): call it before any thread is started.
std::optional<std::string> run_file_problem(const std::string& path, bool force);

}  // namespace dem
