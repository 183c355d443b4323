// libFuzzer target on the scene parser and validator (docs/reliability.md): arbitrary bytes
// as a scene text, without overrides. A dem::SceneError is the answer to bad input;
// anything else escaping load_scene_text (another exception), a crash, a hang, a leak or a
// sanitizer report is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "dem/scene/scene_loader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)dem::load_scene_text(text, "<fuzz>", {});
  } catch (const dem::SceneError&) {
    // Refused, as bad input must be.
  }
  return 0;
}
