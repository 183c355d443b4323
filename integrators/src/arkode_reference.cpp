#include "dem/integrators/arkode_reference.hpp"

#include <arkode/arkode_erkstep.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fmt/format.h>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "dem/contact/hertz_jkr.hpp"
#include "dem/contact/linear_spring_dashpot.hpp"
#include "dem/contact/pair_models.hpp"
#include "dem/forces/contact_terms.hpp"
#include "dem/forces/walls.hpp"
#include "dem/forces/wall_motion.hpp"
#include "dem/periodic_box.hpp"

namespace dem {

namespace {

constexpr double kUnitRoundoff = std::numeric_limits<double>::epsilon();  // SUNDIALS' uround

int sign_of(double x) { return (x > 0.0) - (x < 0.0); }

// A coordinate wrapped into [0, length), as the engine stores it.
double into_box(double x, double length) {
  double wrapped = x - length * std::floor(x / length);
  if (wrapped >= length) wrapped -= length;  // floor round-off at the upper edge
  return std::max(wrapped, 0.0);
}

}  // namespace

struct ArkodeReference::Impl {
  // One root component per pair (i < j, in lexicographic order), then one per particle
  // for the bottom wall if the scene has one.
  struct Pair {
    std::uint32_t i = 0, j = 0;
    Vec3 base_m;  // x0_i - x0_j, minimum image
    double contact_distance_m = 0.0;
    std::optional<HertzJkr> jkr;                // set for a cohesive pair
    std::optional<LinearSpringDashpot> linear;  // set otherwise
  };
  struct Geometry {
    Vec3 n, v_rel, a_rel;
    double r = 0.0, overlap = 0.0, normal_velocity = 0.0;
  };
  // A located root of component k: the event time, and the first time after it (on the
  // root's new side) where the integration restarts.
  struct Crossing {
    std::size_t k = 0;
    double t_event = 0.0, t_after = 0.0;
  };

  ReferenceSettings settings;
  std::size_t n = 0;
  double lx = 0.0, ly = 0.0;
  std::vector<Vec3> x0;
  std::vector<double> radius, inverse_mass, mass;
  double gravity = 0.0;
  std::unique_ptr<const WallMotion> wall;  // null without a bottom wall
  std::optional<LinearSpringDashpot> wall_law;
  std::vector<Pair> pairs;
  std::vector<std::uint8_t> active;  // per component: in contact (linear, wall) or bonded (JKR)

  double t = 0.0;
  std::vector<double> y;   // state at t: displacements u (3n), then velocities (3n)
  std::vector<Vec3> positions, velocities;
  std::vector<graph::BondEvent> bond_events;
  std::vector<ContactEvent> contact_events;
  std::uint64_t steps_before_restart = 0, restart_count = 0;
  std::string last_error;

  // SUNDIALS objects, freed by their holder (also when the constructor throws).
  struct Sundials {
    SUNContext context = nullptr;
    N_Vector y = nullptr, abstol = nullptr, work = nullptr;
    void* arkode = nullptr;
    Sundials() = default;
    Sundials(const Sundials&) = delete;
    Sundials& operator=(const Sundials&) = delete;
    ~Sundials() {
      if (arkode) ERKStepFree(&arkode);
      for (N_Vector v : {y, abstol, work})
        if (v) N_VDestroy(v);
      if (context) SUNContext_Free(&context);
    }
  } sun;

  std::size_t component_count() const { return pairs.size() + (wall ? n : 0); }
  bool is_wall(std::size_t k) const { return k >= pairs.size(); }

  Impl(const Scene& scene, ReferenceSettings s);

  // --- model -------------------------------------------------------------------------

  Geometry geometry(const Pair& p, const double* state, const double* accel) const {
    const double* u = state;
    const double* v = state + 3 * n;
    const std::size_t i = 3 * p.i, j = 3 * p.j;
    Vec3 d = p.base_m + Vec3{u[i] - u[j], u[i + 1] - u[j + 1], u[i + 2] - u[j + 2]};
    d = minimum_image(d, lx, ly);
    Geometry g;
    g.r = norm(d);
    g.n = d * (1.0 / g.r);
    g.overlap = p.contact_distance_m - g.r;
    g.v_rel = {v[i] - v[j], v[i + 1] - v[j + 1], v[i + 2] - v[j + 2]};
    g.normal_velocity = dot(g.v_rel, g.n);
    if (accel) g.a_rel = {accel[i] - accel[j], accel[i + 1] - accel[j + 1], accel[i + 2] - accel[j + 2]};
    return g;
  }
  // Normal force of an interacting pair (repulsive > 0).
  static double pair_force_of(const Pair& p, const Geometry& g) {
    return p.jkr ? p.jkr->bonded_force(g.overlap, g.normal_velocity)
                 : p.linear->normal_force(g.overlap, g.normal_velocity);
  }
  double wall_overlap(std::size_t particle, double time_s, const double* state) const {
    return radius[particle] - (x0[particle].z + state[3 * particle + 2] - wall->position(time_s));
  }

  // dy/dt: du/dt = v, dv/dt = F/m - g e_z (0 for prescribed particles).
  void rhs(double time_s, const double* state, double* dydt) const {
    const double* v = state + 3 * n;
    double* a = dydt + 3 * n;
    std::copy(v, v + 3 * n, dydt);
    std::fill(a, a + 3 * n, 0.0);  // forces first
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (!active[k]) continue;
      const Pair& p = pairs[k];
      const Geometry g = geometry(p, state, nullptr);
      const Vec3 f = g.n * pair_force_of(p, g);
      a[3 * p.i] += f.x, a[3 * p.i + 1] += f.y, a[3 * p.i + 2] += f.z;
      a[3 * p.j] -= f.x, a[3 * p.j + 1] -= f.y, a[3 * p.j + 2] -= f.z;
    }
    if (wall) {
      const double v_wall = wall->velocity(time_s);
      for (std::size_t i = 0; i < n; ++i)
        if (active[pairs.size() + i])
          a[3 * i + 2] += wall_law->normal_force(wall_overlap(i, time_s, state), v[3 * i + 2] - v_wall);
    }
    for (std::size_t i = 0; i < n; ++i) {
      a[3 * i] *= inverse_mass[i];
      a[3 * i + 1] *= inverse_mass[i];
      a[3 * i + 2] = inverse_mass[i] > 0.0 ? a[3 * i + 2] * inverse_mass[i] - gravity : 0.0;
    }
  }

  // Root function of component k under the current discrete state.
  double root_value(std::size_t k, double time_s, const double* state) const {
    if (is_wall(k)) return wall_overlap(k - pairs.size(), time_s, state);
    const Pair& p = pairs[k];
    const double overlap = geometry(p, state, nullptr).overlap;
    if (!p.jkr) return overlap;
    return active[k] ? overlap - p.jkr->rupture_overlap() : overlap + p.jkr->touch_tolerance();
  }
  // First and second time derivatives of component k's root function (all forms share
  // them: d(delta)/dt = -v_n, d2(delta)/dt2 = -(a_rel.n + (|v_rel|^2 - v_n^2)/r)).
  std::pair<double, double> root_rates(std::size_t k, double time_s, const double* state, const double* accel) const {
    if (is_wall(k)) {
      const std::size_t i = k - pairs.size();
      const double a_wall = wall->acceleration(time_s);
      return {-(state[3 * n + 3 * i + 2] - wall->velocity(time_s)), -(accel[3 * i + 2] - a_wall)};
    }
    const Geometry g = geometry(pairs[k], state, accel);
    const double tangential = norm_squared(g.v_rel) - g.normal_velocity * g.normal_velocity;
    return {-g.normal_velocity, -(dot(g.a_rel, g.n) + tangential / g.r)};
  }
  int root_direction(std::size_t k) const {
    if (is_wall(k) || !pairs[k].jkr) return 0;
    return active[k] ? -1 : +1;
  }

  // --- events ------------------------------------------------------------------------

  // Flip component k's discrete state and record the event from the state at time_s.
  void apply_event(std::size_t k, double time_s, const double* state) {
    const bool now_active = !active[k];
    active[k] = now_active;
    ContactEvent e;
    e.time_s = time_s;
    if (is_wall(k)) {
      const std::size_t i = k - pairs.size();
      e.i = static_cast<graph::ParticleId>(i);
      e.j = kWall;
      e.kind = now_active ? ContactEventKind::wall_touch : ContactEventKind::wall_separation;
      e.overlap_m = wall_overlap(i, time_s, state);
      e.normal_velocity_m_per_s = state[3 * n + 3 * i + 2] - wall->velocity(time_s);
    } else {
      const Pair& p = pairs[k];
      const Geometry g = geometry(p, state, nullptr);
      e.i = p.i;
      e.j = p.j;
      e.overlap_m = g.overlap;
      e.normal_velocity_m_per_s = g.normal_velocity;
      if (p.jkr) {
        e.kind = now_active ? ContactEventKind::bond_formed : ContactEventKind::bond_ruptured;
        graph::BondEvent b;
        b.time_s = time_s;
        b.i = p.i;
        b.j = p.j;
        b.kind = now_active ? graph::BondEventKind::formed : graph::BondEventKind::ruptured;
        b.overlap_m = g.overlap;
        b.normal_velocity_m_per_s = g.normal_velocity;
        bond_events.push_back(b);
      } else {
        e.kind = now_active ? ContactEventKind::touch : ContactEventKind::separation;
      }
    }
    contact_events.push_back(e);
  }

  // Make the discrete state consistent with the state at time_s: every component's root
  // function must be on its own side (g > 0 active, g < 0 inactive; an unbonded JKR pair
  // bonds at g >= 0), so that ARKODE sees no root at the restart point and misses none
  // after it. An exact zero is decided by the side the motion goes to (sign of dg/dt, then
  // of d2g/dt2). Transitions are recorded as events at time_s.
  void make_consistent(double time_s, const double* state) {
    std::vector<std::size_t> ties;
    for (std::size_t k = 0; k < component_count(); ++k) {
      const double g = root_value(k, time_s, state);
      const bool jkr = !is_wall(k) && pairs[k].jkr;
      bool flip = false;
      if (jkr && !active[k]) {
        flip = g >= 0.0;  // touches()
      } else if (g != 0.0) {
        flip = (g > 0.0) != static_cast<bool>(active[k]);
      } else {
        ties.push_back(k);
        continue;
      }
      if (flip) apply_event(k, time_s, state);
    }
    if (ties.empty()) return;
    std::vector<double> dydt(6 * n);
    rhs(time_s, state, dydt.data());  // accelerations with the updated state
    for (const std::size_t k : ties) {
      const auto [rate, curvature] = root_rates(k, time_s, state, dydt.data() + 3 * n);
      const int side = rate != 0.0 ? sign_of(rate) : sign_of(curvature);
      if (side == 0) continue;  // at rest exactly at the threshold: keep the state
      // (Only active components tie for JKR: an unbonded pair at g == 0 touches. A bonded
      // one at g == 0 ruptures only if it is leaving.)
      if ((side > 0) != static_cast<bool>(active[k])) apply_event(k, time_s, state);
    }
  }

  // --- ARKODE ------------------------------------------------------------------------

  void check(int flag, const char* call) const {
    if (flag >= 0) return;
    char* name = ERKStepGetReturnFlagName(flag);  // malloc'ed by SUNDIALS
    const std::string flag_name = name ? name : "?";
    std::free(name);
    throw std::runtime_error(fmt::format("ArkodeReference: {} failed ({}) after t = {:.17g} s{}{}", call, flag_name,
                                         t, last_error.empty() ? "" : ": ", last_error));
  }
  std::uint64_t steps_since_restart() const {
    long int s = 0;
    ERKStepGetNumSteps(sun.arkode, &s);
    return static_cast<std::uint64_t>(s);
  }
  void set_root_directions() {
    const std::size_t m = component_count();
    if (m == 0) return;
    std::vector<int> directions(m);
    for (std::size_t k = 0; k < m; ++k) directions[k] = root_direction(k);
    check(ERKStepSetRootDirection(sun.arkode, directions.data()), "ERKStepSetRootDirection");
  }
  void store_state(double time_s, const double* state) {
    t = time_s;
    std::copy(state, state + 6 * n, y.begin());
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 x = x0[i] + Vec3{y[3 * i], y[3 * i + 1], y[3 * i + 2]};
      positions[i] = {into_box(x.x, lx), into_box(x.y, ly), x.z};
      velocities[i] = {y[3 * n + 3 * i], y[3 * n + 3 * i + 1], y[3 * n + 3 * i + 2]};
    }
  }
  void restart(double time_s) {
    steps_before_restart += steps_since_restart();
    ++restart_count;
    std::copy(y.begin(), y.end(), N_VGetArrayPointer(sun.y));
    check(ERKStepReInit(sun.arkode, &rhs_callback, time_s, sun.y), "ERKStepReInit");
    set_root_directions();
  }

  // g of component k on ARKODE's dense output at time_s.
  double dense_root_value(std::size_t k, double time_s) {
    check(ERKStepGetDky(sun.arkode, time_s, 0, sun.work), "ERKStepGetDky");
    return root_value(k, time_s, N_VGetArrayPointer(sun.work));
  }

  // Refine the root of component k, crossing towards sign `direction`, that ARKODE reported
  // at t_hi (at most its tolerance after the root) in the step [t_step_start, t_hi]: Illinois
  // iterations on the dense output until the bracket is two adjacent doubles.
  Crossing refine(std::size_t k, int direction, double t_guess_lo, double t_step_start, double t_hi) {
    double lo = t_guess_lo, g_lo = dense_root_value(k, lo);
    if (sign_of(g_lo) != -direction) {
      lo = t_step_start;
      g_lo = dense_root_value(k, lo);
    }
    double hi = t_hi, g_hi = dense_root_value(k, hi);
    if (sign_of(g_lo) != -direction || sign_of(g_hi) == -direction) return {k, t_hi, t_hi};  // no bracket
    double f_lo = g_lo, f_hi = g_hi;  // Illinois-weighted values for the secant
    int side = 0;
    for (int iteration = 0; iteration < 200 && g_hi != 0.0; ++iteration) {
      double tm = hi - (hi - lo) * f_hi / (f_hi - f_lo);
      if (!(tm > lo && tm < hi)) tm = lo + 0.5 * (hi - lo);
      if (!(tm > lo && tm < hi)) break;  // lo and hi are adjacent doubles
      const double gm = dense_root_value(k, tm);
      if (sign_of(gm) == -direction) {
        lo = tm, g_lo = f_lo = gm;
        if (side == -1) f_hi *= 0.5;
        side = -1;
      } else {
        hi = tm, g_hi = f_hi = gm;
        if (side == +1) f_lo *= 0.5;
        side = +1;
      }
    }
    // Event time: the linear interpolation of g on the final bracket (a few 1e-22 s wide).
    const double t_event = g_hi == 0.0 ? hi : std::clamp(lo - g_lo * (hi - lo) / (g_hi - g_lo), lo, hi);
    return {k, t_event, hi};
  }

  // ARKODE returned ARK_ROOT_RETURN at t_ret: locate each root, apply the events in time
  // order, make the state consistent at the restart point and restart there.
  void handle_roots(double t_ret) {
    const std::size_t m = component_count();
    std::vector<int> found(m, 0);
    check(ERKStepGetRootInfo(sun.arkode, found.data()), "ERKStepGetRootInfo");
    double t_cur = 0.0, h_last = 0.0, h_cur = 0.0;
    ERKStepGetCurrentTime(sun.arkode, &t_cur);
    ERKStepGetLastStep(sun.arkode, &h_last);
    ERKStepGetCurrentStep(sun.arkode, &h_cur);
    const double t_step_start = std::max(t, t_cur - h_last);
    const double arkode_tolerance = 100.0 * kUnitRoundoff * (std::abs(t_cur) + std::abs(h_cur));
    const double t_guess_lo = std::max(t_step_start, t_ret - 4.0 * arkode_tolerance);

    std::vector<Crossing> crossings;
    for (std::size_t k = 0; k < m; ++k) {
      if (found[k] == 0) continue;
      // Only a crossing away from the component's own side is an event (consistency).
      const bool crossing_out = root_direction(k) != 0 ? found[k] == root_direction(k)
                                                       : (found[k] > 0) != static_cast<bool>(active[k]);
      if (crossing_out) crossings.push_back(refine(k, found[k], t_guess_lo, t_step_start, t_ret));
    }
    std::sort(crossings.begin(), crossings.end(),
              [](const Crossing& a, const Crossing& b) { return a.t_event < b.t_event; });
    double t_restart = t_ret;
    if (!crossings.empty()) {
      t_restart = t_step_start;
      for (const Crossing& c : crossings) t_restart = std::max(t_restart, c.t_after);
    }
    // Read every state off the dense output before changing the discrete state: the
    // degree-5 Hermite interpolant evaluates the right-hand side inside the step, which
    // must be the one the step was taken with.
    auto dense_state = [&](double time_s) {
      check(ERKStepGetDky(sun.arkode, time_s, 0, sun.work), "ERKStepGetDky");
      const double* w = N_VGetArrayPointer(sun.work);
      return std::vector<double>(w, w + 6 * n);
    };
    std::vector<std::vector<double>> event_states;
    for (const Crossing& c : crossings) event_states.push_back(dense_state(c.t_event));
    const std::vector<double> restart_state = dense_state(t_restart);
    for (std::size_t c = 0; c < crossings.size(); ++c)
      apply_event(crossings[c].k, crossings[c].t_event, event_states[c].data());
    store_state(t_restart, restart_state.data());
    make_consistent(t, y.data());
    restart(t);
  }

  void advance_to(double t_end) {
    if (!(t_end >= t))
      throw std::invalid_argument(fmt::format("ArkodeReference: cannot go back from t = {} s to {} s", t, t_end));
    int no_progress = 0;
    while (t < t_end) {
      const std::uint64_t used = steps_before_restart + steps_since_restart();
      if (used >= settings.max_steps)
        throw std::runtime_error(
            fmt::format("ArkodeReference: max_steps ({}) reached at t = {:.17g} s", settings.max_steps, t));
      const std::uint64_t left =
          std::min<std::uint64_t>(settings.max_steps - used, std::numeric_limits<long int>::max());
      check(ERKStepSetMaxNumSteps(sun.arkode, static_cast<long int>(left)), "ERKStepSetMaxNumSteps");
      check(ERKStepSetStopTime(sun.arkode, t_end), "ERKStepSetStopTime");
      double t_ret = t;
      const double t_before = t;
      const int flag = ERKStepEvolve(sun.arkode, t_end, sun.y, &t_ret, ARK_NORMAL);
      check(flag, "ERKStepEvolve");
      if (flag == ARK_ROOT_RETURN) {
        handle_roots(t_ret);
        // Events that make no progress in time mean a chattering contact.
        no_progress = t > t_before ? 0 : no_progress + 1;
        if (no_progress > 100)
          throw std::runtime_error(fmt::format("ArkodeReference: events chatter at t = {:.17g} s", t));
      } else {
        store_state(flag == ARK_TSTOP_RETURN ? t_end : t_ret, N_VGetArrayPointer(sun.y));
      }
    }
  }

  static int rhs_callback(double time_s, N_Vector state, N_Vector dydt, void* self) {
    static_cast<const Impl*>(self)->rhs(time_s, N_VGetArrayPointer(state), N_VGetArrayPointer(dydt));
    return 0;
  }
  static int root_callback(double time_s, N_Vector state, double* g, void* self) {
    const Impl& impl = *static_cast<const Impl*>(self);
    const double* s = N_VGetArrayPointer(state);
    for (std::size_t k = 0; k < impl.component_count(); ++k) g[k] = impl.root_value(k, time_s, s);
    return 0;
  }
  static void error_callback(int code, const char* module, const char* function, char* message, void* self) {
    if (code < 0) static_cast<Impl*>(self)->last_error = fmt::format("{} in {}: {}", module, function, message);
  }
};

ArkodeReference::Impl::Impl(const Scene& scene, ReferenceSettings s) : settings(s) {
  n = scene.particles.size();
  if (n == 0) throw std::invalid_argument("ArkodeReference: the scene has no particles");
  if (n > kMaxParticles)
    throw std::invalid_argument(fmt::format("ArkodeReference: {} particles; the reference integrates at most {} "
                                            "(an O(N^2) pair loop for small systems)", n, kMaxParticles));
  if (scene.top_wall) throw std::invalid_argument("ArkodeReference: a reflective top wall is not supported");
  if (scene_needs_rotation(scene))
    throw std::invalid_argument("ArkodeReference: smooth spheres only (the scene has a tangential or rolling law)");
  if (scene.normal_law != NormalLawKind::linear_spring_dashpot ||
      (scene.bottom_wall && scene.bottom_wall->normal != NormalLawKind::linear_spring_dashpot))
    throw std::invalid_argument("ArkodeReference: linear spring-dashpot and Hertz-JKR pairs only");
  if (settings.order != 8 && settings.order != 6)
    throw std::invalid_argument(fmt::format("ArkodeReference: order {}: choose 8 or 6", settings.order));
  lx = scene.x_length_m;
  ly = scene.y_length_m;
  gravity = scene.gravity_m_per_s2.value_or(0.0);
  for (const ParticleSpec& p : scene.particles) {
    const Material& mat = scene.materials.at(p.material);
    x0.push_back(p.position_m);
    const double diameter = particle_diameter(scene, p);
    radius.push_back(0.5 * diameter);
    mass.push_back(mat.mass_kg(diameter));
    inverse_mass.push_back(dem::inverse_mass(scene, p));
  }
  double largest_contact = 0.0;
  for (std::uint32_t i = 0; i < n; ++i) {
    for (std::uint32_t j = i + 1; j < n; ++j) {
      Pair p;
      p.i = i;
      p.j = j;
      // Minimum image of x0_i - x0_j, with the image shift applied to x0_i first: both
      // subtractions are then exact or nearly so (Sterbenz), which keeps |r_ij| to an ulp
      // of the contact distance across the periodic boundary too.
      const double sx = std::round((x0[i].x - x0[j].x) / lx), sy = std::round((x0[i].y - x0[j].y) / ly);
      p.base_m = {(x0[i].x - sx * lx) - x0[j].x, (x0[i].y - sy * ly) - x0[j].y, x0[i].z - x0[j].z};
      // The pair's own laws: the materials' at their nominal sizes, rescaled to two particles of other sizes.
      const PairModel model = pair_model(scene, scene.particles[i].material, scene.particles[j].material);
      const PairScales scales = pair_scales(radius[i], radius[j], mass[i], mass[j]);
      const bool nominal = scales.contact_distance_m == model.scales.contact_distance_m;
      if (model.jkr) {
        p.jkr.emplace(*model.jkr);
        if (!nominal) *p.jkr = p.jkr->rescaled(scales);
        p.contact_distance_m = p.jkr->contact_distance();
      } else {
        p.linear.emplace(*model.linear);
        if (!nominal) *p.linear = p.linear->rescaled(scales);
        p.contact_distance_m = p.linear->contact_distance();
      }
      largest_contact = std::max(largest_contact, p.contact_distance_m);
      pairs.push_back(std::move(p));
    }
  }
  if (n > 1 && !(lx > 2.0 * largest_contact && ly > 2.0 * largest_contact))
    throw std::invalid_argument("ArkodeReference: the box must exceed two contact distances in x and y");
  if (scene.bottom_wall) {
    wall_law = bottom_wall_law(scene);
    wall = make_wall_motion(scene);
  }
  active.assign(component_count(), 0);

  y.assign(6 * n, 0.0);
  positions.resize(n);
  velocities.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 v = scene.particles[i].velocity_m_per_s;
    y[3 * n + 3 * i] = v.x, y[3 * n + 3 * i + 1] = v.y, y[3 * n + 3 * i + 2] = v.z;
  }
  store_state(0.0, y.data());
  make_consistent(0.0, y.data());  // contacts and bonds at t = 0, with their events

  const auto length = static_cast<sunindextype>(6 * n);
  if (SUNContext_Create(nullptr, &sun.context) != 0)
    throw std::runtime_error("ArkodeReference: SUNContext_Create failed");
  sun.y = N_VNew_Serial(length, sun.context);
  sun.abstol = N_VNew_Serial(length, sun.context);
  sun.work = N_VNew_Serial(length, sun.context);
  if (!sun.y || !sun.abstol || !sun.work) throw std::runtime_error("ArkodeReference: N_VNew_Serial failed");
  std::copy(y.begin(), y.end(), N_VGetArrayPointer(sun.y));
  double* tol = N_VGetArrayPointer(sun.abstol);
  std::fill(tol, tol + 3 * n, settings.position_tolerance_m);
  std::fill(tol + 3 * n, tol + 6 * n, settings.velocity_tolerance_m_per_s);

  sun.arkode = ERKStepCreate(&rhs_callback, 0.0, sun.y, sun.context);
  if (!sun.arkode) throw std::runtime_error("ArkodeReference: ERKStepCreate failed");
  check(ERKStepSetErrHandlerFn(sun.arkode, &error_callback, this), "ERKStepSetErrHandlerFn");
  check(ERKStepSetUserData(sun.arkode, this), "ERKStepSetUserData");
  check(ERKStepSetTableNum(sun.arkode, settings.order == 8 ? ARKODE_FEHLBERG_13_7_8 : ARKODE_VERNER_8_5_6),
        "ERKStepSetTableNum");
  check(ERKStepSetInterpolantDegree(sun.arkode, ARK_INTERP_MAX_DEGREE), "ERKStepSetInterpolantDegree");
  check(ERKStepSVtolerances(sun.arkode, settings.relative_tolerance, sun.abstol), "ERKStepSVtolerances");
  if (component_count() > 0) {
    check(ERKStepRootInit(sun.arkode, static_cast<int>(component_count()), &root_callback), "ERKStepRootInit");
    check(ERKStepSetNoInactiveRootWarn(sun.arkode), "ERKStepSetNoInactiveRootWarn");
    set_root_directions();
  }
}

ArkodeReference::ArkodeReference(const Scene& scene, ReferenceSettings settings)
    : impl_(std::make_unique<Impl>(scene, settings)) {}
ArkodeReference::~ArkodeReference() = default;
ArkodeReference::ArkodeReference(ArkodeReference&&) noexcept = default;
ArkodeReference& ArkodeReference::operator=(ArkodeReference&&) noexcept = default;

void ArkodeReference::advance_to(double t_s) { impl_->advance_to(t_s); }
double ArkodeReference::time() const { return impl_->t; }
const std::vector<Vec3>& ArkodeReference::positions() const { return impl_->positions; }
const std::vector<Vec3>& ArkodeReference::velocities() const { return impl_->velocities; }
const std::vector<graph::BondEvent>& ArkodeReference::bond_events() const { return impl_->bond_events; }
const std::vector<ContactEvent>& ArkodeReference::contact_events() const { return impl_->contact_events; }
std::uint64_t ArkodeReference::steps() const { return impl_->steps_before_restart + impl_->steps_since_restart(); }
std::uint64_t ArkodeReference::restarts() const { return impl_->restart_count; }

namespace {

std::size_t pair_index(std::size_t n, graph::ParticleId a, graph::ParticleId b) {
  if (a == b || a >= n || b >= n) throw std::out_of_range("ArkodeReference: no such pair");
  const std::size_t i = std::min(a, b), j = std::max(a, b);
  return i * n - i * (i + 1) / 2 + (j - i - 1);  // lexicographic index of (i, j), i < j
}

}  // namespace

bool ArkodeReference::bonded(graph::ParticleId i, graph::ParticleId j) const {
  const std::size_t k = pair_index(impl_->n, i, j);
  return impl_->pairs[k].jkr && impl_->active[k];
}

bool ArkodeReference::in_contact(graph::ParticleId i, graph::ParticleId j) const {
  const std::size_t k = pair_index(impl_->n, i, j);
  return impl_->pairs[k].linear && impl_->active[k];
}

double ArkodeReference::pair_force(graph::ParticleId i, graph::ParticleId j) const {
  const std::size_t k = pair_index(impl_->n, i, j);
  if (!impl_->active[k]) return 0.0;
  const Impl::Pair& p = impl_->pairs[k];
  return Impl::pair_force_of(p, impl_->geometry(p, impl_->y.data(), nullptr));
}

double ArkodeReference::mechanical_energy() const {
  const Impl& s = *impl_;
  double e = 0.0;
  for (std::size_t i = 0; i < s.n; ++i) {
    if (s.inverse_mass[i] == 0.0) continue;  // prescribed: an external driver
    e += 0.5 * s.mass[i] * norm_squared(s.velocities[i]) + s.mass[i] * s.gravity * (s.x0[i].z + s.y[3 * i + 2]);
  }
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    if (!s.active[k]) continue;
    const Impl::Pair& p = s.pairs[k];
    const double overlap = s.geometry(p, s.y.data(), nullptr).overlap;
    e += p.jkr ? p.jkr->elastic_work(-p.jkr->touch_tolerance(), overlap)
               : 0.5 * p.linear->params().stiffness_n_per_m * overlap * overlap;
  }
  if (s.wall) {
    const double k_wall = s.wall_law->params().stiffness_n_per_m;
    for (std::size_t i = 0; i < s.n; ++i) {
      if (!s.active[s.pairs.size() + i]) continue;
      const double overlap = s.wall_overlap(i, s.t, s.y.data());
      e += 0.5 * k_wall * overlap * overlap;
    }
  }
  return e;
}

}  // namespace dem
