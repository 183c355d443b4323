#include "dem/forces/contact_terms.hpp"

#include <stdexcept>
#include <string>

#include "dem/contact/contact_law.hpp"
#include "dem/contact/law_registry.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/scene/scene_loader.hpp"

namespace dem {

namespace {

// The tangential and rolling laws of a contact, built from the scene's choice; a law that
// cannot be built (std::invalid_argument) becomes a SceneError on its table.
template <class Law>
Law build_part(const Scene& scene, const LawContext& context, const char* table) {
  try {
    return Law::from(context);
  } catch (const std::invalid_argument& e) {
    const std::string key = std::string(table) + ".model";
    throw SceneError(scene.file_of(key), key, e.what());
  }
}

// Calls make(LawTag<T>, LawTag<R>) for the scene's tangential and rolling laws.
template <class Make>
void with_slip_laws(const Scene& scene, Make&& make) {
  const bool found_tangential = visit_law(TangentialLaws{}, scene.tangential.model, [&](auto tangential) {
    const bool found_rolling =
        visit_law(RollingLaws{}, scene.rolling.model, [&](auto rolling) { make(tangential, rolling); });
    if (!found_rolling) throw std::logic_error("unregistered rolling model " + scene.rolling.model);
  });
  if (!found_tangential) throw std::logic_error("unregistered tangential model " + scene.tangential.model);
}

}  // namespace

bool scene_needs_rotation(const Scene& scene) { return !scene.tangential.is_none() || !scene.rolling.is_none(); }

std::unique_ptr<PairTermBase> make_pair_term(const Scene& scene, std::uint32_t a, std::uint32_t b, bool uniform_sizes,
                                             graph::BondNetwork* bonds) {
  const PairModel model = pair_model(scene, a, b);
  const std::string materials = scene.materials[a].name + "-" + scene.materials[b].name;
  const LawContext tangential_context = law_context(scene, scene.tangential, a, b);
  const LawContext rolling_context = law_context(scene, scene.rolling, a, b);
  std::unique_ptr<PairTermBase> term;
  auto make = [&](auto normal_law, auto tangential_tag, auto rolling_tag) {
    using Tangential = typename decltype(tangential_tag)::type;
    using Rolling = typename decltype(rolling_tag)::type;
    using Law = ContactLaw<decltype(normal_law), Tangential, Rolling>;
    Law law{normal_law, build_part<Tangential>(scene, tangential_context, "contact.tangential"),
            build_part<Rolling>(scene, rolling_context, "contact.rolling")};
    term = std::make_unique<PairTerm<Law>>(Law::name() + " " + materials, std::move(law), model.scales, uniform_sizes,
                                           Law::kBonding ? bonds : nullptr);
  };
  with_slip_laws(scene, [&](auto tangential, auto rolling) {
    if (model.jkr)
      make(HertzJkr(*model.jkr), tangential, rolling);
    else if (model.hertz)
      make(Hertz(*model.hertz), tangential, rolling);
    else
      make(LinearSpringDashpot(*model.linear), tangential, rolling);
  });
  return term;
}

std::unique_ptr<BottomWall> make_bottom_wall(const Scene& scene, std::unique_ptr<const WallMotion> motion,
                                             const std::vector<std::size_t>& particles_of_material,
                                             const std::vector<bool>& uniform_by_material,
                                             std::size_t particle_count) {
  const bool friction = scene.bottom_wall->friction;
  const ContactModelChoice none;
  const ContactModelChoice& tangential = friction ? scene.tangential : none;
  const ContactModelChoice& rolling = friction ? scene.rolling : none;
  std::unique_ptr<BottomWall> wall;
  auto make = [&](auto normal_tag, auto tangential_tag, auto rolling_tag) {
    using Normal = typename decltype(normal_tag)::type;
    using Tangential = typename decltype(tangential_tag)::type;
    using Rolling = typename decltype(rolling_tag)::type;
    using Law = ContactLaw<Normal, Tangential, Rolling>;
    // One law per material; a material no particle has takes the first used one's (never evaluated).
    std::vector<Law> laws;
    std::size_t first_used = 0;
    while (first_used + 1 < particles_of_material.size() && particles_of_material[first_used] == 0) ++first_used;
    auto law_of = [&](std::uint32_t m) {
      const PairModel model = wall_model(scene, m);
      const auto normal = [&] {
        if constexpr (std::is_same_v<Normal, Hertz>) return Hertz(*model.hertz);
        else return LinearSpringDashpot(*model.linear);
      }();
      return Law{normal,
                 build_part<Tangential>(scene, law_context(scene, tangential, m, std::nullopt), "contact.tangential"),
                 build_part<Rolling>(scene, law_context(scene, rolling, m, std::nullopt), "contact.rolling")};
    };
    const Law first = law_of(static_cast<std::uint32_t>(first_used));
    for (std::uint32_t m = 0; m < scene.materials.size(); ++m)
      laws.push_back(m == first_used || particles_of_material[m] == 0 ? first : law_of(m));
    wall = std::make_unique<BottomWallOf<Law>>(std::move(motion), std::move(laws), uniform_by_material, particle_count);
  };
  const bool found_tangential = visit_law(TangentialLaws{}, tangential.model, [&](auto t) {
    visit_law(RollingLaws{}, rolling.model, [&](auto r) {
      if (scene.bottom_wall->normal == NormalLawKind::hertz)
        make(LawTag<Hertz>{}, t, r);
      else
        make(LawTag<LinearSpringDashpot>{}, t, r);
    });
  });
  if (!found_tangential || !wall) throw std::logic_error("unregistered wall law");
  return wall;
}

}  // namespace dem
