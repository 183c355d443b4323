#pragma once
// Where `dem` finds its own data (the scenes of data/scenes/ and the report scripts of
// tools/), whatever the current folder: installed, <exe>/../share/dem/{scenes,tools};
// in the build tree, the source tree it was built from (data/scenes, tools). A path the
// user gives on the command line is not looked up here: it is relative to the current
// folder as usual.
#include <filesystem>
#include <optional>
#include <string>

namespace dem {

struct DataPaths {
  std::filesystem::path scenes;  // paper.toml, settling.toml, granular_gas.toml, ...
  std::filesystem::path tools;   // report_breakage.py, plot_work_precision.py, ...
  std::string scene(const std::string& name) const { return (scenes / name).string(); }
  std::string tool(const std::string& name) const { return (tools / name).string(); }
};

// The installed data next to the running executable, else the source tree's; nothing if
// neither exists. `looked_in` (if given) receives the places tried, for a message.
std::optional<DataPaths> find_data_paths(std::string* looked_in = nullptr);

}  // namespace dem
