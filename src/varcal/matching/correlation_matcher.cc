#include "varcal/matching/correlation_matcher.h"

#include "varcal/util/enum_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>

namespace varcal {
namespace {

// Defaults of the cuts, from matching_benchmark's sweeps over real pairs (tables 2 of its output):
// EuRoC V1_01 stereo pairs judged by the reference epipolar geometry (Sampson distance < 1.5 px),
// the aloe pair judged by |dy| < 1.5 px, the opencv-doc chessboard rig judged by its own stereo
// calibration. delta was chosen as the smallest margin that keeps the precision on EuRoC at or
// above 98 % on every pair (the count falls steadily as delta grows; precision rises until about
// 0.05 for ZNCC and 0.008 for the Gaussian-weighted measure, then levels off). rho matters much
// less than delta once delta is set: 0.9 for ZNCC removes low-contrast, noise-dominated
// candidates at a cost of ~3 % of the matches; the Gaussian-weighted measure of non-negative
// images is near 1 for any two patches of similar brightness, so the paper's 0.99 mainly removes
// true matches under a brightness offset; 0.98 keeps them at equal precision.
constexpr double kGaussianMinCorrelation = 0.98;
constexpr double kGaussianAmbiguityMargin = 0.008;
constexpr double kZnccMinCorrelation = 0.9;
constexpr double kZnccAmbiguityMargin = 0.05;

// A patch whose weighted norm is below this (grey levels) is flat: its vector is zero, so it
// correlates with nothing (M = 0 fails any sensible absolute cut).
constexpr double kMinPatchNorm = 1e-6;

// The lowest correlation a candidate list holds: rho, or rho - delta when runner-ups below rho
// count for the ambiguity cut (lower ones cannot reach M12 - delta of a pair above rho).
double CandidateFloor(const CorrelationMatchingOptions& options) {
  return options.ambiguity_below_min_correlation
             ? options.MinCorrelation() - options.AmbiguityMargin()
             : options.MinCorrelation();
}

// R u for a quarter turn R by rotation_deg (see image2_rotation_deg): exact, also for integers.
template <typename T>
Eigen::Matrix<T, 2, 1> Turn(const Eigen::Matrix<T, 2, 1>& u, int rotation_deg) {
  switch (rotation_deg) {
    case 90:
      return {-u.y(), u.x()};
    case 180:
      return -u;
    case 270:
      return {u.y(), -u.x()};
    default:
      return u;
  }
}

// degrees in [0, 360).
double NormalizedDegrees(double degrees) {
  const double normalized = std::fmod(degrees, 360.0);
  return normalized < 0.0 ? normalized + 360.0 : normalized;
}

// Where the disparity window sees corner x2_px of image 2: turned back, c1 + (s R)^-1 (x2 - c2)
// with the image centres c; x2 itself without a turn or scale (the same when the images have the
// same size).
Eigen::Vector2d WindowPosition(const GrayImage& image1,
                               const GrayImage& image2,
                               const Eigen::Vector2d& x2_px,
                               const CorrelationMatchingOptions& options) {
  if (NormalizedDegrees(options.image2_rotation_deg) == 0.0 && options.image2_scale == 1.0) {
    return x2_px;
  }
  const Eigen::Vector2d centre1(0.5 * image1.width, 0.5 * image1.height);
  const Eigen::Vector2d centre2(0.5 * image2.width, 0.5 * image2.height);
  return centre1 +
         WindowMatrix(-options.image2_rotation_deg, 1.0 / options.image2_scale) * (x2_px - centre2);
}

// Whether every entry of the frame is -1, 0 or 1 (a quarter turn, possibly mirrored): integer
// offsets stay integers.
bool IsIntegerFrame(const Eigen::Matrix2d& frame) {
  return (frame.array() == 0.0 || frame.array().abs() == 1.0).all();
}

// |C1 - C2| / (C1 + C2), 0 when both strengths are zero.
double StrengthAsymmetry(double strength1, double strength2) {
  const double sum = strength1 + strength2;
  if (sum == 0.0) return 0.0;
  return std::abs(strength1 - strength2) / std::abs(sum);
}

}  // namespace

std::string CorrelationMeasureToString(CorrelationMeasure measure) {
  switch (measure) {
    case CorrelationMeasure::kGaussianWeighted:
      return "gaussian_weighted";
    case CorrelationMeasure::kZeroMeanNCC:
      return "zncc";
  }
  return "unknown";
}

bool CorrelationMeasureFromString(const std::string& name, CorrelationMeasure* measure) {
  THROW_CHECK(measure != nullptr);
  return EnumFromString(name,
                        {CorrelationMeasure::kGaussianWeighted, CorrelationMeasure::kZeroMeanNCC},
                        &CorrelationMeasureToString,
                        measure);
}

bool IsQuarterTurn(double degrees) {
  return degrees == 0 || degrees == 90 || degrees == 180 || degrees == 270;
}

Eigen::Matrix2d WindowMatrix(double degrees, double scale) {
  THROW_CHECK(std::isfinite(degrees));
  const double normalized = NormalizedDegrees(degrees);
  Eigen::Matrix2d turn;
  if (IsQuarterTurn(normalized)) {
    const int quarter = static_cast<int>(normalized);
    turn.col(0) = Turn(Eigen::Vector2d::UnitX().eval(), quarter);
    turn.col(1) = Turn(Eigen::Vector2d::UnitY().eval(), quarter);
  } else {
    const double radians = normalized * M_PI / 180.0;
    turn << std::cos(radians), -std::sin(radians), std::sin(radians), std::cos(radians);
  }
  return scale * turn;
}

double DefaultMinCorrelation(CorrelationMeasure measure) {
  return measure == CorrelationMeasure::kGaussianWeighted ? kGaussianMinCorrelation
                                                          : kZnccMinCorrelation;
}

double DefaultAmbiguityMargin(CorrelationMeasure measure) {
  return measure == CorrelationMeasure::kGaussianWeighted ? kGaussianAmbiguityMargin
                                                          : kZnccAmbiguityMargin;
}

bool CorrelationMatchingOptions::Check() const {
  CHECK_OPTION_GE(patch_radius, 1);
  CHECK_OPTION_LE(patch_radius, 32);
  CHECK_OPTION_GT(patch_sigma_px, 0.0);
  CHECK_OPTION_GT(max_strength_asymmetry, 0.0);
  if (min_correlation) {
    CHECK_OPTION_GE(*min_correlation, -1.0);
    CHECK_OPTION_LT(*min_correlation, 1.0);
  }
  if (ambiguity_margin) CHECK_OPTION_GE(*ambiguity_margin, 0.0);
  CHECK_OPTION_GE(max_disparity_x_px, 0.0);
  CHECK_OPTION_GE(max_disparity_y_px, 0.0);
  CHECK_OPTION(std::isfinite(disparity_offset_x_px));
  CHECK_OPTION(std::isfinite(disparity_offset_y_px));
  CHECK_OPTION(std::isfinite(image2_rotation_deg));
  CHECK_OPTION_LE(std::abs(image2_rotation_deg), 360.0);
  CHECK_OPTION_GE(image2_scale, 0.25);
  CHECK_OPTION_LE(image2_scale, 4.0);
  CHECK_OPTION_GE(max_num_candidates, 2);
  CHECK_OPTION_GE(block_size, 1);
  return true;
}

double CorrelationMatchingOptions::MinCorrelation() const {
  return min_correlation ? *min_correlation : DefaultMinCorrelation(measure);
}

double CorrelationMatchingOptions::AmbiguityMargin() const {
  return ambiguity_margin ? *ambiguity_margin : DefaultAmbiguityMargin(measure);
}

std::vector<double> CornerOrientations(const GrayImage& image,
                                       const std::vector<Corner>& corners,
                                       const CorrelationMatchingOptions& options,
                                       double scale) {
  THROW_CHECK(options.Check());
  THROW_CHECK(!image.IsEmpty());
  THROW_CHECK_GT(scale, 0.0);
  // The weights on the integer grid of offsets u (image 1's pixels), the samples at corner + s u.
  const double sigma = 1.5 * options.patch_sigma_px;
  const int radius = static_cast<int>(std::ceil(2.0 * sigma));
  struct Tap {
    Eigen::Vector2d offset;  // s u
    Eigen::Vector2d moment;  // w(u) u
  };
  std::vector<Tap> taps;
  for (int dv = -radius; dv <= radius; ++dv) {
    for (int du = -radius; du <= radius; ++du) {
      if (du * du + dv * dv > radius * radius) continue;
      const double w = std::exp(-(du * du + dv * dv) / (2.0 * sigma * sigma));
      taps.push_back({scale * Eigen::Vector2d(du, dv), w * Eigen::Vector2d(du, dv)});
    }
  }
  // The taps are symmetric about the corner (sum w u = 0), so the moment of I - mean is that of I.
  std::vector<double> orientations(corners.size(), 0.0);
  for (size_t k = 0; k < corners.size(); ++k) {
    const Eigen::Vector2d& xy = corners[k].xy_px;
    Eigen::Vector2d moment = Eigen::Vector2d::Zero();
    for (const Tap& tap : taps) {
      moment +=
          SampleBilinear(image, xy.x() + tap.offset.x(), xy.y() + tap.offset.y()) * tap.moment;
    }
    orientations[k] = std::atan2(moment.y(), moment.x());
  }
  return orientations;
}

namespace internal {

PatchMatrix ComputePatchVectors(const GrayImage& image,
                                const std::vector<Corner>& corners,
                                const CorrelationMatchingOptions& options,
                                const std::vector<Eigen::Matrix2d>& frames) {
  THROW_CHECK(options.Check());
  THROW_CHECK(frames.size() <= 1 || frames.size() == corners.size());
  THROW_CHECK(!image.IsEmpty());
  const int r = options.patch_radius;
  const int side = 2 * r + 1;
  const int dim = side * side;
  // sqrt(w(u)), w(u) = exp(-|u|^2 / (2 sigma^2)), u the offset from the corner in pixels.
  Eigen::VectorXd sqrt_weight(dim);
  for (int dv = -r; dv <= r; ++dv) {
    for (int du = -r; du <= r; ++du) {
      const double w =
          std::exp(-(du * du + dv * dv) / (2.0 * options.patch_sigma_px * options.patch_sigma_px));
      sqrt_weight((dv + r) * side + (du + r)) = std::sqrt(w);
    }
  }
  const double sum_weight = sqrt_weight.squaredNorm();

  PatchMatrix vectors(static_cast<Eigen::Index>(corners.size()), dim);
  Eigen::VectorXd patch(dim);
  for (size_t k = 0; k < corners.size(); ++k) {
    const Eigen::Vector2d& xy = corners[k].xy_px;
    const Eigen::Matrix2d frame = frames.empty()       ? Eigen::Matrix2d::Identity()
                                  : frames.size() == 1 ? frames[0]
                                                       : frames[k];
    if (IsIntegerFrame(frame)) {
      // A quarter turn: integer offsets, the same samples as upright in another order.
      const Eigen::Matrix2i turn = frame.cast<int>();
      for (int dv = -r; dv <= r; ++dv) {
        for (int du = -r; du <= r; ++du) {
          const Eigen::Vector2i offset = turn * Eigen::Vector2i(du, dv);
          patch((dv + r) * side + (du + r)) =
              SampleBilinear(image, xy.x() + offset.x(), xy.y() + offset.y());
        }
      }
    } else {
      for (int dv = -r; dv <= r; ++dv) {
        for (int du = -r; du <= r; ++du) {
          const Eigen::Vector2d offset = frame * Eigen::Vector2d(du, dv);
          patch((dv + r) * side + (du + r)) =
              SampleBilinear(image, xy.x() + offset.x(), xy.y() + offset.y());
        }
      }
    }
    if (options.measure == CorrelationMeasure::kZeroMeanNCC) {
      // mu = sum(w I) / sum(w); the vector holds sqrt(w) (I - mu).
      const double mean = sqrt_weight.cwiseAbs2().dot(patch) / sum_weight;
      patch.array() -= mean;
    }
    // v = sqrt(w) I / |sqrt(w) I|, so that v1 . v2 = sum(w I1 I2) / sqrt(sum(w I1^2) sum(w I2^2)).
    patch.array() *= sqrt_weight.array();
    const double norm = patch.norm();
    if (norm > kMinPatchNorm) {
      vectors.row(static_cast<Eigen::Index>(k)) = (patch / norm).cast<float>().transpose();
    } else {
      vectors.row(static_cast<Eigen::Index>(k)).setZero();
    }
  }
  return vectors;
}

CandidateLists::CandidateLists(int num_corners1, int num_corners2, int max_num_candidates)
    : capacity_(max_num_candidates), lists1_(num_corners1), lists2_(num_corners2) {
  THROW_CHECK_GE(max_num_candidates, 1);
}

void CandidateLists::Insert(std::vector<MatchCandidate>* list,
                            MatchCandidate candidate,
                            int capacity) {
  if (static_cast<int>(list->size()) >= capacity &&
      !(candidate.correlation > list->back().correlation)) {
    return;
  }
  // Ordered by decreasing correlation; among equals, the one added first stays first.
  const auto position = std::upper_bound(
      list->begin(), list->end(), candidate, [](const MatchCandidate& a, const MatchCandidate& b) {
        return a.correlation > b.correlation;
      });
  list->insert(position, candidate);
  if (static_cast<int>(list->size()) > capacity) list->pop_back();
}

void CandidateLists::Add(int index1, int index2, float correlation) {
  THROW_CHECK(index1 >= 0 && index1 < static_cast<int>(lists1_.size()));
  THROW_CHECK(index2 >= 0 && index2 < static_cast<int>(lists2_.size()));
  Insert(&lists1_[index1], MatchCandidate{index2, correlation}, capacity_);
  Insert(&lists2_[index2], MatchCandidate{index1, correlation}, capacity_);
}

std::vector<FeatureMatch> CandidateLists::SelectMatches(double min_correlation,
                                                        double ambiguity_margin,
                                                        std::vector<float>* correlations) const {
  std::vector<FeatureMatch> matches;
  if (correlations != nullptr) correlations->clear();
  for (size_t i = 0; i < lists1_.size(); ++i) {
    const std::vector<MatchCandidate>& list1 = lists1_[i];
    if (list1.empty()) continue;
    const int j = list1.front().index;
    const std::vector<MatchCandidate>& list2 = lists2_[j];
    // Mutual best: j heads i's list and i heads j's list (one to one).
    if (list2.empty() || list2.front().index != static_cast<int>(i)) continue;
    const double best = list1.front().correlation;
    if (!(best > min_correlation)) continue;
    // Ambiguity: the runner-up of either list (the lists are ordered) within delta of the best.
    if (list1.size() > 1 && list1[1].correlation > best - ambiguity_margin) continue;
    if (list2.size() > 1 && list2[1].correlation > best - ambiguity_margin) continue;
    matches.push_back(FeatureMatch{static_cast<point2D_t>(i), static_cast<point2D_t>(j)});
    if (correlations != nullptr) correlations->push_back(list1.front().correlation);
  }
  return matches;
}

std::vector<FeatureMatch> MatchCorrelationMatrix(const Eigen::MatrixXf& correlations,
                                                 const std::vector<double>& strengths1,
                                                 const std::vector<double>& strengths2,
                                                 const CorrelationMatchingOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK_EQ(static_cast<size_t>(correlations.rows()), strengths1.size());
  THROW_CHECK_EQ(static_cast<size_t>(correlations.cols()), strengths2.size());
  const double min_correlation = options.MinCorrelation();
  const double candidate_floor = CandidateFloor(options);
  CandidateLists lists(static_cast<int>(correlations.rows()),
                       static_cast<int>(correlations.cols()),
                       options.max_num_candidates);
  for (Eigen::Index i = 0; i < correlations.rows(); ++i) {
    for (Eigen::Index j = 0; j < correlations.cols(); ++j) {
      const float m = correlations(i, j);
      if (std::isnan(m) || !(m > candidate_floor)) continue;
      if (!(StrengthAsymmetry(strengths1[i], strengths2[j]) < options.max_strength_asymmetry)) {
        continue;
      }
      lists.Add(static_cast<int>(i), static_cast<int>(j), m);
    }
  }
  return lists.SelectMatches(min_correlation, options.AmbiguityMargin());
}

}  // namespace internal

std::vector<FeatureMatch> MatchCorners(const GrayImage& image1,
                                       const std::vector<Corner>& corners1,
                                       const GrayImage& image2,
                                       const std::vector<Corner>& corners2,
                                       const CorrelationMatchingOptions& options,
                                       const EpipolarBand* band) {
  return MatchCorners(image1, corners1, image2, corners2, options, band, nullptr);
}

std::vector<FeatureMatch> MatchCorners(const GrayImage& image1,
                                       const std::vector<Corner>& corners1,
                                       const GrayImage& image2,
                                       const std::vector<Corner>& corners2,
                                       const CorrelationMatchingOptions& options,
                                       const EpipolarBand* band,
                                       std::vector<float>* correlations) {
  THROW_CHECK(options.Check());
  THROW_CHECK(!image1.IsEmpty());
  THROW_CHECK(!image2.IsEmpty());
  THROW_CHECK_EQ(image1.data.size(), static_cast<size_t>(image1.width) * image1.height);
  THROW_CHECK_EQ(image2.data.size(), static_cast<size_t>(image2.width) * image2.height);
  if (correlations != nullptr) correlations->clear();
  if (corners1.empty() || corners2.empty()) return {};

  // Unit patch vectors: M12 = V1 V2^T.
  const internal::PatchMatrix vectors1 = internal::ComputePatchVectors(image1, corners1, options);
  const internal::PatchMatrix vectors2 = internal::ComputePatchVectors(
      image2, corners2, options, {WindowMatrix(options.image2_rotation_deg, options.image2_scale)});
  return internal::MatchPatchVectors(
      image1, corners1, vectors1, image2, corners2, vectors2, options, band, correlations);
}

namespace internal {

std::vector<FeatureMatch> MatchPatchVectors(const GrayImage& image1,
                                            const std::vector<Corner>& corners1,
                                            const PatchMatrix& vectors1,
                                            const GrayImage& image2,
                                            const std::vector<Corner>& corners2,
                                            const PatchMatrix& vectors2,
                                            const CorrelationMatchingOptions& options,
                                            const EpipolarBand* band,
                                            std::vector<float>* correlations) {
  THROW_CHECK_EQ(static_cast<size_t>(vectors1.rows()), corners1.size());
  THROW_CHECK_EQ(static_cast<size_t>(vectors2.rows()), corners2.size());
  if (correlations != nullptr) correlations->clear();
  const int n1 = static_cast<int>(corners1.size());
  const int n2 = static_cast<int>(corners2.size());
  if (n1 == 0 || n2 == 0) return {};
  // Where the disparity window sees image 2's corners (turned back for a turned image 2).
  std::vector<Eigen::Vector2d> window_points2;
  window_points2.reserve(n2);
  for (const Corner& corner : corners2) {
    window_points2.push_back(WindowPosition(image1, image2, corner.xy_px, options));
  }

  // Normalized points and their covariances for the band, prepared once per corner.
  std::vector<EpipolarBand::Point> band_points1;
  std::vector<EpipolarBand::Point> band_points2;
  if (band != nullptr) {
    band_points1.reserve(n1);
    band_points2.reserve(n2);
    for (const Corner& corner : corners1) {
      band_points1.push_back(band->PrepareImage1Point(corner.xy_px));
    }
    for (const Corner& corner : corners2) {
      band_points2.push_back(band->PrepareImage2Point(corner.xy_px));
    }
  }

  const float candidate_floor = static_cast<float>(CandidateFloor(options));
  const double max_dx = options.max_disparity_x_px;
  const double max_dy = options.max_disparity_y_px;
  internal::CandidateLists lists(n1, n2, options.max_num_candidates);
  // Column-major n2 x block: column i holds the correlations of corner i of the block with all the
  // corners of image 2, contiguous for the scan below.
  Eigen::MatrixXf block_correlations;
  for (int begin = 0; begin < n1; begin += options.block_size) {
    const int size = std::min(options.block_size, n1 - begin);
    // One float GEMM per block: (n2 x d) (d x size).
    block_correlations.noalias() = vectors2 * vectors1.middleRows(begin, size).transpose();
    for (int b = 0; b < size; ++b) {
      const int i = begin + b;
      const Eigen::Vector2d& x1 = corners1[i].xy_px;
      const float* column = block_correlations.col(b).data();
      for (int j = 0; j < n2; ++j) {
        // Cheapest tests first: the absolute cut rejects almost every entry.
        const float m = column[j];
        if (!(m > candidate_floor)) continue;
        const Eigen::Vector2d& x2 = window_points2[j];
        if (max_dx > 0.0 && std::abs(x2.x() - x1.x() - options.disparity_offset_x_px) > max_dx) {
          continue;
        }
        if (max_dy > 0.0 && std::abs(x2.y() - x1.y() - options.disparity_offset_y_px) > max_dy) {
          continue;
        }
        if (!(StrengthAsymmetry(corners1[i].strength, corners2[j].strength) <
              options.max_strength_asymmetry)) {
          continue;
        }
        if (band != nullptr && !band->IsCompatible(band_points1[i], band_points2[j])) continue;
        lists.Add(i, j, m);
      }
    }
  }
  return lists.SelectMatches(options.MinCorrelation(), options.AmbiguityMargin(), correlations);
}

}  // namespace internal
}  // namespace varcal
