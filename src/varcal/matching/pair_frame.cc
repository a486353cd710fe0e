#include "varcal/matching/pair_frame.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace varcal {
namespace {

constexpr double kDegreesPerRadian = 180.0 / M_PI;

// degrees in (-180, 180].
double WrappedDegrees(double degrees) {
  double wrapped = std::fmod(degrees, 360.0);
  if (wrapped > 180.0) wrapped -= 360.0;
  if (wrapped <= -180.0) wrapped += 360.0;
  return wrapped;
}

// The strongest max_corners corners (all when there are fewer), in their original order.
std::vector<Corner> StrongestCorners(const std::vector<Corner>& corners, int max_corners) {
  if (static_cast<int>(corners.size()) <= max_corners) return corners;
  std::vector<size_t> order(corners.size());
  std::iota(order.begin(), order.end(), 0);
  std::nth_element(
      order.begin(), order.begin() + max_corners, order.end(), [&](size_t a, size_t b) {
        return corners[a].strength > corners[b].strength;
      });
  order.resize(max_corners);
  std::sort(order.begin(), order.end());
  std::vector<Corner> strongest;
  strongest.reserve(order.size());
  for (const size_t k : order) strongest.push_back(corners[k]);
  return strongest;
}

double Median(std::vector<double> values) {
  THROW_CHECK(!values.empty());
  const auto middle = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

struct Trial {
  double scale = 1.0;
  std::vector<FeatureMatch> matches;
  std::vector<double> turns_deg;                  // one per match: orientation 2 - orientation 1
  std::vector<Eigen::Vector2d> points1, points2;  // one per match: the corners' positions
  double turn_deg = 0.0;                          // the turn most matches agree on
  std::vector<size_t> agreeing;                   // indices into matches
};

// The turn that most of the turns lie within half a window of, and those that do.
void Vote(double window_deg, Trial* trial) {
  const std::vector<double>& turns = trial->turns_deg;
  for (size_t k = 0; k < turns.size(); ++k) {
    std::vector<size_t> agreeing;
    for (size_t l = 0; l < turns.size(); ++l) {
      if (std::abs(WrappedDegrees(turns[l] - turns[k])) <= 0.5 * window_deg) agreeing.push_back(l);
    }
    if (agreeing.size() > trial->agreeing.size()) {
      trial->agreeing = std::move(agreeing);
      trial->turn_deg = turns[k];
    }
  }
}

}  // namespace

bool PairFrameOptions::Check() const {
  CHECK_OPTION(!scales.empty());
  for (const double scale : scales) {
    CHECK_OPTION_GE(scale, 0.25);
    CHECK_OPTION_LE(scale, 4.0);
  }
  CHECK_OPTION_GE(max_corners, 2);
  CHECK_OPTION_GE(max_corners_scaled, 2);
  CHECK_OPTION_GT(vote_window_deg, 0.0);
  CHECK_OPTION_LE(vote_window_deg, 180.0);
  CHECK_OPTION_GE(min_votes, 2);
  CHECK_OPTION_GE(decisive_votes, min_votes);
  CHECK_OPTION_GE(min_vote_fraction, 0.0);
  CHECK_OPTION_LE(min_vote_fraction, 1.0);
  CHECK_OPTION_GT(min_baseline_px, 0.0);
  return true;
}

std::optional<PairFrame> PredictPairFrame(const GrayImage& image1,
                                          const std::vector<Corner>& corners1,
                                          const GrayImage& image2,
                                          const std::vector<Corner>& corners2,
                                          const CorrelationMatchingOptions& matching,
                                          const PairFrameOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK(matching.Check());
  CorrelationMatchingOptions oriented = matching;
  oriented.image2_rotation_deg = 0.0;
  oriented.image2_scale = 1.0;
  oriented.max_disparity_x_px = 0.0;
  oriented.max_disparity_y_px = 0.0;
  // Image 1's oriented patches for a number of corners (the first trial's, then the others').
  struct Side {
    std::vector<Corner> corners;
    std::vector<double> orientations;
    internal::PatchMatrix vectors;
  };
  const auto oriented_side = [&](const GrayImage& image,
                                 const std::vector<Corner>& corners,
                                 int max_corners,
                                 double scale) {
    Side side;
    side.corners = StrongestCorners(corners, max_corners);
    side.orientations = CornerOrientations(image, side.corners, matching, scale);
    std::vector<Eigen::Matrix2d> frames;
    frames.reserve(side.orientations.size());
    for (const double angle : side.orientations) {
      frames.push_back(WindowMatrix(angle * kDegreesPerRadian, scale));
    }
    side.vectors = internal::ComputePatchVectors(image, side.corners, matching, frames);
    return side;
  };

  std::optional<Side> side1;
  std::optional<Trial> best;
  for (size_t t = 0; t < options.scales.size(); ++t) {
    const int max_corners = t == 0 ? options.max_corners : options.max_corners_scaled;
    if (!side1 || static_cast<int>(side1->corners.size()) !=
                      std::min<int>(max_corners, static_cast<int>(corners1.size()))) {
      side1 = oriented_side(image1, corners1, max_corners, 1.0);
    }
    const Side side2 = oriented_side(image2, corners2, max_corners, options.scales[t]);
    Trial trial;
    trial.scale = options.scales[t];
    trial.matches = internal::MatchPatchVectors(image1,
                                                side1->corners,
                                                side1->vectors,
                                                image2,
                                                side2.corners,
                                                side2.vectors,
                                                oriented,
                                                nullptr,
                                                nullptr);
    for (const FeatureMatch& match : trial.matches) {
      trial.turns_deg.push_back(WrappedDegrees(
          (side2.orientations[match.point2D_idx2] - side1->orientations[match.point2D_idx1]) *
          kDegreesPerRadian));
      trial.points1.push_back(side1->corners[match.point2D_idx1].xy_px);
      trial.points2.push_back(side2.corners[match.point2D_idx2].xy_px);
    }
    Vote(options.vote_window_deg, &trial);
    VLOG(3) << "pair frame: trial scale " << trial.scale << ", " << trial.matches.size()
            << " matches, " << trial.agreeing.size() << " agree on a turn of " << trial.turn_deg
            << " deg";
    if (!best || trial.agreeing.size() > best->agreeing.size()) best = std::move(trial);
    const int votes = static_cast<int>(best->agreeing.size());
    if (votes >= options.decisive_votes &&
        votes >= options.min_vote_fraction * static_cast<double>(best->matches.size())) {
      break;
    }
  }
  if (!best) return std::nullopt;
  const int num_votes = static_cast<int>(best->agreeing.size());
  if (num_votes < options.min_votes ||
      num_votes < options.min_vote_fraction * static_cast<double>(best->matches.size())) {
    return std::nullopt;
  }

  // The turn and scale of the segments between agreeing matches.
  std::vector<double> turns_deg;
  std::vector<double> log_scales;
  for (size_t a = 0; a < best->agreeing.size(); ++a) {
    for (size_t b = a + 1; b < best->agreeing.size(); ++b) {
      const size_t k = best->agreeing[a], l = best->agreeing[b];
      const Eigen::Vector2d segment1 = best->points1[l] - best->points1[k];
      const Eigen::Vector2d segment2 = best->points2[l] - best->points2[k];
      if (segment1.norm() < options.min_baseline_px || segment2.norm() == 0.0) continue;
      turns_deg.push_back(WrappedDegrees(
          (std::atan2(segment2.y(), segment2.x()) - std::atan2(segment1.y(), segment1.x())) *
              kDegreesPerRadian -
          best->turn_deg));
      log_scales.push_back(std::log(segment2.norm() / segment1.norm()));
    }
  }
  PairFrame frame;
  frame.trial_scale = best->scale;
  frame.num_matches = static_cast<int>(best->matches.size());
  frame.num_votes = num_votes;
  frame.rotation_deg = best->turn_deg;
  frame.scale = best->scale;
  if (!turns_deg.empty()) {
    // Turns relative to the vote's, so that the median does not straddle +-180.
    frame.rotation_deg = WrappedDegrees(best->turn_deg + Median(turns_deg));
    frame.scale = std::clamp(std::exp(Median(log_scales)), 0.25, 4.0);
  }
  return frame;
}

}  // namespace varcal
