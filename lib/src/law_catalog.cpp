// TEST STAND-IN, drop at merge: the lead's lib/src/law_catalog.cpp replaces this file. It
// declares the laws the scene reader's tests name, with the parameters the lead announced
// (tangential: linear_coulomb; rolling: sds), so that [contact.tangential] and
// [contact.rolling] can be read and tested before the laws exist.
#include "dem/contact/law_catalog.hpp"

#include <array>
#include <limits>

namespace dem {
namespace {

constexpr std::array<LawParameter, 3> kLinearCoulomb = {{
    {"friction", "1", kRequired, 0.0, kUnbounded, "Coulomb friction coefficient"},
    {"stiffness", "N/m", kRequired, std::numeric_limits<double>::min(), kUnbounded, "tangential spring stiffness"},
    {"damping", "kg/s", 0.0, 0.0, kUnbounded, "tangential dashpot coefficient"},
}};
constexpr std::array<LawParameter, 3> kSds = {{
    {"stiffness", "N/m", kRequired, 0.0, kUnbounded, "rolling spring stiffness"},
    {"damping", "kg/s", 0.0, 0.0, kUnbounded, "rolling dashpot coefficient"},
    {"friction", "1", kRequired, 0.0, kUnbounded, "rolling friction coefficient"},
}};

constexpr std::array<LawInfo, 2> kTangential = {{
    {"none", "no tangential force", {}},
    {"linear_coulomb", "linear spring-dashpot capped by Coulomb friction", kLinearCoulomb},
}};
constexpr std::array<LawInfo, 2> kRolling = {{
    {"none", "no rolling resistance", {}},
    {"sds", "spring-dashpot-slider rolling resistance", kSds},
}};

}  // namespace

std::span<const LawInfo> registered_laws(LawSlot slot) {
  return slot == LawSlot::tangential ? std::span<const LawInfo>(kTangential) : std::span<const LawInfo>(kRolling);
}

const LawInfo* find_law(LawSlot slot, std::string_view name) {
  for (const LawInfo& law : registered_laws(slot))
    if (law.name == name) return &law;
  return nullptr;
}

}  // namespace dem
