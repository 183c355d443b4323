// [domain] (the periodic box) and [gravity] (docs/scene.md).
#include "sections.hpp"

namespace dem::scene_reader {

Entries domain_schema() {
  return {
      {"domain", table({{"x_length", leaf()}, {"y_length", leaf()}})},
      {"gravity", table({{"acceleration", leaf()}})},
  };
}

void read_domain(SceneBuild& b) {
  Scene& s = b.scene;
  const Node domain = b.top.required_table("domain");
  s.x_length_m = positive(domain, "x_length", req_number(domain, "x_length", "m"), "length in m");
  s.y_length_m = positive(domain, "y_length", req_number(domain, "y_length", "m"), "length in m");

  if (auto g = b.top.table("gravity")) {
    s.gravity_m_per_s2 =
        non_negative(*g, "acceleration", req_number(*g, "acceleration", "m/s^2"), "acceleration in m/s^2");
  }
}

}  // namespace dem::scene_reader
