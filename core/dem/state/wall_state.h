// Per wall: where it stands now. The walls' shapes are the scene's
// (SceneDef::walls); a wall turns about its motion axis at omega.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "core/dem/geometry/walls.h"

namespace ustir::core {

struct WallState {
  std::vector<double> angle;  // rad, turned since the start
  std::vector<double> omega;  // rad/s
  // The angle turned through, sum of |omega| dt (rad), since the start or
  // the restore.
  std::vector<double> turned;
  std::vector<std::uint8_t> is_blade;
  std::vector<WallFrame> frame;

  std::size_t size() const { return angle.size(); }
  // One step of dt (s) of every wall.
  void advance(const std::vector<WallDef>& defs, double dt) {
    for (std::size_t w = 0; w < angle.size(); ++w) {
      angle[w] += omega[w] * dt;
      turned[w] += std::abs(omega[w]) * dt;
      frame[w] = wallFrame(defs[w], angle[w]);
    }
  }
};

}  // namespace ustir::core
