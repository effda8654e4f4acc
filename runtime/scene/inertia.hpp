// The spheres' masses and the time step they allow: set_inertia (true masses, density scaling
// or stiffness masses), the critical time step at the current contacts, and the guard that
// stops a run whose integration went unstable.
#pragma once
#include <stdexcept>

#include "runtime/scene/scene.hpp"

namespace tamp {

// Thrown by the stability guard; the message names the likely cause.
struct InstabilityError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Critical time step: min over particles of sqrt(m / sum k) (and sqrt(I / sum kt c^2)), s.
double critical_time_step(const Scene& s);
// Sets every sphere's mass and moment of inertia from its radius and s.density, the mass raised
// to at least mass_scaling x the lightest sphere's (density scaling; 1: the true masses), and
// s.mass_scaling, which reference_time_step reads. With `stiffness`, instead, each sphere's
// mass is the largest sphere's true mass times r / r_max: proportional to the stiffness its
// contacts reach at a given stress (Hertz: k ~ r at a contact force ~ sigma r^2), so that every
// sphere has the same critical period, the largest sphere's (a diagonal preconditioner of the
// preparation: its static end state does not depend on the masses).
void set_inertia(Scene& s, double mass_scaling, bool stiffness = false);
// Checks for a non-finite state and, with speeds, for velocity blow-up: a dense packing near
// equilibrium never moves a sphere by a tenth of the smallest radius in one step; when it
// does, the integration is unstable. FIRE checks without speeds: its velocity mixing can hand
// a light sphere in free flight any speed while its step stays below the critical one.
// Throws InstabilityError naming the cause.
void stability_guard(const Scene& s, bool speeds = true);

}  // namespace tamp
