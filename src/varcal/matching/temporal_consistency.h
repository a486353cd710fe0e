#pragma once

// Temporal loop consistency of the matches of a stereo rig over two instants (Thacker and Mayhew
// 1991; docs/method.md section 2).
//
// With stereo pairs (L_t, R_t) and (L_{t+1}, R_{t+1}) matched four ways,
//
//        L_t  ---- stereo_t ----  R_t
//         |                        |
//     left_motion            right_motion
//         |                        |
//     L_{t+1} -- stereo_t1 -- R_{t+1}
//
// a stereo match (a, b) of L_t-R_t closes the loop when a -> c in L_t-L_{t+1}, b -> d in
// R_t-R_{t+1} and (c, d) is a match of L_{t+1}-R_{t+1}. A wrong match survives only if three
// further independent matches are wrong in the same consistent way, so the loop removes nearly all
// of them, at the cost of the corners that are not matched in all four images.

#include "varcal/util/types.h"

#include <vector>

namespace varcal {

// The matches of stereo_t (point2D_idx1 in L_t, point2D_idx2 in R_t) that close the loop, in the
// order of stereo_t. The other lists index: left_motion (L_t, L_{t+1}), right_motion
// (R_t, R_{t+1}), stereo_t1 (L_{t+1}, R_{t+1}). Lists need not be one to one: a stereo match is
// kept when any of the paths through its corners closes the loop.
std::vector<FeatureMatch> TemporalLoopConsistency(const std::vector<FeatureMatch>& stereo_t,
                                                  const std::vector<FeatureMatch>& left_motion,
                                                  const std::vector<FeatureMatch>& right_motion,
                                                  const std::vector<FeatureMatch>& stereo_t1);

}  // namespace varcal
