#pragma once

// The turn and scale of image 2 against image 1, predicted from the corners themselves, for pairs
// whose views are turned by any angle or taken from other distances (unordered photographs, aerial
// and kite surveys). The correlation matcher compares patches on a common window, which must be
// turned and scaled like the images (CorrelationMatchingOptions::image2_rotation_deg,
// image2_scale); this finds that window:
//   1. For each trial scale s, the strongest corners of both images are matched with every
//      patch sampled in its corner's own frame, turned by the corner's orientation
//      (CornerOrientations; image 2's window scaled by s): rotation invariant matching, with the
//      paper's measure and cuts.
//   2. Each match votes for a turn, the difference of its corners' orientations. The trial scale
//      whose matches agree best (most votes within vote_window_deg of one turn) wins; a decisive
//      vote ends the trials early.
//   3. From the agreeing matches, the turn and scale of the pair: the medians over pairs of
//      matches (at least min_baseline_px apart in image 1) of the turn and of the ratio of the
//      segment joining them in image 2 to that in image 1. A segment turns and scales with the
//      whole image, and its estimate is far more precise than a corner's orientation.
// The matcher then matches the pair as usual on the predicted window
// (pipeline/two_view_matching.h).

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/matching/correlation_matcher.h"

#include <optional>
#include <vector>

namespace varcal {

struct PairFrameOptions {
  // Scales of image 2 against image 1 tried (image 2 shows the scene s times larger). Each costs
  // one rotation-invariant matching of max_corners corners. 1.5 and 1 / 1.5 cover scale changes
  // out to about 2 (the chosen trial scale is then refined from the matches).
  std::vector<double> scales = {1.0, 1.5, 1.0 / 1.5};
  // The strongest corners of each image that take part in the first trial scale, and in the
  // others (fewer is faster: the correlation matrix grows with the product). On the kite survey
  // (README) 1000 instead of all 2000 at the first scale loses 10 of the 273 pairs that SIFT links
  // with at least 25 inliers, all with a small overlap; a change of scale leaves fewer corners
  // in common anyway, and its pairs overlap widely or not at all.
  int max_corners = 2000;
  int max_corners_scaled = 1000;
  // Matches vote for a turn within this window, degrees (the corners' orientations scatter by a
  // few degrees).
  double vote_window_deg = 20.0;
  // A prediction needs at least this many agreeing votes, and at least min_vote_fraction of the
  // trial's matches (wrong matches vote for any turn). On the kite survey 6 instead of 8 adds 3
  // pairs of small overlap; a wrong window still has to pass the pose estimate.
  int min_votes = 6;
  double min_vote_fraction = 0.2;
  // A trial scale with at least this many agreeing votes (and min_vote_fraction) ends the search:
  // the scales after it in `scales` are not tried.
  int decisive_votes = 40;
  // Pairs of agreeing matches at least this far apart in image 1 give the turn and the scale.
  double min_baseline_px = 40.0;

  bool Check() const;
};

struct PairFrame {
  double rotation_deg = 0.0;  // as CorrelationMatchingOptions::image2_rotation_deg, in (-180, 180]
  double scale = 1.0;         // as CorrelationMatchingOptions::image2_scale
  double trial_scale = 1.0;   // of options.scales, the one whose matches agreed best
  int num_matches = 0;        // rotation-invariant matches at that trial scale
  int num_votes = 0;          // of which agree on the turn
};

// Predicts image 2's window (see the top of this file) with matching's measure, patch and cuts
// (its window turn, scale and disparity window are ignored). Returns nothing when no trial scale
// gives enough agreeing votes (the views do not overlap, or too little). Throws
// std::invalid_argument for invalid options.
std::optional<PairFrame> PredictPairFrame(const GrayImage& image1,
                                          const std::vector<Corner>& corners1,
                                          const GrayImage& image2,
                                          const std::vector<Corner>& corners2,
                                          const CorrelationMatchingOptions& matching,
                                          const PairFrameOptions& options);

}  // namespace varcal
