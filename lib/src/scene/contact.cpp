// [contact] (docs/scene.md): the normal law of the pairs that are not JKR pairs (the linear
// spring-dashpot, [contact.linear], or Hertz, [contact.hertz]), [contact.jkr] for the
// cohesive ones, and the tangential and rolling models (contact_models.cpp).
#include <optional>

#include "sections.hpp"

namespace dem::scene_reader {

Entries contact_schema() {
  Entries children = {
      {"normal", leaf()},
      {"linear", table({{"stiffness", leaf()}, {"restitution", leaf()}})},
      {"hertz", table({{"restitution", leaf()}})},
      {"jkr", table({{"rupture", leaf()}, {"damping", leaf()}, {"restitution", leaf()}, {"modulus_mixing", leaf()}})},
  };
  for (Schema::Entry& e : contact_model_schema()) children.push_back(std::move(e));
  return {{"contact", table(std::move(children))}};
}

namespace {

// [contact] normal = "hertz": every material needs its elastic constants (E* and the
// effective radius of each pair come from them).
void require_elastic_constants(const SceneBuild& b) {
  const Node materials = *b.top.table("materials");
  for (const Material& m : b.scene.materials) {
    const Node node = *materials.table(m.name);
    for (const char* k : {"youngs_modulus", "poisson_ratio"}) {
      if (!node.has(k)) {
        node.fail_derived(k, {"contact.normal"},
                          fmt::format("missing: required when contact.normal = \"hertz\" ({})",
                                      std::string_view(k) == "youngs_modulus" ? "Young's modulus in Pa, > 0"
                                                                              : "-1 < nu < 0.5"));
      }
    }
  }
}

}  // namespace

void read_contact(SceneBuild& b) {
  Scene& s = b.scene;
  Reporter& rep = b.rep;
  const Material* cohesive = s.cohesive_material();
  std::vector<std::string> cohesive_flags;  // materials.NAME.cohesive of every material
  for (const Material& m : s.materials) cohesive_flags.push_back(material_keys(m.name, {"cohesive"}).front());

  // [contact]
  const Node contact = b.top.required_table("contact");
  s.normal_law = choice(contact, "normal", {"linear_spring_dashpot", "hertz"}, "linear_spring_dashpot") == "hertz"
                     ? NormalLawKind::hertz
                     : NormalLawKind::linear_spring_dashpot;
  const bool hertz = s.normal_law == NormalLawKind::hertz;
  // [contact.linear]: the normal law unless contact.normal = "hertz"; with "hertz" it may
  // still be given, and its stiffness is then the default of a linear wall's.
  const std::optional<Node> linear = hertz ? contact.table("linear") : contact.required_table("linear");
  if (linear) {
    s.linear.stiffness_n_per_m =
        positive(*linear, "stiffness", req_number(*linear, "stiffness", "N/m"), "stiffness in N/m");
    s.linear.restitution = restitution(*linear, "restitution", req_number(*linear, "restitution", ""));
  }
  if (hertz) {
    require_elastic_constants(b);
    const Node hertz_table = contact.ensure_table("hertz");
    s.hertz.restitution = restitution(hertz_table, "restitution", number_or(hertz_table, "restitution", "", 1.0));
  } else if (auto hertz_table = contact.table("hertz")) {
    b.rep.fail_derived(hertz_table->path, hertz_table->v, {contact.key("normal")},
                       "[contact.hertz] is given with contact.normal = \"linear_spring_dashpot\", where it would be "
                       "unused; remove it or set contact.normal = \"hertz\"");
  }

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

  s.tangential = read_contact_model(contact, "tangential", LawSlot::tangential);
  s.rolling = read_contact_model(contact, "rolling", LawSlot::rolling);

}

}  // namespace dem::scene_reader
