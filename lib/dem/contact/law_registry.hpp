#pragma once
// The registered contact laws: the lines that make a law available to scenes. A new law is
// its own header (its name, parameters, history and force; see docs/architecture.md, "Adding
// a contact law") plus its line here. Scenes select them by name ([contact] normal,
// [contact.tangential] model, [contact.rolling] model; docs/scene.md); every combination of
// a normal, a tangential and a rolling law is compiled into the pair loop.
#include <string_view>

#include "dem/contact/hertz.hpp"
#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_coulomb.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/contact/mindlin_no_slip.hpp"
#include "dem/contact/no_tangential.hpp"
#include "dem/contact/rolling_sds.hpp"

namespace dem {

template <class... Laws>
struct LawList {};

// Normal laws: the law of non-cohesive pairs and of the wall is chosen by [contact] normal,
// Hertz-JKR acts between two cohesive particles.
using NormalLaws = LawList<LinearSpringDashpot, Hertz, HertzJkr>;

// Tangential laws ([contact.tangential] model), one per line.
using TangentialLaws = LawList<
    NoTangential,
    MindlinNoSlip,
    LinearCoulomb>;

// Rolling-resistance laws ([contact.rolling] model), one per line.
using RollingLaws = LawList<
    NoRolling,
    RollingSds>;

template <class Law>
struct LawTag {
  using type = Law;
};

// Calls f(LawTag<L>{}) for the law L of `list` named `name`; returns whether one is.
template <class... Laws, class F>
bool visit_law(LawList<Laws...>, std::string_view name, F&& f) {
  bool found = false;
  ((!found && Laws::kName == name ? (f(LawTag<Laws>{}), found = true) : false), ...);
  return found;
}

}  // namespace dem
