#include "varcal/footprint/georeference.h"

#include "varcal/footprint/synthetic_survey.h"
#include "varcal/testing/test_utils.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

namespace varcal {
namespace {

const std::vector<Eigen::Vector3d> kGcps = SyntheticSurveyControlPoints();

TEST(Georeference, ExactWithoutNoise) {
  const SyntheticSurvey survey = MakeSyntheticSurvey(kGcps, 0, 1);
  const Georeference result = GeoreferenceModel(survey.model, survey.observations);
  EXPECT_NEAR(result.scale, 1 / survey.model_from_gcp_scale, 1e-8 / survey.model_from_gcp_scale);
  EXPECT_LT(std::abs(result.ground.normal.z() - 1), 1e-12);
  ASSERT_EQ(result.points.size(), kGcps.size());
  for (const auto& point : result.points) {
    EXPECT_TRUE(point.used) << point.name;
    EXPECT_GE(point.num_observations, 2);
    EXPECT_LT(point.residual, 1e-7) << point.name;
    EXPECT_LT(point.loo_error, 1e-7) << point.name;
    EXPECT_LT(point.reprojection_rms_px, 1e-6);
  }
  // A camera's pose in the control points' frame: its centre 24 m above the plane.
  const Rigid3d cam_from_gcp = result.CamFromGcpFrame(survey.model.images.at(1).cam_from_world);
  EXPECT_NEAR(cam_from_gcp.Inverse().translation.z(), 24, 1e-7);
}

// With 0.5 px of noise (about 0.8 cm on the ground) the leave-one-out errors are of the order of
// the noise: each below 5 cm and above 0.01 mm, 2 cm on average.
TEST(Georeference, LeaveOneOutWithNoise) {
  const SyntheticSurvey survey = MakeSyntheticSurvey(kGcps, 0.5, 2);
  const Georeference result = GeoreferenceModel(survey.model, survey.observations);
  double sum_loo = 0;
  for (const auto& point : result.points) {
    ASSERT_TRUE(std::isfinite(point.loo_error)) << point.name;
    EXPECT_LT(point.loo_error, 0.05) << point.name;
    EXPECT_GT(point.loo_error, 1e-5) << point.name;
    EXPECT_LT(point.reprojection_rms_px, 2);
    sum_loo += point.loo_error;
  }
  EXPECT_LT(sum_loo / result.points.size(), 0.02);
}

// A point seen in one image takes no part but is checked (check point).
TEST(Georeference, CheckPointSeenOnce) {
  SyntheticSurvey survey = MakeSyntheticSurvey(kGcps, 0, 3);
  std::vector<GcpObservation> observations;
  bool kept_one = false;
  for (const auto& observation : survey.observations) {
    if (observation.name == "gcp4") {
      if (kept_one) continue;
      kept_one = true;
    }
    observations.push_back(observation);
  }
  const Georeference result = GeoreferenceModel(survey.model, observations);
  const ControlPointResult& check = result.points[4];
  EXPECT_EQ(check.name, "gcp4");
  EXPECT_FALSE(check.used);
  EXPECT_EQ(check.num_observations, 1);
  EXPECT_TRUE(std::isnan(check.residual));
  EXPECT_LT(check.loo_error, 1e-7);
}

// The simulated survey with gcp5's surveyed position moved by (1.2, -0.8, 0) m (1.44 m), as a
// mistyped coordinate or a wrong label would, and 0.5 px of noise.
std::vector<GcpObservation> WithOneWrongPoint(const SyntheticSurvey& survey) {
  std::vector<GcpObservation> observations = survey.observations;
  for (auto& observation : observations) {
    if (observation.name == "gcp5") observation.xyz += Eigen::Vector3d(1.2, -0.8, 0);
  }
  return observations;
}
constexpr double kWrongBy = 1.4422;  // m, |(1.2, -0.8, 0)|

// The consistency check names the wrong point, and only it, and by default leaves it in the
// transform: the other points' leave-one-out errors then carry its error (measured: up to 0.49 m).
TEST(Georeference, NamesTheWrongPointWithoutDroppingIt) {
  const SyntheticSurvey survey = MakeSyntheticSurvey(kGcps, 0.5, 7);
  const Georeference result = GeoreferenceModel(survey.model, WithOneWrongPoint(survey));
  EXPECT_DOUBLE_EQ(result.outlier_threshold, 0.5);
  EXPECT_EQ(result.consensus_size, 7);
  double max_other_loo = 0;
  for (const auto& point : result.points) {
    EXPECT_TRUE(point.used) << point.name;
    EXPECT_FALSE(point.dropped) << point.name;
    if (point.name == "gcp5") {
      EXPECT_TRUE(point.outlier);
      // The others' transform puts it where it is, 1.44 m from the wrong coordinate.
      EXPECT_NEAR(point.consensus_residual, kWrongBy, 0.05);
    } else {
      EXPECT_FALSE(point.outlier) << point.name;
      EXPECT_LT(point.consensus_residual, 0.05) << point.name;
      max_other_loo = std::max(max_other_loo, point.loo_error);
    }
  }
  EXPECT_GT(max_other_loo, 0.3);
}

// With drop_outliers the wrong point is left out of the transform and checked as a check point:
// its leave-one-out error is its displacement, and the others' are of the order of the noise again
// (below 5 cm, as in LeaveOneOutWithNoise).
TEST(Georeference, DropsTheWrongPointWhenAsked) {
  const SyntheticSurvey survey = MakeSyntheticSurvey(kGcps, 0.5, 7);
  GeoreferenceOptions options;
  options.drop_outliers = true;
  const Georeference result =
      GeoreferenceModel(survey.model, WithOneWrongPoint(survey), {}, options);
  EXPECT_EQ(result.consensus_size, 7);
  for (const auto& point : result.points) {
    ASSERT_TRUE(std::isfinite(point.loo_error)) << point.name;
    if (point.name == "gcp5") {
      EXPECT_TRUE(point.outlier);
      EXPECT_TRUE(point.dropped);
      EXPECT_FALSE(point.used);
      EXPECT_TRUE(point.triangulated);
      EXPECT_NEAR(point.residual, kWrongBy, 0.05);
      EXPECT_NEAR(point.loo_error, kWrongBy, 0.05);
    } else {
      EXPECT_TRUE(point.used) << point.name;
      EXPECT_LT(point.residual, 0.05) << point.name;
      EXPECT_LT(point.loo_error, 0.05) << point.name;
    }
  }
}

// A survey without a wrong point: nothing is named; the check off (threshold 0) runs nothing.
TEST(Georeference, ConsistentSurveyHasNoOutliers) {
  const SyntheticSurvey survey = MakeSyntheticSurvey(kGcps, 0.5, 8);
  const Georeference result = GeoreferenceModel(survey.model, survey.observations);
  EXPECT_EQ(result.consensus_size, static_cast<int>(kGcps.size()));
  for (const auto& point : result.points) {
    EXPECT_FALSE(point.outlier) << point.name;
    EXPECT_LT(point.consensus_residual, 0.05) << point.name;
  }
  GeoreferenceOptions off;
  off.outlier_threshold = 0;
  const Georeference unchecked =
      GeoreferenceModel(survey.model, WithOneWrongPoint(survey), {}, off);
  EXPECT_EQ(unchecked.consensus_size, 0);
  for (const auto& point : unchecked.points) {
    EXPECT_FALSE(point.outlier) << point.name;
    EXPECT_TRUE(std::isnan(point.consensus_residual)) << point.name;
  }
  // A threshold below what any three points agree to names nothing (no consensus).
  GeoreferenceOptions tiny;
  tiny.outlier_threshold = 1e-6;
  tiny.drop_outliers = true;
  const Georeference none = GeoreferenceModel(survey.model, survey.observations, {}, tiny);
  EXPECT_EQ(none.consensus_size, 0);
  for (const auto& point : none.points) EXPECT_TRUE(point.used) << point.name;
}

TEST(Georeference, BadInput) {
  SyntheticSurvey survey = MakeSyntheticSurvey(kGcps, 0, 4);
  std::vector<GcpObservation> observations = survey.observations;
  observations[3].image_name = "IMG_9999.jpg";
  EXPECT_THROW(GeoreferenceModel(survey.model, observations), InputError);
  // ... unless that image is excluded.
  EXPECT_NO_THROW(GeoreferenceModel(survey.model, observations, {"IMG_9999.jpg"}));

  const SyntheticSurvey two = MakeSyntheticSurvey({{-10, -6, 0}, {9, -5, 0}}, 0, 5);
  EXPECT_THROW(GeoreferenceModel(two.model, two.observations), InputError);

  const SyntheticSurvey line =
      MakeSyntheticSurvey({{-10, -6, 0}, {0, -1, 0}, {10, 4, 0}, {4, 1, 0}}, 0, 6);
  try {
    GeoreferenceModel(line.model, line.observations);
    FAIL() << "collinear points accepted";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("one line"), std::string::npos) << error.what();
  }
}

TEST(Georeference, TriangulationRefinesTheLinearSolution) {
  // Three views of a point, the pixels off by a known amount: the refined point has a smaller
  // reprojection error than the DLT's would (it is the least-squares point).
  std::vector<Rigid3d> poses;
  std::vector<Eigen::Vector2d> x;
  const Eigen::Vector3d point(0.3, -0.2, 5);
  for (int i = 0; i < 3; ++i) {
    const Rigid3d pose(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d(-0.5 * i, 0.1 * i, 0));
    poses.push_back(pose);
    x.push_back((pose * point).hnormalized() + Eigen::Vector2d(1e-3 * (i - 1), 5e-4 * i));
  }
  const auto refined = TriangulateMultiView(poses, x);
  ASSERT_TRUE(refined);
  // The gradient of the reprojection error vanishes at the refined point.
  const auto cost = [&](const Eigen::Vector3d& p) {
    double sum = 0;
    for (int i = 0; i < 3; ++i) sum += (x[i] - (poses[i] * p).hnormalized()).squaredNorm();
    return sum;
  };
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::Vector3d step = 1e-6 * Eigen::Vector3d::Unit(axis);
    EXPECT_NEAR((cost(*refined + step) - cost(*refined - step)) / 2e-6, 0, 1e-9);
  }
  EXPECT_LT((*refined - point).norm(), 0.1);
  EXPECT_FALSE(TriangulateMultiView({poses[0]}, {x[0]}).has_value());
  EXPECT_FALSE(TriangulateMultiView({poses[0], poses[0]}, {x[0], x[0]}).has_value());
}

TEST(Georeference, ReadsOpenDroneMapList) {
  const std::string dir = CreateTestDir();
  {
    std::ofstream file(dir + "/gcp_list.txt");
    file << "+proj=utm +zone=11 +ellps=WGS84 +datum=WGS84 +units=m +no_defs\n"
            "235269.88\t3811198.11\t0.0\t902.343\t573.449\tIMG_0037.jpg\tgcp02\n"
            "\n# a comment\n"
            "1 2 3 4 5 IMG_0001.jpg\n";
  }
  const GcpList list = ReadGcpList(dir + "/gcp_list.txt");
  EXPECT_EQ(list.projection, "+proj=utm +zone=11 +ellps=WGS84 +datum=WGS84 +units=m +no_defs");
  ASSERT_EQ(list.observations.size(), 2u);
  EXPECT_EQ(list.observations[0].name, "gcp02");
  EXPECT_EQ(list.observations[0].image_name, "IMG_0037.jpg");
  EXPECT_DOUBLE_EQ(list.observations[0].pixel.y(), 573.449);
  EXPECT_EQ(list.observations[1].name, "1,2,3");
  EXPECT_EQ(list.observations[1].line, 5);
  {
    std::ofstream file(dir + "/bad.txt");
    file << "WGS84 UTM 11N\n1 2 3 4 IMG.jpg\n";
  }
  EXPECT_THROW(ReadGcpList(dir + "/bad.txt"), InputError);
  EXPECT_THROW(ReadGcpList(dir + "/missing.txt"), InputError);
}

}  // namespace
}  // namespace varcal
