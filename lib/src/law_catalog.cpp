#include "dem/contact/law_catalog.hpp"

#include <vector>

#include "dem/contact/law_registry.hpp"

namespace dem {

namespace {

template <class... Laws>
std::vector<LawInfo> catalog(LawList<Laws...>) {
  return {LawInfo{Laws::kName, Laws::kSummary, Laws::kParameters}...};
}

}  // namespace

std::span<const LawInfo> registered_laws(LawSlot slot) {
  static const std::vector<LawInfo> tangential = catalog(TangentialLaws{});
  static const std::vector<LawInfo> rolling = catalog(RollingLaws{});
  return slot == LawSlot::tangential ? tangential : rolling;
}

const LawInfo* find_law(LawSlot slot, std::string_view name) {
  for (const LawInfo& law : registered_laws(slot))
    if (law.name == name) return &law;
  return nullptr;
}

}  // namespace dem
