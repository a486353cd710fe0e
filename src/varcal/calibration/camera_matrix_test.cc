#include "varcal/calibration/camera_matrix.h"

#include "varcal/calibration/gold_standard.h"
#include "varcal/calibration/points_file.h"
#include "varcal/testing/random_draws.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <fstream>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

CameraMatrixDecomposition TrueCamera() {
  CameraMatrixDecomposition camera;
  camera.K << 1500, 2.5, 790, 0, 1480, 610, 0, 0, 1;
  camera.R = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()) *
              Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX()) *
              Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()))
                 .toRotationMatrix();
  camera.C = Eigen::Vector3d(-0.4, 0.3, -2.5);
  return camera;
}

// Points in a cube in front of the camera and their exact images.
void MakePoints(const Matrix34d& P,
                int count,
                std::vector<Eigen::Vector3d>* points3D,
                std::vector<Eigen::Vector2d>* points2D) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  for (int i = 0; i < count; ++i) {
    points3D->push_back(DrawVector3(uniform, &rng));
    points2D->push_back((P * points3D->back().homogeneous()).hnormalized());
  }
}

// a and b equal up to scale and sign, elementwise within tolerance after scaling b onto a.
void ExpectProportional(const Matrix34d& a, const Matrix34d& b, double tolerance) {
  const double scale = a.cwiseProduct(b).sum() / b.squaredNorm();
  EXPECT_LT((a - scale * b).cwiseAbs().maxCoeff(), tolerance) << a << "\n\n" << scale * b;
}

TEST(CameraMatrix, DltAndDecompositionRecoverAnExactCamera) {
  const CameraMatrixDecomposition truth = TrueCamera();
  const Matrix34d P_true = ComposeCameraMatrix(truth);
  std::vector<Eigen::Vector3d> points3D;
  std::vector<Eigen::Vector2d> points2D;
  MakePoints(P_true, 12, &points3D, &points2D);
  const Matrix34d P = EstimateCameraMatrixDlt(points3D, points2D);
  EXPECT_NEAR(P.norm(), 1.0, 1e-12);
  ExpectProportional(P_true / P_true.norm(), P, 1e-10);
  for (double error : ReprojectionErrors(P, points3D, points2D)) EXPECT_LT(error, 1e-8);
  // The decomposition, whatever P's sign: K with a positive diagonal, a rotation, the centre.
  for (const double sign : {1.0, -1.0}) {
    const CameraMatrixDecomposition decomposition = DecomposeCameraMatrix(sign * P);
    EXPECT_LT((decomposition.K - truth.K).cwiseAbs().maxCoeff(), 1e-6) << decomposition.K;
    EXPECT_LT((decomposition.R - truth.R).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_NEAR(decomposition.R.determinant(), 1.0, 1e-12);
    EXPECT_LT((decomposition.R * decomposition.R.transpose() - Eigen::Matrix3d::Identity())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-12);
    EXPECT_LT((decomposition.C - truth.C).norm(), 1e-9);
    // C is P's right null vector.
    EXPECT_LT((P * decomposition.C.homogeneous()).norm(), 1e-12);
    ExpectProportional(P, ComposeCameraMatrix(decomposition), 1e-12);
  }
}

TEST(CameraMatrix, BadInputs) {
  const Matrix34d P = ComposeCameraMatrix(TrueCamera());
  std::vector<Eigen::Vector3d> points3D;
  std::vector<Eigen::Vector2d> points2D;
  MakePoints(P, 5, &points3D, &points2D);
  EXPECT_THROW(EstimateCameraMatrixDlt(points3D, points2D), InputError);  // 5 < 6
  MakePoints(P, 5, &points3D, &points2D);
  points2D.pop_back();
  EXPECT_THROW(EstimateCameraMatrixDlt(points3D, points2D), InputError);  // sizes differ
  // All points in the plane z = 0.
  std::vector<Eigen::Vector3d> plane;
  std::vector<Eigen::Vector2d> images;
  for (int i = 0; i < 20; ++i) {
    plane.emplace_back(0.1 * (i % 5), 0.1 * (i / 5), 0.0);
    images.push_back((P * plane.back().homogeneous()).hnormalized());
  }
  EXPECT_THROW(EstimateCameraMatrixDlt(plane, images), InputError);
  Matrix34d singular = P;
  singular.col(2) = singular.col(0) + singular.col(1);
  EXPECT_THROW(DecomposeCameraMatrix(singular), InputError);
}

std::vector<Eigen::Vector3d> ReadVectors3(const std::string& path) {
  std::ifstream file(path);
  std::vector<Eigen::Vector3d> points;
  for (double x, y, z; file >> x >> y >> z;) points.emplace_back(x, y, z);
  return points;
}

std::vector<Eigen::Vector2d> ReadVectors2(const std::string& path) {
  std::ifstream file(path);
  std::vector<Eigen::Vector2d> points;
  for (double u, v; file >> u >> v;) points.emplace_back(u, v);
  return points;
}

TEST(CameraMatrix, ReproducesThePublishedLabSceneDlt) {
  const auto dir = SharedDataset("calibration_dlt_lab_scene");
  if (!dir) GTEST_SKIP() << "../shared/data/calibration_dlt_lab_scene is absent";
  const auto points3D = ReadVectors3(*dir + "/pts3d-norm.txt");
  const auto points2D = ReadVectors2(*dir + "/pts2d-norm-pic_a.txt");
  ASSERT_EQ(points3D.size(), 20u);
  ASSERT_EQ(points2D.size(), 20u);
  const Matrix34d P = EstimateCameraMatrixDlt(points3D, points2D);
  // The course's answer, to its 4 decimals (README of the data set).
  Matrix34d published;
  published << -0.4583, 0.2947, 0.0139, -0.0040, 0.0509, 0.0546, 0.5410, 0.0524, -0.1090, -0.1784,
      0.0443, -0.5968;
  ExpectProportional(published, P, 1e-3);
  const Eigen::Vector3d centre = DecomposeCameraMatrix(P).C;
  EXPECT_LT((centre - Eigen::Vector3d(-1.5125, -2.3515, 0.2826)).cwiseAbs().maxCoeff(), 1e-3)
      << centre.transpose();
  const Eigen::Vector2d last = (P * points3D.back().homogeneous()).hnormalized();
  EXPECT_LT((last - Eigen::Vector2d(0.1419, -0.4518)).cwiseAbs().maxCoeff(), 1e-3)
      << last.transpose();
}

TEST(CameraMatrix, TwoPlanesExerciseDltAndGoldStandard) {
  const auto dir = SharedDataset("calibration_two_planes_eth");
  if (!dir) GTEST_SKIP() << "../shared/data/calibration_two_planes_eth is absent";
  const CalibrationPoints points = ReadCalibrationPoints(*dir + "/points_140.txt");
  ASSERT_EQ(points.points3D.size(), 140u);
  const Matrix34d P = EstimateCameraMatrixDlt(points.points3D, points.points2D);
  const ErrorSummary dlt = SummarizeErrors(ReprojectionErrors(P, points.points3D, points.points2D));
  // The data set's own figures (its README): mean 2.707 px, RMS 3.146 px.
  EXPECT_NEAR(dlt.mean, 2.707, 0.0005);
  EXPECT_NEAR(dlt.rms, 3.146, 0.0005);
  const CameraMatrixDecomposition decomposition = DecomposeCameraMatrix(P);
  EXPECT_GT(decomposition.K.diagonal().minCoeff(), 0);
  EXPECT_NEAR(decomposition.R.determinant(), 1.0, 1e-12);
  // The Gold Standard over the DLT's 11 degrees of freedom (K with skew): at most the DLT's RMS.
  GoldStandardOptions options;
  options.estimate_skew = true;
  const GoldStandardResult gold = CalibrateGoldStandard(points.points3D, points.points2D, options);
  EXPECT_TRUE(gold.converged);
  EXPECT_LE(gold.error_summary.rms, dlt.rms);
  EXPECT_GT(gold.camera.K.diagonal().minCoeff(), 0);
  EXPECT_NEAR(gold.camera.R.determinant(), 1.0, 1e-12);
  // Without skew (what a COLMAP camera can hold) the clicks fit a little worse: 3.26 px here.
  options.estimate_skew = false;
  const GoldStandardResult no_skew =
      CalibrateGoldStandard(points.points3D, points.points2D, options);
  EXPECT_GT(no_skew.error_summary.rms, gold.error_summary.rms);
  EXPECT_LT(no_skew.error_summary.rms, 1.05 * dlt.rms);
  std::cout << "DLT: mean " << dlt.mean << " px, RMS " << dlt.rms << " px; K\n"
            << decomposition.K << "\nGold Standard: mean " << gold.error_summary.mean << " px, RMS "
            << gold.error_summary.rms << " px; K\n"
            << gold.camera.K << "\nwithout skew: mean " << no_skew.error_summary.mean << " px, RMS "
            << no_skew.error_summary.rms << " px\n";
}

}  // namespace
}  // namespace varcal
