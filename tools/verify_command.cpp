// `dem verify RUN.h5`: read a run file back whole, every checksum checked
// (docs/output.md, "Checksums and dem verify").
#include <cstdio>
#include <string>

#include "commands.hpp"
#include "dem/io/run_file_check.hpp"

namespace dem {

int verify_command(const VerifyRequest& request) {
  const char* path = request.path.c_str();
  // In a child: HDF5 can crash on a damaged file instead of reporting it.
  const RunFileCheck result = check_run_file_in_child(request.path);
  if (result.problem) {
    const RunFileProblem& p = *result.problem;
    const bool locked = p.reason.find("unable to lock file") != std::string::npos;
    std::fprintf(stderr, "dem verify: %s: %s%s\n", path, p.text().c_str(),
                 locked ? " (is a dem run still writing it?)" : "");
    if (p.kind == RunFileProblem::Kind::not_a_run_file) return 2;
    return 1;
  }
  const RunFileContents& c = result.contents;
  std::string checksums;
  if (c.checksummed == c.with_data)
    checksums = "all checksums match";
  else if (c.checksummed == 0)
    checksums = "no checksums: written by an older dem; read back whole";
  else
    checksums = std::to_string(c.checksummed) + " of " + std::to_string(c.with_data) +
                " datasets with data have checksums, all match (the others were written by an older dem); read back "
                "whole";
  std::printf("%s: %zu datasets, %zu attributes, %.1f MB read, %s (complete = %d)\n", path, c.datasets, c.attributes,
              static_cast<double>(c.bytes) / 1e6, checksums.c_str(), c.complete);
  return 0;
}

}  // namespace dem
