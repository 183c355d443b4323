#include <fmt/format.h>

#include "dem/integrators/integrator.hpp"
#include "dem/integrators/velocity_verlet.hpp"
#include "dem/scene/scene_loader.hpp"

namespace dem {

std::unique_ptr<Integrator> make_integrator(const Scene& scene, const System& system) {
  const double dt = scene.dt_s.value_or(system.default_time_step());
  if (!(dt < system.stability_limit())) {
    throw SceneError(scene.source_path, "integrator.dt",
                     fmt::format("{:.4g} s is above the velocity-Verlet stability limit {:.4g} s (2/omega of the "
                                 "stiffest linear contact, t_c = {:.4g} s); use at most t_c/10",
                                 dt, system.stability_limit(), system.shortest_contact_time()));
  }
  switch (scene.integrator) {
    case IntegratorKind::fixed:
      return std::make_unique<VelocityVerlet>(dt, system.time());
    case IntegratorKind::multirate:
    case IntegratorKind::hybrid:
      break;  // being built (issue 3)
  }
  throw SceneError(scene.source_path, "integrator.kind", "unknown integrator");
}

}  // namespace dem
