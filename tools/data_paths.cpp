#include "data_paths.hpp"

#include <system_error>

#ifndef DEM_SOURCE_DIR
#define DEM_SOURCE_DIR ""
#endif

namespace dem {

namespace fs = std::filesystem;

namespace {

bool holds_data(const DataPaths& p) {
  std::error_code ec;
  return fs::is_regular_file(p.scenes / "paper.toml", ec) && fs::is_directory(p.tools, ec);
}

}  // namespace

std::optional<DataPaths> find_data_paths(std::string* looked_in) {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  std::string tried;
  // Installed first: an installed dem must not use the tree it was built from, which may
  // have moved on (or gone) since.
  if (!ec) {
    const fs::path share = exe.parent_path().parent_path() / "share" / "dem";
    const DataPaths installed{share / "scenes", share / "tools"};
    if (holds_data(installed)) return installed;
    tried = share.string();
  }
  const fs::path source(DEM_SOURCE_DIR);
  if (!source.empty()) {
    const DataPaths tree{source / "data" / "scenes", source / "tools"};
    if (holds_data(tree)) return tree;
    tried += (tried.empty() ? "" : " and ") + source.string();
  }
  if (looked_in) *looked_in = tried;
  return std::nullopt;
}

}  // namespace dem
