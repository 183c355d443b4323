#include "output_file_check.hpp"

#include <unistd.h>

#include <filesystem>
#include <fmt/format.h>
#include <system_error>

#include "dem/io/run_writer.hpp"

namespace dem {

namespace fs = std::filesystem;

std::optional<std::string> folder_problem(const std::string& path) {
  fs::path folder = fs::path(path).parent_path();
  const std::string shown = folder.empty() ? std::string("(the current folder)") : folder.string();
  if (folder.empty()) folder = ".";
  std::error_code ec;
  const fs::file_status status = fs::status(folder, ec);
  if (!fs::exists(status)) return fmt::format("folder {} does not exist", shown);
  if (!fs::is_directory(status)) return fmt::format("{} is not a folder", shown);
  // access() answers for the real user, as the later create will be made.
  if (::access(folder.c_str(), W_OK | X_OK) != 0) return fmt::format("folder {} is not writable", shown);
  return std::nullopt;
}

std::optional<std::string> output_folder_problem(const std::string& dir) {
  fs::path at = fs::absolute(dir);
  std::error_code ec;
  while (!fs::exists(at, ec) && at.has_parent_path() && at.parent_path() != at) at = at.parent_path();
  if (!fs::is_directory(at, ec)) return fmt::format("{} is not a folder", at.string());
  if (::access(at.c_str(), W_OK | X_OK) != 0) return fmt::format("folder {} is not writable", at.string());
  return std::nullopt;
}

std::optional<std::string> run_file_problem(const std::string& path, bool force) {
  if (auto problem = folder_problem(path)) return problem;
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (fs::is_directory(status)) return std::string("it is a folder; give a file name");
  if (!fs::exists(status) || force) return std::nullopt;
  const std::string replace = "give --force to replace it";
  if (!fs::is_regular_file(status)) return fmt::format("it exists and is not a regular file; {}", replace);
  // What the file holds, read in a child first (a damaged file can crash HDF5).
  if (const auto unreadable = read_problem_in_child(path, false)) {
    const bool locked = unreadable->find("unable to lock file") != std::string::npos;
    return fmt::format("it exists and is not a run file that can be continued ({}{}); {}", *unreadable,
                       locked ? "; is a dem run still writing it?" : "", replace);
  }
  const RunFile file = read_run_file(path);
  if (file.complete == 1)
    return fmt::format(
        "it exists and holds a complete run ({} samples); {}, or extend it with: dem run --resume {} --set "
        "run.periods=...",
        file.series_length, replace, path);
  return fmt::format("it exists and holds an incomplete run ({} samples{}); {}, or continue it with: dem run --resume {}",
                     file.series_length,
                     file.checkpoint ? fmt::format(", a checkpoint at t = {:.6g} s", file.checkpoint->run.real("time"))
                                     : std::string(", no checkpoint"),
                     replace, path);
}

}  // namespace dem
