#include "varcal/fusion/fusion_test_utils.h"

#include "varcal/estimation/pose_manifold.h"
#include "varcal/util/logging.h"

#include <Eigen/Cholesky>

namespace varcal {
namespace fusion_testing {

Rigid3d StereoRigTruth() {
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(DegToRad(2.0), Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(DegToRad(0.5), Eigen::Vector3d::UnitX()));
  return Rigid3d(rotation, Eigen::Vector3d(-1, 0.02, 0.05).normalized());
}

SyntheticTwoViewOptions RigSceneOptions(const Rigid3d& cam2_from_cam1) {
  SyntheticTwoViewOptions options;
  options.focal_length_px = 800;
  options.num_points = 200;
  options.noise_px = 0.5;
  options.min_baseline = 1;
  options.max_baseline = 1;
  options.cam2_from_cam1 = cam2_from_cam1;
  return options;
}

RelativePoseOptions RigEstimatorOptions() {
  RelativePoseOptions options;
  options.trivedi.sigma_px = 0.5;
  options.ransac.random_seed = 42;
  return options;
}

MeasuredPair MeasurePair(const Rigid3d& truth, std::mt19937_64* rng) {
  const SyntheticTwoView view = SynthesizeTwoView(RigSceneOptions(truth), rng);
  const RelativePoseOptions options = RigEstimatorOptions();
  const RelativePoseResult result =
      EstimateRelativePose(view.camera1, view.camera2, view.points1_px, view.points2_px, options);
  THROW_CHECK(result.status == RelativePoseStatus::kSuccess);
  MeasuredPair pair;
  pair.truth = view.cam2_from_cam1;
  pair.measurement.cam2_from_cam1 = result.cam2_from_cam1;
  pair.measurement.covariance = result.covariance;
  pair.measurement.num_inliers = result.num_inliers;
  pair.covariance_a_priori = result.covariance_a_priori;
  for (size_t i = 0; i < view.points1_px.size(); ++i) {
    if (!result.inlier_mask[i]) continue;
    pair.inliers.push_back(MakeTrivediCorrespondence(
        view.camera1, view.camera2, view.points1_px[i], view.points2_px[i], options.trivedi));
  }
  return pair;
}

PoseMeasurement SampleMeasurement(const Rigid3d& truth,
                                  const Matrix5d& covariance5,
                                  std::mt19937_64* rng) {
  std::normal_distribution<double> normal;
  Vector5d standard;
  for (int k = 0; k < 5; ++k) standard(k) = normal(*rng);
  const Matrix5d factor = covariance5.llt().matrixL();
  PoseMeasurement measurement;
  measurement.cam2_from_cam1 = RelativePosePlus(truth, factor * standard);
  measurement.covariance =
      EmbedTangentCovariance(covariance5, measurement.cam2_from_cam1.translation);
  measurement.num_inliers = 200;
  return measurement;
}

}  // namespace fusion_testing
}  // namespace varcal
