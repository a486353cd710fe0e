#pragma once

// Writing a pair's estimate into a COLMAP database, shared by the refine and match controllers.

#include "varcal/colmap_io/database.h"
#include "varcal/consistency/consistency_check.h"
#include "varcal/estimation/relative_pose.h"

#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace varcal {

// The RANSAC seed of one pair: the user's seed combined with the pair's id, so that results do not
// depend on the order or the number of threads in which pairs are processed.
inline uint64_t PairSeed(uint64_t seed, image_t image_id1, image_t image_id2) {
  return seed ^ (ImagePairToPairId(image_id1, image_id2) * 0x9E3779B97F4A7C15ULL);
}

// Writes the pair's two_view_geometries row as COLMAP would: for a verified pair config
// CALIBRATED, the inlier matches, E, F, qvec/tvec, H NULL; for a degenerate pair PANORAMIC (pure
// rotation, with H) or PLANAR with its inliers and no pose; for any other failure what COLMAP
// writes for a pair it could not verify (no inliers, config UNDEFINED, NULL geometry). The
// covariance row is written for a verified pair and deleted otherwise. matches[i] goes with
// result.inlier_mask[i]. match_points (one per match, or empty): the points and covariances the
// pose was estimated with, when they are not the keypoints with sigma_px (least-squares matching);
// the inliers' go into the covariance row.
void WriteTwoViewResult(image_t image_id1,
                        image_t image_id2,
                        const Camera& camera1,
                        const Camera& camera2,
                        const std::vector<FeatureMatch>& matches,
                        const RelativePoseResult& result,
                        const TrivediOptions& trivedi_options,
                        Database* database,
                        const std::vector<TwoViewPoint>& match_points = {});

// How well a camera's parameters are known, for the pose covariances: from
// --ImageReader.camera_params_std (one standard deviation per parameter of the camera's model,
// for every camera: a diagonal covariance; InputError naming the camera when the count differs),
// else its stored varcal_camera_covariances row, else none (an empty matrix).
Eigen::MatrixXd CameraParamsCovariance(const Camera& camera,
                                       const std::vector<double>& params_std,
                                       const std::optional<Eigen::MatrixXd>& stored);

// --Trivedi.covariance_scaling empirical for refine and match: ApplyEmpiricalVarianceFactor.
// Returns the line that says what was applied, e.g. "empirical variance factor 1.8 applied
// (rotation loops of 56 triplets: mean d^2 5.4; split halves of 28 pairs: mean d^2 7.1)", with the
// loop outliers left out of the factor by image names (`names`), and the noise variance the
// random halves measured over the model's (1: unchanged): the caller records sigma_px times its
// root and multiplies the refined points' covariances by it.
struct EmpiricalScaling {
  std::string line;
  double noise_factor = 1;
};
EmpiricalScaling ApplyEmpiricalScaling(const std::map<image_t, ConsistencyView>& views,
                                       const std::map<image_t, std::string>& names,
                                       const std::vector<EstimatedPair>& pairs,
                                       const RelativePoseOptions& options,
                                       int num_threads,
                                       const StageProgressCallback& progress);

// One CSV row a pair of the per-pair report (--report_path).
struct TwoViewReportRow {
  std::string name1;
  std::string name2;
  int num_matches = 0;
  const RelativePoseResult* result = nullptr;
};
// windows (varcal match), one per row or empty: the in-plane turn (degrees) and scale of image 2
// each pair's matches were found with, as columns image2_rotation_deg and image2_scale (none when
// empty).
void WriteTwoViewReport(const std::string& path,
                        const std::vector<TwoViewReportRow>& rows,
                        const std::vector<std::pair<double, double>>& windows = {});

// "refined 12 pairs: 11 ok 1 too_few_matches; median epipolar RMS 0.41 px" (verb "refined").
std::string SummarizeTwoViewResults(const std::string& verb,
                                    const std::vector<const RelativePoseResult*>& results);

}  // namespace varcal
