#include <fmt/format.h>

#include "dem/integrators/integrator.hpp"
#include "dem/integrators/hybrid.hpp"
#include "dem/integrators/multirate.hpp"
#include "dem/integrators/velocity_verlet.hpp"
#include "dem/scene/scene_loader.hpp"

namespace dem {

std::unique_ptr<Integrator> make_integrator(const Scene& scene, System& system) {
  const double dt = scene.dt_s.value_or(system.default_time_step());
  if (!(dt < system.stability_limit())) {
    // The limit comes from the stiffest linear contact: an override of a stiffness or a density
    // is what to blame when integrator.dt is the file's.
    std::vector<std::string> others = {"contact.linear.stiffness", "walls.bottom.stiffness"};
    for (const Material& m : scene.materials) others.push_back("materials." + m.name + ".density");
    const std::string key = scene.blamed_key("integrator.dt", others);
    throw SceneError(scene.file_of(key), key,
                     fmt::format("{:.4g} s is above the velocity-Verlet stability limit {:.4g} s (2/omega of the "
                                 "stiffest linear contact, t_c = {:.4g} s); use at most t_c/10",
                                 dt, system.stability_limit(), system.shortest_contact_time()));
  }
  switch (scene.integrator) {
    case IntegratorKind::fixed:
      return std::make_unique<VelocityVerlet>(dt, system.time());
    case IntegratorKind::multirate:
    case IntegratorKind::hybrid: {
      MultirateSettings settings;
      settings.base_step_s = dt;
      // Default ceiling: 100 base steps (the free-flight prediction and the skin usually
      // bound the step first).
      settings.max_step_s = scene.max_dt_s.value_or(100.0 * dt);
      settings.substeps.tolerance = scene.tolerance;
      settings.substeps.min_step_s = scene.min_dt_s;
      settings.substeps.max_step_s = settings.max_step_s;
      if (scene.integrator == IntegratorKind::hybrid) return std::make_unique<Hybrid>(system, settings);
      return std::make_unique<Multirate>(system, settings);
    }
  }
  throw SceneError(scene.source_path, "integrator.kind", "unknown integrator");
}

}  // namespace dem
