#include "runtime/stages/history.hpp"

#include "runtime/measure/reductions.hpp"
#include "runtime/stages/servo.hpp"

namespace tamp {

void History::record(const Scene& s, StageKind stage, double gamma) {
  const auto ws = wall_stresses(s);
  const Mat3 lw = s.has_walls ? Mat3{} : love_weber_stress(s, false);
  // A periodic cell's faces stand in the wall columns: lo and lo + length per axis.
  std::array<double, 6> faces = s.walls.position;
  if (s.periodic_cell())
    for (int a = 0; a < 3; ++a)
      faces[2 * a] = s.domain.lo[a], faces[2 * a + 1] = s.domain.lo[a] + s.domain.length[a];
  const double row[16] = {static_cast<double>(s.step_count),
                          s.time,
                          static_cast<double>(static_cast<int>(stage)),
                          s.dt,
                          s.has_walls ? 0.5 * (ws[0] + ws[1]) : lw[0][0],
                          s.has_walls ? 0.5 * (ws[2] + ws[3]) : lw[1][1],
                          s.has_walls ? 0.5 * (ws[4] + ws[5]) : lw[2][2],
                          unbalanced_ratio(s),
                          kinetic_energy(s),
                          faces[0],
                          faces[1],
                          faces[2],
                          faces[3],
                          faces[4],
                          faces[5],
                          gamma};
  for (int k = 0; k < 16; ++k) columns[k].push_back(row[k]);
}

}  // namespace tamp
