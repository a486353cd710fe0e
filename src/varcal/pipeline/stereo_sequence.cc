#include "varcal/pipeline/stereo_sequence.h"

#include "varcal/matching/temporal_consistency.h"
#include "varcal/util/logging.h"

namespace varcal {
namespace {

// The same matches seen from the other image (idx1 <-> idx2).
std::vector<FeatureMatch> Swapped(const std::vector<FeatureMatch>& matches) {
  std::vector<FeatureMatch> swapped;
  swapped.reserve(matches.size());
  for (const FeatureMatch& match : matches) {
    swapped.push_back(FeatureMatch{match.point2D_idx2, match.point2D_idx1});
  }
  return swapped;
}

}  // namespace

std::vector<std::vector<FeatureMatch>> TemporallyConsistentStereoMatches(
    const StereoSequenceMatches& matches) {
  const size_t num_times = matches.stereo.size();
  const size_t num_steps = num_times > 0 ? num_times - 1 : 0;
  THROW_CHECK_EQ(matches.left_motion.size(), num_steps);
  THROW_CHECK_EQ(matches.right_motion.size(), num_steps);
  std::vector<std::vector<FeatureMatch>> consistent(num_times);
  for (size_t t = 0; t < num_times; ++t) {
    std::vector<char> keep(matches.stereo[t].size(), 0);
    const auto mark = [&](const std::vector<FeatureMatch>& closing) {
      // TemporalLoopConsistency returns a subsequence of stereo[t]: walk both in order.
      size_t k = 0;
      for (const FeatureMatch& match : closing) {
        while (k < keep.size() && !(matches.stereo[t][k] == match)) ++k;
        THROW_CHECK_LT(k, keep.size());
        keep[k++] = 1;
      }
    };
    if (t + 1 < num_times) {
      mark(TemporalLoopConsistency(matches.stereo[t],
                                   matches.left_motion[t],
                                   matches.right_motion[t],
                                   matches.stereo[t + 1]));
    }
    if (t > 0) {
      mark(TemporalLoopConsistency(matches.stereo[t],
                                   Swapped(matches.left_motion[t - 1]),
                                   Swapped(matches.right_motion[t - 1]),
                                   matches.stereo[t - 1]));
    }
    for (size_t k = 0; k < keep.size(); ++k) {
      if (keep[k]) consistent[t].push_back(matches.stereo[t][k]);
    }
  }
  return consistent;
}

std::vector<std::vector<FeatureMatch>> MatchStereoSequence(
    const std::vector<std::pair<const ImageFeatures*, const ImageFeatures*>>& sequence,
    const CorrelationMatchingOptions& options,
    int num_threads,
    const ProgressCallback& progress,
    size_t* num_unguided) {
  const size_t num_times = sequence.size();
  THROW_CHECK_GE(num_times, size_t{2});
  StereoSequenceMatches matches;
  matches.stereo.resize(num_times);
  matches.left_motion.resize(num_times - 1);
  matches.right_motion.resize(num_times - 1);
  const CorrelationMatchingOptions motion_options = WithoutDisparityWindow(options);
  // Jobs: the stereo pairs, then the left motions, then the right motions.
  ParallelFor(
      3 * num_times - 2,
      num_threads,
      [&](size_t job) {
        if (job < num_times) {
          matches.stereo[job] = MatchUnguided(*sequence[job].first, *sequence[job].second, options);
          return;
        }
        const size_t t = (job - num_times) % (num_times - 1);
        const bool left = job - num_times < num_times - 1;
        const ImageFeatures& a = left ? *sequence[t].first : *sequence[t].second;
        const ImageFeatures& b = left ? *sequence[t + 1].first : *sequence[t + 1].second;
        (left ? matches.left_motion : matches.right_motion)[t] =
            MatchUnguided(a, b, motion_options);
      },
      progress);
  if (num_unguided) {
    *num_unguided = 0;
    for (const auto& stereo : matches.stereo) *num_unguided += stereo.size();
  }
  return TemporallyConsistentStereoMatches(matches);
}

}  // namespace varcal
