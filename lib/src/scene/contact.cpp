// [contact] (docs/scene.md): the linear spring-dashpot of the pairs that are not JKR pairs,
// and [contact.jkr] for the cohesive ones.
#include "sections.hpp"

namespace dem::scene_reader {

Entries contact_schema() {
  return {
      {"contact", table({{"linear", table({{"stiffness", leaf()}, {"restitution", leaf()}})},
                         {"jkr", table({{"rupture", leaf()},
                                        {"damping", leaf()},
                                        {"restitution", leaf()},
                                        {"modulus_mixing", leaf()}})}})},
  };
}

void read_contact(SceneBuild& b) {
  Scene& s = b.scene;
  Reporter& rep = b.rep;
  const Material* cohesive = s.cohesive_material();
  std::vector<std::string> cohesive_flags;  // materials.NAME.cohesive of every material
  for (const Material& m : s.materials) cohesive_flags.push_back(material_keys(m.name, {"cohesive"}).front());

  // [contact]
  const Node contact = b.top.required_table("contact");
  const Node linear = contact.required_table("linear");
  s.linear.stiffness_n_per_m =
      positive(linear, "stiffness", req_number(linear, "stiffness", "N/m"), "stiffness in N/m");
  s.linear.restitution = restitution(linear, "restitution", req_number(linear, "restitution", ""));

  if (auto jkr = contact.table("jkr")) {
    if (cohesive == nullptr) {
      rep.fail_derived(jkr->path, jkr->v, cohesive_flags,
          "[contact.jkr] is given but no material is cohesive; remove it or set cohesive = true on a "
          "material");
    }
    JkrContactSettings j;
    j.rupture = choice(*jkr, "rupture", {"force_minimum", "fixed_grip"}, "force_minimum") == "fixed_grip"
                    ? RuptureCriterion::fixed_grip
                    : RuptureCriterion::force_minimum;
    j.damping =
        choice(*jkr, "damping", {"tsuji", "none"}, "tsuji") == "none" ? JkrDamping::none : JkrDamping::tsuji;
    if (j.damping == JkrDamping::tsuji) {
      j.restitution = restitution(*jkr, "restitution", number_or(*jkr, "restitution", "", 0.9));
    } else if (jkr->has("restitution")) {
      jkr->fail_derived(
          "restitution", {jkr->key("damping")},
          "given with damping = \"none\", where it would be unused; remove it or use damping = \"tsuji\"");
    }
    const std::string mixing = choice(*jkr, "modulus_mixing", {"standard", "paper_text"}, "standard");
    j.modulus_mixing = mixing == "paper_text" ? ModulusMixing::paper_text : ModulusMixing::standard;
    if (j.modulus_mixing == ModulusMixing::paper_text) {
      for (const Material& m : s.materials) {
        if (m.cohesive && (m.youngs_modulus_pa != cohesive->youngs_modulus_pa ||
                           m.poisson_ratio != cohesive->poisson_ratio)) {
          jkr->fail_derived(
              "modulus_mixing",
              joined(material_keys(cohesive->name, {"youngs_modulus", "poisson_ratio"}),
                     material_keys(m.name, {"youngs_modulus", "poisson_ratio"})),
              fmt::format("\"paper_text\" needs all cohesive materials to have equal youngs_modulus and "
                          "poisson_ratio, but {} and {} differ; use \"standard\"",
                          quoted_string(cohesive->name), quoted_string(m.name)));
        }
      }
    }
    s.jkr = j;
  } else if (cohesive != nullptr) {
    rep.fail_derived(contact.key("jkr"), contact.v, material_keys(cohesive->name, {"cohesive"}),
             fmt::format("missing: material {} is cohesive, so the scene needs [contact.jkr]",
                         quoted_string(cohesive->name)));
  }

}

}  // namespace dem::scene_reader
