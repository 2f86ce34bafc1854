// The engine for a shape model and the contact terms the scene's
// parameters switch on: friction when either static friction is
// positive, rolling when either rolling friction is. Included by the
// per-shape instantiation files only.
#pragma once

#include <memory>

#include "core/dem/step/engine.h"

namespace ustir::core {

template <typename Shape>
std::unique_ptr<WorldState> makeForShape(const SceneDef& s) {
  const bool friction =
      s.particle_particle.static_friction > 0 || s.particle_wall.static_friction > 0;
  const bool rolling =
      s.particle_particle.rolling_friction > 0 || s.particle_wall.rolling_friction > 0;
  if (friction && rolling)
    return std::make_unique<
        Engine<Shape, ContactLaw<MindlinTangential, ConstantDirectionalRolling>>>(s);
  if (friction) return std::make_unique<Engine<Shape, ContactLaw<MindlinTangential, NoRolling>>>(s);
  if (rolling)
    return std::make_unique<Engine<Shape, ContactLaw<NoTangential, ConstantDirectionalRolling>>>(s);
  return std::make_unique<Engine<Shape, ContactLaw<NoTangential, NoRolling>>>(s);
}

}  // namespace ustir::core
