// The contact models, one line each: X(Name, "name", tangential, sliding, ...).
//   tangential: Mindlin springs, torques and rotation; sliding: springs capped by Coulomb.
// From this list follow the kernels' compile-time tags (below), ContactModel and model_name,
// the dispatch from one to the other (with_model: Scene::forces) and the SIMD kernels'
// instantiations (pair_forces_simd_impl.hpp, simd_dispatch.cpp).
// Adding a model that these flags describe: one line here (at the end: checkpoints store the
// enumerator's index), and its tests (tests/test_contact_law.cpp; SimdVsScalar in
// tests/test_dynamics.cpp checks it bitwise). A new law goes in contact_law.hpp, once, and
// into the kernels through a flag of the tags.
// X receives the list's extra arguments after the four columns (the SIMD instantiations pass
// their architecture and function name).
#pragma once
#include <array>

#define TAMP_CONTACT_MODELS(X, ...)                             \
  X(Frictionless, "frictionless", false, false, __VA_ARGS__)    \
  X(MindlinSliding, "mindlin_sliding", true, true, __VA_ARGS__) \
  X(MindlinNoSlip, "mindlin_noslip", true, false, __VA_ARGS__)

namespace tamp {

#define TAMP_MODEL_ENUMERATOR(M, ...) M,
enum class ContactModel { TAMP_CONTACT_MODELS(TAMP_MODEL_ENUMERATOR) };
#undef TAMP_MODEL_ENUMERATOR
#define TAMP_MODEL_VALUE(M, ...) ContactModel::M,
inline constexpr std::array kContactModels{TAMP_CONTACT_MODELS(TAMP_MODEL_VALUE)};
#undef TAMP_MODEL_VALUE

// A model's tag: what its kernels compute, chosen at compile time.
#define TAMP_MODEL_TAG(M, N, T, S, ...)                   \
  struct M {                                              \
    static constexpr bool tangential = T, sliding = S;    \
    static constexpr const char* name = N;                \
    static constexpr ContactModel model = ContactModel::M; \
  };
TAMP_CONTACT_MODELS(TAMP_MODEL_TAG)
#undef TAMP_MODEL_TAG

inline const char* model_name(ContactModel m) {
  switch (m) {
#define TAMP_MODEL_NAME(M, ...) \
  case ContactModel::M: return M::name;
    TAMP_CONTACT_MODELS(TAMP_MODEL_NAME)
#undef TAMP_MODEL_NAME
  }
  return "?";
}

// f(Tag{}) for the tag of m (a value-initialised result for a value outside the list).
template <class F>
decltype(auto) with_model(ContactModel m, F&& f) {
  switch (m) {
#define TAMP_MODEL_CASE(M, ...) \
  case ContactModel::M: return f(M{});
    TAMP_CONTACT_MODELS(TAMP_MODEL_CASE)
#undef TAMP_MODEL_CASE
  }
  return decltype(f(Frictionless{}))();
}

}  // namespace tamp
