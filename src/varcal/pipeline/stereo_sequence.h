#pragma once

// Temporal loop consistency over a sequence of stereo pairs (L_0, R_0), (L_1, R_1), ... in time
// order (docs/method.md section 2, varcal match --Matching.temporal 1): the unguided stereo matches
// of each time are kept only when they close a loop L_t - R_t - R_s - L_s - L_t with a neighbouring
// time s = t - 1 or t + 1 (TemporalLoopConsistency of varcal/matching). The loop needs the
// matches between consecutive left images and between consecutive right images; these "motion"
// pairs are matched with the stereo cuts over the whole image, WithoutDisparityWindow of
// two_view_matching.h (a stereo disparity window says nothing about how the rig moved).

#include "varcal/matching/correlation_matcher.h"
#include "varcal/pipeline/two_view_matching.h"
#include "varcal/util/parallel.h"
#include "varcal/util/types.h"

#include <utility>
#include <vector>

namespace varcal {

// The unguided matches of a sequence of T stereo pairs: stereo[t] of (L_t, R_t), left_motion[t]
// of (L_t, L_{t+1}) and right_motion[t] of (R_t, R_{t+1}), t < T - 1.
struct StereoSequenceMatches {
  std::vector<std::vector<FeatureMatch>> stereo;
  std::vector<std::vector<FeatureMatch>> left_motion;
  std::vector<std::vector<FeatureMatch>> right_motion;
};

// For every time t, the matches of stereo[t] (in their order) that close the loop with time t - 1
// or t + 1. A single stereo pair (T = 1) has no loop: its matches are all dropped.
// Throws std::invalid_argument when the motion lists are not T - 1 long.
std::vector<std::vector<FeatureMatch>> TemporallyConsistentStereoMatches(
    const StereoSequenceMatches& matches);

// The whole step for a sequence of T >= 2 stereo pairs, sequence[t] = the corners of (L_t, R_t):
// the unguided matches of every stereo pair (with `options`) and of every motion pair (with
// WithoutDisparityWindow(options)), 3 T - 2 jobs on num_threads threads (progress per job), then
// TemporallyConsistentStereoMatches. *num_unguided (optional) is told the number of unguided
// stereo matches before the filter.
std::vector<std::vector<FeatureMatch>> MatchStereoSequence(
    const std::vector<std::pair<const ImageFeatures*, const ImageFeatures*>>& sequence,
    const CorrelationMatchingOptions& options,
    int num_threads,
    const ProgressCallback& progress = nullptr,
    size_t* num_unguided = nullptr);

}  // namespace varcal
