#pragma once

// Correlation matching of Harris corners between two images, after Thacker and Mayhew (1991),
// docs/method.md section 2.
//
// For every corner a (2r+1)^2 patch I(u) is sampled around its sub-pixel position and weighted by
// a Gaussian w(u) = exp(-|u|^2 / (2 sigma^2)). Two measures are offered:
//
//   Gaussian-weighted (the paper's):  M12 = sum(w I1 I2) / sqrt(sum(w I1^2) sum(w I2^2))
//   zero-mean NCC:                    the same with I replaced by I - mu, mu = sum(w I) / sum(w)
//
// Both are dot products of unit vectors, v = sqrt(w) I / |sqrt(w) I| (after removing mu for ZNCC),
// so all the candidate correlations of an image pair are one matrix product V1 V2^T (a float
// GEMM), masked by the search region (a disparity window and/or an epipolar band).
//
// A candidate (i, j) must lie in the search region and pass
//   - the strength asymmetry cut  |C1 - C2| / (C1 + C2) < eta    (C the Harris strengths),
//   - the absolute cut            M12 > rho.
// The candidates of each corner form a list ordered by M12, both ways (1 -> 2 and 2 -> 1).
// A pair (i, j) is a match when j heads i's list and i heads j's list (mutual best: one to one),
// and it passes the ambiguity cut: no other candidate in either list has M > M12 - delta. By
// default the lists for this cut also hold the runner-ups below rho (down to rho - delta): a pair
// just above rho with a rival just below it is as ambiguous as one with a rival above it.
//
// Correlation patches are not invariant to a rotation in the image plane or to a change of scale.
// Image 2's patches can be sampled on a window turned by any angle and scaled
// (image2_rotation_deg, image2_scale): for a pair whose second image is turned (a camera rolled
// about its axis, an aerial survey flown in any heading) or taken closer or farther. A quarter
// turn at scale 1 (90, 180 or 270 degrees, as some views of the Middlebury temple ring) keeps the
// window's integer offsets, and the weight is radial, so its patch is the same samples in another
// order and costs nothing more; any other window is sampled bilinearly. Where the turn and scale
// of a pair are not known, each corner's patch can be sampled in its own frame, turned by the
// corner's orientation (CornerOrientations, the direction of its intensity centroid): rotation
// invariant, but less precise than a common turn, so it serves to predict the pair's turn and
// scale (matching/pair_frame.h).

#include "varcal/features/harris_detector.h"
#include "varcal/features/image.h"
#include "varcal/matching/epipolar_band.h"
#include "varcal/util/types.h"

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

enum class CorrelationMeasure {
  // M12 = sum(w I1 I2) / sqrt(sum(w I1^2) sum(w I2^2)); invariant to a gain (I -> a I) only.
  kGaussianWeighted,
  // Gaussian-weighted zero-mean NCC; invariant to gain and offset (I -> a I + b).
  kZeroMeanNCC,
};

// "gaussian_weighted" / "zncc"; the parser returns false for an unknown name.
std::string CorrelationMeasureToString(CorrelationMeasure measure);
bool CorrelationMeasureFromString(const std::string& name, CorrelationMeasure* measure);

// Whether degrees is a quarter turn: 0, 90, 180 or 270.
bool IsQuarterTurn(double degrees);
// The matrix s R of a turn by degrees (any angle) and a scale s, R u as
// CorrelationMatchingOptions::image2_rotation_deg defines it; exact for quarter turns.
Eigen::Matrix2d WindowMatrix(double degrees, double scale = 1.0);

// Defaults of the absolute cut rho and the ambiguity margin delta for each measure, chosen from the
// measurements of matching_benchmark (see the comments in correlation_matcher.cc and the report
// there). The Gaussian-weighted measure of non-negative images lies close to 1 for any two patches
// of similar brightness, so its rho and delta are much closer to 1 and 0 than those of ZNCC.
double DefaultMinCorrelation(CorrelationMeasure measure);
double DefaultAmbiguityMargin(CorrelationMeasure measure);

struct CorrelationMatchingOptions {
  // The correlation measure. ZNCC is the default: on the real pairs it gives more matches at the
  // same precision (matching_benchmark, "measure" table).
  CorrelationMeasure measure = CorrelationMeasure::kZeroMeanNCC;
  // Patch radius r: the window is (2r + 1)^2 pixels, centred on the corner's sub-pixel position
  // (bilinear interpolation; pixels outside the image repeat the border). 7 (15 x 15) gives more
  // matches and a higher precision than 5 or 3 on every real pair measured, at about twice the
  // cost of 5 (matching_benchmark, table 3).
  int patch_radius = 7;
  // Scale of the Gaussian weight w over the window, pixels (0.6 r: the weight at the window's
  // edge is exp(-1 / (2 0.36)) = 0.25).
  double patch_sigma_px = 4.2;
  // Strength asymmetry cut eta: a candidate needs |C1 - C2| / (C1 + C2) < eta. 0.85 allows a
  // factor of about 12 in strength (1.8 in contrast). Values >= 1 disable the cut.
  double max_strength_asymmetry = 0.85;
  // Absolute cut rho: a candidate needs M12 > rho. Unset: DefaultMinCorrelation(measure).
  std::optional<double> min_correlation;
  // Ambiguity cut delta: a mutual best pair is rejected when either of its candidate lists holds
  // another candidate with M > M12 - delta. Unset: DefaultAmbiguityMargin(measure).
  std::optional<double> ambiguity_margin;
  // Whether candidates below rho (down to rho - delta, those that can matter) count as rivals in
  // the ambiguity cut. The paper's lists hold only candidates that passed the cuts (false, the
  // default); true rejects a pair just above rho whose runner-up lies just below it. On the
  // opencv-doc chessboard rig most wrong unguided matches are such pairs (matching_benchmark,
  // table 1: 84 % -> 91 % precision), but the cut also costs right matches: on the 6 opencv-doc
  // images of e2e/colmap_real_test (left/right01-03) it left too few for colmap mapper to build a
  // model, against 6/6 registered with the paper's rule.
  bool ambiguity_below_min_correlation = false;
  // Disparity window: corner j of image 2 is a candidate for corner i of image 1 only if
  // |x2 - x1 - disparity_offset_x| <= max_disparity_x_px and likewise in y; 0 means no limit on
  // that axis (the whole image). For a side-by-side stereo pair with camera 2 to the right, the
  // disparity x2 - x1 is negative: an offset of -max_disparity_x_px / 2 centres the window.
  double max_disparity_x_px = 0.0;
  double max_disparity_y_px = 0.0;
  double disparity_offset_x_px = 0.0;
  double disparity_offset_y_px = 0.0;
  // In-plane turn of image 2 against image 1, degrees (any angle in [-360, 360]). In pixel
  // coordinates (x right, y down) the offset u from a corner of image 1 is compared with the offset
  // s R u from a corner of image 2, R = [cos -sin; sin cos] (90 turns the x axis onto the y axis:
  // clockwise as displayed; a camera rolled by +90 deg about its optical axis, z forward) and s =
  // image2_scale (image 2 shows the scene s times larger). The disparity window bounds x2' - x1
  // instead of x2 - x1, where x2' = c1 + (s R)^-1 (x2 - c2) is image 2's corner turned back onto
  // image 1 about the image centres c = (width / 2, height / 2): the window of the upright pair.
  // The epipolar band needs no turn (it is geometry, not appearance).
  double image2_rotation_deg = 0.0;
  double image2_scale = 1.0;
  // Length of each corner's candidate list (the best candidates by M12). The mutual best and the
  // ambiguity cut need at least 2.
  int max_num_candidates = 8;
  // Corners of image 1 per block of the correlation matrix (the matrix is computed block by block,
  // block x all corners of image 2, to bound memory). Results do not depend on it.
  int block_size = 512;

  bool Check() const;
  // The value of the cuts after resolving the per-measure defaults.
  double MinCorrelation() const;
  double AmbiguityMargin() const;
};

// Matches the corners of two images (see the top of this file). When band is given, a candidate
// must also be compatible with it (the corners are given in the pixels of band's cameras). Image
// 2's patches and the disparity window are turned by options.image2_rotation_deg and scaled by
// options.image2_scale.
// Returns the matches (point2D_idx1 indexes corners1, point2D_idx2 corners2), ordered by
// point2D_idx1. Throws std::invalid_argument when options.Check() fails or an image is empty.
std::vector<FeatureMatch> MatchCorners(const GrayImage& image1,
                                       const std::vector<Corner>& corners1,
                                       const GrayImage& image2,
                                       const std::vector<Corner>& corners2,
                                       const CorrelationMatchingOptions& options,
                                       const EpipolarBand* band = nullptr);

// As MatchCorners, also returning the correlation M12 of each match (same order).
std::vector<FeatureMatch> MatchCorners(const GrayImage& image1,
                                       const std::vector<Corner>& corners1,
                                       const GrayImage& image2,
                                       const std::vector<Corner>& corners2,
                                       const CorrelationMatchingOptions& options,
                                       const EpipolarBand* band,
                                       std::vector<float>* correlations);

// The orientation of each corner, radians in (-pi, pi]: the direction, in pixel coordinates (x
// right, y down), from the corner to the centroid of the intensity around it (zero-mean,
// Gaussian-weighted with sigma = 1.5 patch_sigma_px out to 2 sigma, sampled at scale times those
// offsets). It turns with the
// image: under a turn R by theta of the image the orientation grows by theta.
std::vector<double> CornerOrientations(const GrayImage& image,
                                       const std::vector<Corner>& corners,
                                       const CorrelationMatchingOptions& options,
                                       double scale = 1.0);

namespace internal {

// Row-major matrix of patch vectors, one row per corner.
using PatchMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The unit patch vectors v (one row per corner, (2r + 1)^2 columns; a flat patch gives v = 0), so
// that M12 = v1 . v2 for the chosen measure. Entry u of corner k's vector holds the image at the
// corner + A_k u, A_k = frames[k] (frames.size() == corners.size()), or frames[0] for every corner
// (one entry), or the identity (none).
PatchMatrix ComputePatchVectors(const GrayImage& image,
                                const std::vector<Corner>& corners,
                                const CorrelationMatchingOptions& options,
                                const std::vector<Eigen::Matrix2d>& frames = {});

struct MatchCandidate {
  int index = -1;           // index of the corner in the other image
  float correlation = 0.f;  // M12
};

// The candidate lists of both images, each ordered by decreasing correlation and capped at
// max_num_candidates. Add every admissible candidate once (in any order).
class CandidateLists {
 public:
  CandidateLists(int num_corners1, int num_corners2, int max_num_candidates);
  void Add(int index1, int index2, float correlation);
  const std::vector<MatchCandidate>& List1(int index1) const { return lists1_[index1]; }
  const std::vector<MatchCandidate>& List2(int index2) const { return lists2_[index2]; }
  // Mutual best pairs whose correlation exceeds min_correlation and that pass the ambiguity cut
  // with margin delta, ordered by index1.
  std::vector<FeatureMatch> SelectMatches(double min_correlation,
                                          double ambiguity_margin,
                                          std::vector<float>* correlations = nullptr) const;

 private:
  static void Insert(std::vector<MatchCandidate>* list, MatchCandidate candidate, int capacity);
  int capacity_;
  std::vector<std::vector<MatchCandidate>> lists1_;
  std::vector<std::vector<MatchCandidate>> lists2_;
};

// MatchCorners on given patch vectors (ComputePatchVectors' rows for the corners): the search
// region, the cuts and the selection.
std::vector<FeatureMatch> MatchPatchVectors(const GrayImage& image1,
                                            const std::vector<Corner>& corners1,
                                            const PatchMatrix& vectors1,
                                            const GrayImage& image2,
                                            const std::vector<Corner>& corners2,
                                            const PatchMatrix& vectors2,
                                            const CorrelationMatchingOptions& options,
                                            const EpipolarBand* band,
                                            std::vector<float>* correlations);

// The selection of MatchCorners on a given correlation matrix (n1 x n2): entries that are NaN are
// outside the search region; the asymmetry cut uses the strengths, then the candidate lists, the
// mutual best, the absolute cut and the ambiguity cut follow as in MatchCorners.
std::vector<FeatureMatch> MatchCorrelationMatrix(const Eigen::MatrixXf& correlations,
                                                 const std::vector<double>& strengths1,
                                                 const std::vector<double>& strengths2,
                                                 const CorrelationMatchingOptions& options);

}  // namespace internal
}  // namespace varcal
