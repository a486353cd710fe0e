#include "varcal/matching/temporal_consistency.h"

#include <unordered_map>
#include <unordered_set>

namespace varcal {
namespace {

uint64_t PairKey(point2D_t idx1, point2D_t idx2) {
  return (static_cast<uint64_t>(idx1) << 32) | static_cast<uint64_t>(idx2);
}

// idx1 -> all idx2 matched to it.
std::unordered_multimap<point2D_t, point2D_t> ForwardMap(const std::vector<FeatureMatch>& matches) {
  std::unordered_multimap<point2D_t, point2D_t> map;
  map.reserve(matches.size());
  for (const FeatureMatch& match : matches) map.emplace(match.point2D_idx1, match.point2D_idx2);
  return map;
}

}  // namespace

std::vector<FeatureMatch> TemporalLoopConsistency(const std::vector<FeatureMatch>& stereo_t,
                                                  const std::vector<FeatureMatch>& left_motion,
                                                  const std::vector<FeatureMatch>& right_motion,
                                                  const std::vector<FeatureMatch>& stereo_t1) {
  const auto left = ForwardMap(left_motion);
  const auto right = ForwardMap(right_motion);
  std::unordered_set<uint64_t> stereo_next;
  stereo_next.reserve(stereo_t1.size());
  for (const FeatureMatch& match : stereo_t1) {
    stereo_next.insert(PairKey(match.point2D_idx1, match.point2D_idx2));
  }

  std::vector<FeatureMatch> consistent;
  for (const FeatureMatch& match : stereo_t) {
    // a -> c (left camera over time), b -> d (right camera over time), then (c, d) at t + 1.
    bool closes = false;
    const auto lefts = left.equal_range(match.point2D_idx1);
    for (auto c = lefts.first; c != lefts.second && !closes; ++c) {
      const auto rights = right.equal_range(match.point2D_idx2);
      for (auto d = rights.first; d != rights.second && !closes; ++d) {
        closes = stereo_next.count(PairKey(c->second, d->second)) > 0;
      }
    }
    if (closes) consistent.push_back(match);
  }
  return consistent;
}

}  // namespace varcal
