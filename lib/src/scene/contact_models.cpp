// [contact.tangential] and [contact.rolling] (docs/scene.md): a model chosen by name and the
// parameters it declares, read from the contact law catalog (dem/contact/law_catalog.hpp).
// Nothing here knows a law by name but "none": a law registered in the catalog is readable
// from a scene, its defaults written into the resolved scene, without a change here.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "sections.hpp"

namespace dem::scene_reader {
namespace {

constexpr const char* kNoModel = "none";

// The slot's table: its models and every key any of them declares (the schema accepts the
// union; read_contact_model refuses a key the chosen model does not declare).
Schema::Entry model_table(std::string_view name, LawSlot slot) {
  Entries keys = {{"model", leaf()}};
  for (const LawInfo& law : registered_laws(slot)) {
    for (const LawParameter& p : law.parameters) {
      const bool known = std::any_of(keys.begin(), keys.end(), [&](const Schema::Entry& e) { return e.key == p.key; });
      if (!known) keys.push_back({std::string(p.key), leaf()});
    }
  }
  return {std::string(name), table(std::move(keys))};
}

// The unit as the number readers take it: "" for a pure number.
std::string_view reader_unit(const LawParameter& p) { return p.unit == "1" ? std::string_view{} : p.unit; }

// The accepted range as a condition. An inclusive range cannot say "> 0": a lowest value of
// the smallest normal double (or below it, above 0) is read as "> 0".
std::string range_text(const LawParameter& p) {
  const std::string key(p.key);
  const bool above_zero = p.lowest > 0.0 && p.lowest <= std::numeric_limits<double>::min();
  const std::string low = above_zero ? fmt::format("{} > 0", key) : fmt::format("{} >= {}", key, num(p.lowest));
  if (std::isinf(p.highest)) return low;
  if (std::isinf(p.lowest)) return fmt::format("{} <= {}", key, num(p.highest));
  return fmt::format("{} <= {} <= {}", num(p.lowest), key, num(p.highest));
}

std::string parameter_list(const LawInfo& law) {
  std::string out;
  for (const LawParameter& p : law.parameters) out += fmt::format("{}{}", out.empty() ? "" : ", ", p.key);
  return out;
}

}  // namespace

Entries contact_model_schema() {
  return {model_table("tangential", LawSlot::tangential), model_table("rolling", LawSlot::rolling)};
}

ContactModelChoice read_contact_model(const Node& contact, std::string_view name, LawSlot slot) {
  std::vector<std::string> names;
  for (const LawInfo& law : registered_laws(slot)) names.emplace_back(law.name);
  const Node t = contact.ensure_table(name);
  ContactModelChoice c;
  c.model = choice(t, "model", names, kNoModel);
  const LawInfo* law = find_law(slot, c.model);
  if (law == nullptr) t.fail("model", fmt::format("model {} is not in the law catalog", quoted_string(c.model)));
  // A key of another model: refused, naming the chosen model's keys.
  for (const auto& entry : t.v->as_table()) {
    const std::string& k = entry.first;  // (a structured binding: clang 14 cannot capture it)
    if (k == "model") continue;
    const bool declared = std::any_of(law->parameters.begin(), law->parameters.end(),
                                      [&](const LawParameter& p) { return p.key == k; });
    if (!declared) {
      t.fail_derived(k, {t.key("model")},
                     law->parameters.empty()
                         ? fmt::format("{} is not a parameter of model {}, which has none", t.key(k),
                                       quoted_string(c.model))
                         : fmt::format("{} is not a parameter of model {}; its parameters are: {}", t.key(k),
                                       quoted_string(c.model), parameter_list(*law)));
    }
  }
  for (const LawParameter& p : law->parameters) {
    const std::string_view unit = reader_unit(p);
    const std::string key(p.key);
    double value = 0.0;
    if (p.required()) {
      if (!t.has(key)) {
        t.fail_derived(key, {t.key("model")},
                       fmt::format("missing: model {} requires {} ({}{}{}, {})", quoted_string(c.model), key,
                                   p.meaning, unit.empty() ? "" : " in ", unit, range_text(p)));
      }
      value = req_number(t, key, unit);
    } else {
      value = number_or(t, key, unit, p.default_value);
    }
    require(value >= p.lowest && value <= p.highest, t, key,
            fmt::format("{} of model {} with {}", p.meaning, quoted_string(c.model), range_text(p)), value);
    c.parameters.emplace_back(key, value);
  }
  return c;
}

}  // namespace dem::scene_reader
