// MatchTwoView on real and rendered image pairs:
//   - the rectified opencv-doc aloe pair, whose true relative pose is known up to the focal length
//     (R = I, t = (-1, 0, 0): camera 2 is the right image);
//   - a rendered scene of two textured planes at different depths (a single plane would make the
//     pose two-fold ambiguous), with the true pose and the true correspondence of every corner;
//   - the gain of guided matching on the aloe pair and on EuRoC V1_01 stereo pairs.
// The real-image tests skip when the images are absent.

#include "varcal/pipeline/two_view_matching.h"

#include "varcal/features/image.h"
#include "varcal/geometry/rigid3.h"
#include "varcal/matching/matching_evaluation.h"
#include "varcal/testing/pose_error.h"
#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace varcal {
namespace {

namespace me = matching_evaluation;

constexpr double kRadToDeg = 180.0 / M_PI;

Camera MakePinholeCamera(double focal_length_px, int width, int height) {
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = width;
  camera.height = height;
  // COLMAP's convention: the image centre is (w / 2, h / 2).
  camera.params = {focal_length_px, focal_length_px, 0.5 * width, 0.5 * height};
  return camera;
}

double ElapsedSeconds(const std::chrono::steady_clock::time_point& start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

int CountCorrect(const TwoViewMatchingResult& result,
                 const ImageFeatures& features1,
                 const ImageFeatures& features2,
                 const me::CorrectnessJudge& judge,
                 bool inliers_only) {
  int num_correct = 0;
  for (size_t k = 0; k < result.matches.size(); ++k) {
    if (inliers_only && !result.pose.inlier_mask[k]) continue;
    const FeatureMatch& match = result.matches[k];
    num_correct += judge(features1.corners[match.point2D_idx1].xy_px,
                         features2.corners[match.point2D_idx2].xy_px);
  }
  return num_correct;
}

// ------------------------------------------------------------------------------------------------
// The aloe pair.
// ------------------------------------------------------------------------------------------------

struct AloePair {
  Camera camera1, camera2;
  ImageFeatures features1, features2;
};

// The aloe pair with PINHOLE cameras of f = 1.2 * width (the true focal length is not given; for a
// rectified pair the true pose is R = I, t along x for any f, because corresponding points share
// their row) and the principal point at the image centre.
std::optional<AloePair> LoadAloePair(const TwoViewMatchingOptions& options) {
  const auto dir = OpenCVSampleDataDir();
  if (!dir) return std::nullopt;
  AloePair pair;
  pair.features1 = ExtractImageFeatures(ReadGrayImage(*dir + "/aloeL.jpg"), options.harris);
  pair.features2 = ExtractImageFeatures(ReadGrayImage(*dir + "/aloeR.jpg"), options.harris);
  const GrayImage& image = pair.features1.image;
  pair.camera1 = MakePinholeCamera(1.2 * image.width, image.width, image.height);
  pair.camera2 = pair.camera1;
  pair.camera2.camera_id = 2;
  return pair;
}

// The search window of a rectified pair with camera 2 on the right: x2 - x1 in [-300, 0] (the
// aloe disparities reach about 270 px), |y2 - y1| <= 3 px.
TwoViewMatchingOptions AloeOptions() {
  TwoViewMatchingOptions options;
  options.harris.num_threads = 2;
  options.matching.max_disparity_x_px = 150;
  options.matching.disparity_offset_x_px = -150;
  options.matching.max_disparity_y_px = 3;
  return options;
}

TEST(MatchTwoView, AloeRectifiedPairGivesIdentityRotationAndBaselineAlongX) {
  const TwoViewMatchingOptions options = AloeOptions();
  const auto pair = LoadAloePair(options);
  if (!pair) GTEST_SKIP() << "opencv-doc sample data is absent";

  const auto start = std::chrono::steady_clock::now();
  const TwoViewMatchingResult result =
      MatchTwoView(pair->camera1, pair->features1, pair->camera2, pair->features2, options);
  const double seconds = ElapsedSeconds(start);
  ASSERT_EQ(result.pose.status, RelativePoseStatus::kSuccess) << result.pose.message;

  // Camera 2 is the right image: its centre is at +x in camera 1, so t = -R c2 = (-1, 0, 0).
  const Rigid3d truth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1, 0, 0));
  const double rotation_error_deg =
      kRadToDeg * RotationAngleBetween(result.pose.cam2_from_cam1.rotation, truth.rotation);
  const double translation_error_deg =
      kRadToDeg * AngleBetween(result.pose.cam2_from_cam1.translation, truth.translation);
  ASSERT_GE(result.rounds.size(), 1u);
  const int initial_inliers = result.rounds.front().num_inliers;
  std::cout << "aloe: " << pair->features1.corners.size() << "/" << pair->features2.corners.size()
            << " corners, " << result.num_initial_matches << " initial matches (" << initial_inliers
            << " inliers), final " << result.matches.size() << " matches ("
            << result.pose.num_inliers << " inliers) after " << result.num_rounds
            << " rounds; rotation error " << rotation_error_deg << " deg, translation error "
            << translation_error_deg << " deg, epipolar RMS " << result.pose.epipolar_rms_px
            << " px, " << seconds << " s\n";
  RecordProperty("initial_matches", result.num_initial_matches);
  RecordProperty("initial_inliers", initial_inliers);
  RecordProperty("matches", static_cast<int>(result.matches.size()));
  RecordProperty("inliers", result.pose.num_inliers);
  RecordProperty("rotation_error_deg", std::to_string(rotation_error_deg));
  RecordProperty("translation_error_deg", std::to_string(translation_error_deg));

  EXPECT_LT(rotation_error_deg, /*max_rotation_error_deg=*/0.3);
  EXPECT_LT(translation_error_deg, /*max_translation_error_deg=*/3.0);
  EXPECT_GE(result.pose.num_inliers, 300);
  EXPECT_EQ(result.pose.inlier_mask.size(), result.matches.size());
  // The inliers are right matches: on the same row within 1.5 px.
  const int num_correct = CountCorrect(result,
                                       pair->features1,
                                       pair->features2,
                                       me::RowJudge(/*max_dy_px=*/1.5),
                                       /*inliers_only=*/true);
  EXPECT_GE(num_correct, 0.99 * result.pose.num_inliers);
}

// Guided matching in the epipolar band of the first estimate finds more correspondences than the
// first round's window; shown with a 2-D window (|y2 - y1| <= 40 px), as for a pair not known to be
// rectified, where the first round loses matches to the ambiguity of repeated texture.
TEST(MatchTwoView, GuidedMatchingIncreasesInliersOnAloe) {
  TwoViewMatchingOptions options = AloeOptions();
  options.matching.max_disparity_y_px = 40;
  const auto pair = LoadAloePair(options);
  if (!pair) GTEST_SKIP() << "opencv-doc sample data is absent";

  TwoViewMatchingOptions unguided_options = options;
  unguided_options.num_guided_rounds = 0;
  const TwoViewMatchingResult unguided = MatchTwoView(
      pair->camera1, pair->features1, pair->camera2, pair->features2, unguided_options);
  const TwoViewMatchingResult guided =
      MatchTwoView(pair->camera1, pair->features1, pair->camera2, pair->features2, options);
  ASSERT_EQ(unguided.pose.status, RelativePoseStatus::kSuccess) << unguided.pose.message;
  ASSERT_EQ(guided.pose.status, RelativePoseStatus::kSuccess) << guided.pose.message;
  EXPECT_EQ(unguided.num_rounds, 1);
  EXPECT_EQ(guided.num_rounds, 2);
  // The first round of both is the same computation.
  EXPECT_EQ(guided.num_initial_matches, unguided.num_initial_matches);
  EXPECT_EQ(guided.rounds.front().num_inliers, unguided.pose.num_inliers);

  const auto judge = me::RowJudge(/*max_dy_px=*/1.5);
  const int unguided_correct =
      CountCorrect(unguided, pair->features1, pair->features2, judge, /*inliers_only=*/true);
  const int guided_correct =
      CountCorrect(guided, pair->features1, pair->features2, judge, /*inliers_only=*/true);
  std::cout << "aloe, 2-D window: unguided " << unguided.matches.size() << " matches, "
            << unguided.pose.num_inliers << " inliers (" << unguided_correct
            << " on their row); guided " << guided.matches.size() << " matches, "
            << guided.pose.num_inliers << " inliers (" << guided_correct << " on their row)\n";
  RecordProperty("unguided_inliers", unguided.pose.num_inliers);
  RecordProperty("guided_inliers", guided.pose.num_inliers);
  EXPECT_GT(guided.pose.num_inliers, /*min_gain=*/1.1 * unguided.pose.num_inliers);
  EXPECT_GT(guided_correct, unguided_correct);
  EXPECT_GE(guided_correct, 0.99 * guided.pose.num_inliers);
}

// EuRoC V1_01 stereo: OPENCV cameras from the dataset's intrinsics (cx, cy + 0.5), the reference
// extrinsic as the truth; guided matching must add inliers and keep the pose close to the
// reference.
TEST(MatchTwoView, GuidedMatchingIncreasesInliersOnEuRoC) {
  const auto shared = SharedDataDir();
  if (!shared) GTEST_SKIP() << "../shared/data is absent";
  const auto paths = me::EuRoCStereoPairs(*shared);
  if (paths.empty()) GTEST_SKIP() << "euroc_v1_01_stereo is absent";
  const me::StereoRig rig = me::EuRoCStereoRig();

  TwoViewMatchingOptions options;
  options.harris.num_threads = 2;
  // EuRoC's stereo window (as in matching/real_pairs_test.cc): x2 - x1 in [-125, 15],
  // y2 - y1 in [-15, 25].
  options.matching.max_disparity_x_px = 70;
  options.matching.disparity_offset_x_px = -55;
  options.matching.max_disparity_y_px = 20;
  options.matching.disparity_offset_y_px = 5;
  TwoViewMatchingOptions unguided_options = options;
  unguided_options.num_guided_rounds = 0;

  for (const size_t k : {size_t{0}, paths.size() / 2, paths.size() - 1}) {
    const ImageFeatures features1 =
        ExtractImageFeatures(ReadGrayImage(paths[k].first), options.harris);
    const ImageFeatures features2 =
        ExtractImageFeatures(ReadGrayImage(paths[k].second), options.harris);
    const auto start = std::chrono::steady_clock::now();
    const TwoViewMatchingResult guided =
        MatchTwoView(rig.camera1, features1, rig.camera2, features2, options);
    const double seconds = ElapsedSeconds(start);
    const TwoViewMatchingResult unguided =
        MatchTwoView(rig.camera1, features1, rig.camera2, features2, unguided_options);
    const std::string name = "pair" + std::to_string(k);
    ASSERT_EQ(unguided.pose.status, RelativePoseStatus::kSuccess) << name;
    ASSERT_EQ(guided.pose.status, RelativePoseStatus::kSuccess) << name;
    const double rotation_error_deg =
        kRadToDeg *
        RotationAngleBetween(guided.pose.cam2_from_cam1.rotation, rig.cam2_from_cam1.rotation);
    const double translation_error_deg =
        kRadToDeg *
        AngleBetween(guided.pose.cam2_from_cam1.translation, rig.cam2_from_cam1.translation);
    const double unguided_translation_error_deg =
        kRadToDeg *
        AngleBetween(unguided.pose.cam2_from_cam1.translation, rig.cam2_from_cam1.translation);
    std::cout << "EuRoC " << name << ": unguided " << unguided.matches.size() << " matches, "
              << unguided.pose.num_inliers << " inliers (translation error "
              << unguided_translation_error_deg << " deg); guided " << guided.matches.size()
              << " matches, " << guided.pose.num_inliers << " inliers; rotation error "
              << rotation_error_deg << " deg, translation error " << translation_error_deg
              << " deg, " << seconds << " s\n";
    RecordProperty(name + "_unguided_inliers", unguided.pose.num_inliers);
    RecordProperty(name + "_guided_inliers", guided.pose.num_inliers);
    EXPECT_GT(guided.pose.num_inliers, unguided.pose.num_inliers) << name;
    // Against the Kalibr reference the single-pair estimates are off by about 0.2 deg in rotation
    // and 3.5 to 5 deg in translation direction, the same way on every pair (elevation about
    // +3 deg, correlated with a rotation about x of +0.15 deg): a systematic difference between
    // this scene's pairs and the reference, not noise (the platform hardly moves, so all pairs see
    // the same scene). Guided matching reduces it (from 5.2 to 5.8 deg unguided).
    EXPECT_LT(rotation_error_deg, /*max_rotation_error_deg=*/0.5) << name;
    EXPECT_LT(translation_error_deg, /*max_translation_error_deg=*/6.0) << name;
  }
}

// ------------------------------------------------------------------------------------------------
// A rendered scene: two textured planes.
// ------------------------------------------------------------------------------------------------

// A rectangle of the plane z = depth (in camera 1's frame) carrying a texture image:
// texture pixel (u, v) (COLMAP convention) lies at (x0 + u / pixels_per_unit, y0 + v /
// pixels_per_unit, depth).
struct TexturedPlane {
  double depth = 1.0;
  double x0 = 0.0, y0 = 0.0;
  double pixels_per_unit = 100.0;
  GrayImage texture;

  // Where the ray origin + s direction (s > 0) meets the textured rectangle, or nullopt.
  std::optional<Eigen::Vector3d> Intersect(const Eigen::Vector3d& origin,
                                           const Eigen::Vector3d& direction) const {
    if (std::abs(direction.z()) < 1e-12) return std::nullopt;
    const double s = (depth - origin.z()) / direction.z();
    if (s <= 0) return std::nullopt;
    const Eigen::Vector3d point = origin + s * direction;
    const Eigen::Vector2d uv = TextureCoordinates(point);
    if (uv.x() < 0 || uv.y() < 0 || uv.x() > texture.width || uv.y() > texture.height) {
      return std::nullopt;
    }
    return point;
  }
  Eigen::Vector2d TextureCoordinates(const Eigen::Vector3d& point) const {
    return pixels_per_unit * Eigen::Vector2d(point.x() - x0, point.y() - y0);
  }
};

// A background plane and a nearer panel in front of its left half, both with their own random
// polygon textures (seeds 2 k - 1 and 2 k for the scene's texture_index k); camera 1 at the
// origin, camera 2 moved mostly sideways (0.4 units, the planes are at 3 and 5) and turned by about
// 2.7 degrees.
struct TwoPlaneScene {
  Camera camera;  // both images
  Rigid3d cam2_from_cam1;
  TexturedPlane near_plane, far_plane;

  explicit TwoPlaneScene(int texture_index = 1) {
    camera = MakePinholeCamera(/*focal_length_px=*/500, /*width=*/640, /*height=*/480);
    const Eigen::Vector3d rotation_vector(0.01, -0.04, 0.02);
    const Eigen::Quaterniond rotation(
        Eigen::AngleAxisd(rotation_vector.norm(), rotation_vector.normalized()));
    const Eigen::Vector3d center2_in_cam1(0.4, 0.05, -0.1);
    cam2_from_cam1 = Rigid3d(rotation, -(rotation * center2_in_cam1));
    far_plane.depth = 5.0;
    far_plane.x0 = far_plane.y0 = -5.12;
    far_plane.pixels_per_unit = 100;  // about one texture pixel per image pixel at depth 5
    far_plane.texture = me::RenderPolygonTexture(1024, 1024, 2 * texture_index - 1);
    near_plane.depth = 3.0;
    near_plane.x0 = -1.9;
    near_plane.y0 = -1.2;
    near_plane.pixels_per_unit = 160;  // 1.07 image pixels per texture pixel at depth 3
    near_plane.texture = me::RenderPolygonTexture(320, 384, 2 * texture_index);
  }

  // The first surface seen along the ray (the near panel hides the far plane).
  std::optional<Eigen::Vector3d> CastRay(const Eigen::Vector3d& origin,
                                         const Eigen::Vector3d& direction,
                                         const TexturedPlane** plane = nullptr) const {
    for (const TexturedPlane* candidate : {&near_plane, &far_plane}) {
      if (const auto point = candidate->Intersect(origin, direction)) {
        if (plane) *plane = candidate;
        return point;
      }
    }
    return std::nullopt;
  }

  // Image k (1 or 2), 2 x 2 supersampled, with 1 grey level of noise.
  GrayImage Render(int k) const {
    const Rigid3d cam1_from_cam = k == 1 ? Rigid3d() : cam2_from_cam1.Inverse();
    GrayImage image(camera.width, camera.height);
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        double sum = 0;
        for (const double dy : {0.25, 0.75}) {
          for (const double dx : {0.25, 0.75}) {
            const Eigen::Vector3d ray =
                cam1_from_cam.rotation *
                camera.CamFromImg(Eigen::Vector2d(x + dx, y + dy)).homogeneous();
            const TexturedPlane* plane = nullptr;
            if (const auto point = CastRay(cam1_from_cam.translation, ray, &plane)) {
              const Eigen::Vector2d uv = plane->TextureCoordinates(*point);
              sum += SampleBilinear(plane->texture, uv.x(), uv.y());
            }
          }
        }
        image.At(x, y) = static_cast<float>(sum / 4);
      }
    }
    return me::AddNoise(image, /*noise_sigma=*/1.0, /*seed=*/10 + k);
  }

  // The true position in image 2 of the scene point seen at x1_px in image 1 (nullopt when the ray
  // misses both planes or the point is hidden from camera 2 by the near panel).
  std::optional<Eigen::Vector2d> Transfer(const Eigen::Vector2d& x1_px) const {
    const auto point = CastRay(Eigen::Vector3d::Zero(), camera.CamFromImg(x1_px).homogeneous());
    if (!point) return std::nullopt;
    const Eigen::Vector3d point_in_cam2 = cam2_from_cam1 * *point;
    const Rigid3d cam1_from_cam2 = cam2_from_cam1.Inverse();
    const auto seen = CastRay(cam1_from_cam2.translation, *point - cam1_from_cam2.translation);
    if (!seen || (*seen - *point).norm() > 1e-6) return std::nullopt;
    return camera.ImgFromCam(point_in_cam2.hnormalized());
  }
};

// The matching options of the two-plane scene: disparities x2 - x1 lie in about [-110, -20] px,
// y2 - y1 in [-40, 40] px.
TwoViewMatchingOptions TwoPlaneOptions() {
  TwoViewMatchingOptions options;
  options.harris.num_threads = 2;
  options.matching.max_disparity_x_px = 80;
  options.matching.disparity_offset_x_px = -60;
  options.matching.max_disparity_y_px = 50;
  return options;
}

// On the rendered two-plane scene the pose is recovered to a fraction of a degree, the covariance
// is consistent with the error, and the inliers are right correspondences to the corner accuracy.
TEST(MatchTwoView, TwoTexturedPlanesRecoverThePose) {
  const TwoPlaneScene scene;
  const TwoViewMatchingOptions options = TwoPlaneOptions();
  const ImageFeatures features1 = ExtractImageFeatures(scene.Render(1), options.harris);
  const ImageFeatures features2 = ExtractImageFeatures(scene.Render(2), options.harris);

  const auto start = std::chrono::steady_clock::now();
  const TwoViewMatchingResult result =
      MatchTwoView(scene.camera, features1, scene.camera, features2, options);
  const double seconds = ElapsedSeconds(start);
  ASSERT_EQ(result.pose.status, RelativePoseStatus::kSuccess) << result.pose.message;

  const Rigid3d truth(scene.cam2_from_cam1.rotation, scene.cam2_from_cam1.translation.normalized());
  const double rotation_error_deg =
      kRadToDeg * RotationAngleBetween(result.pose.cam2_from_cam1.rotation, truth.rotation);
  const double translation_error_deg =
      kRadToDeg * AngleBetween(result.pose.cam2_from_cam1.translation, truth.translation);
  const double nees =
      RelativePoseNees(result.pose.cam2_from_cam1, result.pose.covariance_a_priori, truth);
  const double nees_a_posteriori =
      RelativePoseNees(result.pose.cam2_from_cam1, result.pose.covariance, truth);

  // Right correspondences: the true transfer of corner 1 lies within 1.5 px of corner 2.
  int num_right_inliers = 0;
  int num_right_matches = 0;
  for (size_t k = 0; k < result.matches.size(); ++k) {
    const FeatureMatch& match = result.matches[k];
    const auto x2_true = scene.Transfer(features1.corners[match.point2D_idx1].xy_px);
    const bool right =
        x2_true && (*x2_true - features2.corners[match.point2D_idx2].xy_px).norm() < 1.5;
    num_right_matches += right;
    num_right_inliers += right && result.pose.inlier_mask[k];
  }
  std::cout << "two planes: " << features1.corners.size() << "/" << features2.corners.size()
            << " corners, " << result.num_initial_matches << " initial matches ("
            << result.rounds.front().num_inliers << " inliers), final " << result.matches.size()
            << " matches (" << num_right_matches << " right), " << result.pose.num_inliers
            << " inliers (" << num_right_inliers << " right); rotation error " << rotation_error_deg
            << " deg, translation error " << translation_error_deg << " deg, NEES " << nees
            << " (a priori), " << nees_a_posteriori << " (a posteriori, variance factor "
            << result.pose.variance_factor << "), epipolar RMS " << result.pose.epipolar_rms_px
            << " px, " << seconds << " s\n";
  EXPECT_LT(rotation_error_deg, /*max_rotation_error_deg=*/0.1);
  EXPECT_LT(translation_error_deg, /*max_translation_error_deg=*/1.0);
  // The a-priori covariance (sigma_px = 0.3 px) is consistent with the error: chi2_5(0.999) = 20.5.
  // The a-posteriori one is not used here: the render's corners are far more precise than 0.3 px
  // (variance factor about 0.08), but part of their error is systematic (the same texture corner
  // seen under two perspectives), which the residuals do not show; its NEES is about 34.
  EXPECT_LT(nees, /*max_nees=*/20.5);
  EXPECT_GE(result.pose.num_inliers, 200);
  EXPECT_GE(num_right_inliers, 0.98 * result.pose.num_inliers);
}

// Least-squares matching of the final inliers (step 3) on the rendered two-plane scene, over 8
// textures: the corners of a perspective pair do not sit on the same surface point, the refined
// points do; the pose from them with their own covariances.
TEST(MatchTwoView, LeastSquaresMatchingRefinesTheInliers) {
  constexpr int kNumTextures = 8;
  double sum_sq_corners = 0, sum_sq_refined = 0, sum_sq_floored = 0;
  double sum_nees_a_priori = 0, sum_nees = 0;
  for (int texture = 1; texture <= kNumTextures; ++texture) {
    const TwoPlaneScene scene(texture);
    TwoViewMatchingOptions options = TwoPlaneOptions();
    const ImageFeatures features1 = ExtractImageFeatures(scene.Render(1), options.harris);
    const ImageFeatures features2 = ExtractImageFeatures(scene.Render(2), options.harris);
    const TwoViewMatchingResult corners =
        MatchTwoView(scene.camera, features1, scene.camera, features2, options);
    options.least_squares_matching = true;
    // The render's noise is the fit's own: no floor.
    options.least_squares_floor_px = 0;
    const TwoViewMatchingResult refined =
        MatchTwoView(scene.camera, features1, scene.camera, features2, options);
    // The default floor (0.2 px, for real images) weights the points more alike and claims less.
    options.least_squares_floor_px = TwoViewMatchingOptions().least_squares_floor_px;
    const TwoViewMatchingResult floored =
        MatchTwoView(scene.camera, features1, scene.camera, features2, options);
    ASSERT_EQ(corners.pose.status, RelativePoseStatus::kSuccess) << texture;
    ASSERT_EQ(refined.pose.status, RelativePoseStatus::kSuccess) << refined.pose.message;
    ASSERT_EQ(floored.pose.status, RelativePoseStatus::kSuccess) << floored.pose.message;
    EXPECT_FALSE(corners.least_squares_pose);
    EXPECT_TRUE(refined.least_squares_pose);
    EXPECT_EQ(refined.matches, corners.matches);
    EXPECT_GE(refined.num_least_squares_refined, 0.8 * corners.pose.num_inliers) << texture;
    EXPECT_GE(refined.pose.num_inliers, 0.7 * corners.pose.num_inliers) << texture;
    EXPECT_GT(floored.pose.covariance_a_priori.trace(),
              4 * refined.pose.covariance_a_priori.trace())
        << texture;
    const Rigid3d truth(scene.cam2_from_cam1.rotation,
                        scene.cam2_from_cam1.translation.normalized());
    const auto rotation_error_deg = [&](const TwoViewMatchingResult& result) {
      return kRadToDeg * RotationAngleBetween(result.pose.cam2_from_cam1.rotation, truth.rotation);
    };
    const double nees_a_priori =
        RelativePoseNees(refined.pose.cam2_from_cam1, refined.pose.covariance_a_priori, truth);
    // The covariance as reported (the default scaling, a_posteriori).
    const double nees =
        RelativePoseNees(refined.pose.cam2_from_cam1, refined.pose.covariance, truth);
    std::cout << "least-squares matching, texture " << texture << ": "
              << refined.num_least_squares_refined << " of " << corners.pose.num_inliers
              << " inliers refined, " << refined.pose.num_inliers << " inliers; rotation error "
              << rotation_error_deg(refined) << " deg (floored " << rotation_error_deg(floored)
              << ", corners " << rotation_error_deg(corners) << "); NEES " << nees << " (a priori "
              << nees_a_priori << ", variance factor " << refined.pose.variance_factor << ")\n";
    sum_sq_corners += std::pow(rotation_error_deg(corners), 2);
    sum_sq_refined += std::pow(rotation_error_deg(refined), 2);
    sum_sq_floored += std::pow(rotation_error_deg(floored), 2);
    sum_nees_a_priori += nees_a_priori;
    sum_nees += nees;
  }
  const double rms_corners = std::sqrt(sum_sq_corners / kNumTextures);
  const double rms_refined = std::sqrt(sum_sq_refined / kNumTextures);
  const double rms_floored = std::sqrt(sum_sq_floored / kNumTextures);
  const double mean_nees = sum_nees / kNumTextures;
  std::cout << "least-squares matching over " << kNumTextures << " textures: rotation RMS "
            << rms_refined << " deg (floored " << rms_floored << ", corners " << rms_corners
            << "); mean NEES " << mean_nees << " (a priori " << sum_nees_a_priori / kNumTextures
            << ")\n";
  // Measured: RMS 0.0028 deg against the corners' 0.024 deg (floored 0.011).
  EXPECT_LT(rms_refined, 0.3 * rms_corners);
  EXPECT_LT(rms_floored, 0.6 * rms_corners);
  // The reported covariance is consistent: the mean of 8 NEES (chi-square, 5 dof each) lies in
  // chi2_40's 99.9 % interval / 8 = [2.11, 9.51]; measured 5.3. The fit's a priori covariance
  // alone is too small on these renders (mean NEES 13.8; its variance factor is 2.3-3.3 on every
  // texture), so the residuals' scaling is what makes it right here.
  EXPECT_GT(mean_nees, 2.11);
  EXPECT_LT(mean_nees, 9.51);
}

// The two-plane scene with camera 2 rolled about its optical axis by 90 or 180 degrees (the image
// turned in its plane, as the upside-down views of the Middlebury temple ring). Upright matching
// finds no pose; trying the turns of image_rotations_deg finds the roll and recovers the pose as
// well as on the upright pair. On the upright pair the turns change nothing.
TEST(MatchTwoView, RolledCameraIsMatchedWithImageRotations) {
  TwoPlaneScene scene;
  TwoViewMatchingOptions options;
  options.harris.num_threads = 2;
  // The window of the upright pair (TwoTexturedPlanesRecoverThePose); it turns with image 2.
  options.matching.max_disparity_x_px = 80;
  options.matching.disparity_offset_x_px = -60;
  options.matching.max_disparity_y_px = 50;
  // The quarter turns alone (the prediction of a window would find the roll too).
  options.frame_prediction = FramePrediction::kNever;
  TwoViewMatchingOptions turned_options = options;
  turned_options.image_rotations_deg = {0, 90, 180, 270};
  const ImageFeatures features1 = ExtractImageFeatures(scene.Render(1), options.harris);

  const ImageFeatures upright2 = ExtractImageFeatures(scene.Render(2), options.harris);
  const TwoViewMatchingResult upright =
      MatchTwoView(scene.camera, features1, scene.camera, upright2, options);
  ASSERT_EQ(upright.pose.status, RelativePoseStatus::kSuccess) << upright.pose.message;
  const TwoViewMatchingResult upright_turned =
      MatchTwoView(scene.camera, features1, scene.camera, upright2, turned_options);
  EXPECT_EQ(upright_turned.image2_rotation_deg, 0);
  EXPECT_EQ(upright_turned.matches, upright.matches);
  EXPECT_EQ(upright_turned.pose.num_inliers, upright.pose.num_inliers);

  const Rigid3d upright_cam2_from_cam1 = scene.cam2_from_cam1;
  for (const int roll_deg : {90, 180}) {
    // Rolled by +roll about z: the image turns by +roll (image2_rotation_deg's sense).
    const Eigen::Quaterniond roll(
        Eigen::AngleAxisd(roll_deg * M_PI / 180, Eigen::Vector3d::UnitZ()));
    scene.cam2_from_cam1 = Rigid3d(roll, Eigen::Vector3d::Zero()) * upright_cam2_from_cam1;
    const ImageFeatures features2 = ExtractImageFeatures(scene.Render(2), options.harris);
    const std::string name = "roll " + std::to_string(roll_deg) + " deg";

    const TwoViewMatchingResult plain =
        MatchTwoView(scene.camera, features1, scene.camera, features2, options);
    const TwoViewMatchingResult result =
        MatchTwoView(scene.camera, features1, scene.camera, features2, turned_options);
    int num_right_plain = 0;
    for (const FeatureMatch& match : plain.matches) {
      const auto x2_true = scene.Transfer(features1.corners[match.point2D_idx1].xy_px);
      num_right_plain +=
          x2_true && (*x2_true - features2.corners[match.point2D_idx2].xy_px).norm() < 1.5;
    }
    int num_right_inliers = 0;
    for (size_t k = 0; k < result.matches.size(); ++k) {
      const FeatureMatch& match = result.matches[k];
      const auto x2_true = scene.Transfer(features1.corners[match.point2D_idx1].xy_px);
      num_right_inliers += result.pose.inlier_mask[k] && x2_true &&
                           (*x2_true - features2.corners[match.point2D_idx2].xy_px).norm() < 1.5;
    }
    const double rotation_error_deg =
        kRadToDeg *
        RotationAngleBetween(result.pose.cam2_from_cam1.rotation, scene.cam2_from_cam1.rotation);
    const double translation_error_deg =
        kRadToDeg * AngleBetween(result.pose.cam2_from_cam1.translation,
                                 scene.cam2_from_cam1.translation.normalized());
    std::cout << name << ": upright matching " << plain.matches.size() << " matches ("
              << num_right_plain << " right), " << RelativePoseStatusToString(plain.pose.status)
              << "; with the turns " << result.image2_rotation_deg << " deg, "
              << result.matches.size() << " matches, " << result.pose.num_inliers << " inliers ("
              << num_right_inliers << " right; upright pair " << upright.pose.num_inliers
              << "), rotation error " << rotation_error_deg << " deg, translation error "
              << translation_error_deg << " deg\n";
    EXPECT_LE(num_right_plain, upright.pose.num_inliers / 20) << name;
    EXPECT_NE(plain.pose.status, RelativePoseStatus::kSuccess) << name;
    ASSERT_EQ(result.pose.status, RelativePoseStatus::kSuccess) << name << result.pose.message;
    EXPECT_EQ(result.image2_rotation_deg, roll_deg) << name;
    // The guided round matches with the turn too: it adds matches and is kept.
    ASSERT_GE(result.rounds.size(), 2u) << name;
    EXPECT_TRUE(result.rounds[1].accepted) << name;
    EXPECT_GT(static_cast<int>(result.matches.size()), result.num_initial_matches) << name;
    // As the upright pair (TwoTexturedPlanesRecoverThePose): 0.1 deg, 1 deg, 98 % right; a 90 deg
    // roll of the 640 x 480 image loses the part of the view outside the turned frame.
    EXPECT_LT(rotation_error_deg, /*max_rotation_error_deg=*/0.1) << name;
    EXPECT_LT(translation_error_deg, /*max_translation_error_deg=*/1.0) << name;
    EXPECT_GE(result.pose.num_inliers, (roll_deg == 180 ? 0.9 : 0.8) * upright.pose.num_inliers)
        << name;
    EXPECT_GE(num_right_inliers, 0.98 * result.pose.num_inliers) << name;
  }
}

// A single textured plane: the matches are right (to the homography) but the relative pose is
// two-fold ambiguous, and MatchTwoView says so instead of returning a pose.
// A real photograph (opencv-doc's aero1.jpg, an aerial view) turned by every angle in steps of 15
// degrees and scaled by 0.67 to 1.5 about its centre, with noise of 1 grey level: the truth is the
// warp itself, x2 = H x1. The default options (a window predicted where the plain match fails or
// is weak) must verify every pair (a view of a plane, or a turn about the axis: PLANAR or
// PANORAMIC with inliers) with at least 98 % of the output inliers right: |H x1 - x2| < 1.5 px in
// the pixels of the coarser image (1.5 max(1, s) px in image 2's), since a corner of either image
// is only as precise as its pixels.
TEST(MatchTwoView, TurnedAndScaledPhotographIsMatchedAtEveryAngleAndScale) {
  const auto opencv = OpenCVSampleDataDir();
  if (!opencv) GTEST_SKIP() << "opencv-doc sample images are not installed";
  TwoViewMatchingOptions options;
  options.harris = me::EvaluationHarrisOptions(/*max_corners=*/2000);
  const ImageFeatures features1 =
      ExtractImageFeatures(ReadGrayImage(*opencv + "/aero1.jpg"), options.harris);
  const GrayImage& image = features1.image;
  const Camera camera = MakePinholeCamera(1.2 * image.width, image.width, image.height);
  const Eigen::Vector2d centre(0.5 * image.width, 0.5 * image.height);
  int min_inliers = std::numeric_limits<int>::max();
  double min_precision = 1.0;
  int num_framed = 0;
  for (const double scale : {0.67, 0.8, 1.0, 1.25, 1.5}) {
    for (int rotation_deg = 0; rotation_deg < 360; rotation_deg += 15) {
      Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
      h.topLeftCorner<2, 2>() = WindowMatrix(rotation_deg, scale);
      h.topRightCorner<2, 1>() = centre - h.topLeftCorner<2, 2>() * centre;
      const ImageFeatures features2 = ExtractImageFeatures(
          me::WarpImage(image, h, 1.0, 0.0, /*noise_sigma=*/1.0, /*seed=*/rotation_deg),
          options.harris);
      const TwoViewMatchingResult result =
          MatchTwoView(camera, features1, camera, features2, options);
      const std::string name =
          "turn " + std::to_string(rotation_deg) + " deg, scale " + std::to_string(scale);
      ASSERT_TRUE(IsVerified(result, options.relative_pose.min_num_inliers))
          << name << ": " << RelativePoseStatusToString(result.pose.status) << " "
          << result.pose.message;
      const int num_inliers = static_cast<int>(
          std::count(result.pose.inlier_mask.begin(), result.pose.inlier_mask.end(), 1));
      const int num_right = CountCorrect(result,
                                         features1,
                                         features2,
                                         me::HomographyJudge(h, 1.5 * std::max(1.0, scale)),
                                         /*inliers_only=*/true);
      const double precision = static_cast<double>(num_right) / num_inliers;
      std::cout << name << ": " << RelativePoseStatusToString(result.pose.status) << ", "
                << num_inliers << " inliers, " << 100 * precision << " % right"
                << (result.predicted_frame ? ", on a predicted window" : "") << "\n";
      EXPECT_GE(num_inliers, 50) << name;
      EXPECT_GE(precision, 0.98) << name;
      min_inliers = std::min(min_inliers, num_inliers);
      min_precision = std::min(min_precision, precision);
      num_framed += result.predicted_frame.has_value();
    }
  }
  std::cout << "fewest inliers " << min_inliers << ", lowest precision " << 100 * min_precision
            << " %, " << num_framed << " of 120 pairs on a predicted window\n";
}

// The plain match's verified pairs are matched exactly as without the prediction.
TEST(MatchTwoView, FramePredictionLeavesVerifiedPairsAlone) {
  const TwoPlaneScene scene;
  const TwoViewMatchingOptions options = TwoPlaneOptions();
  const ImageFeatures features1 = ExtractImageFeatures(scene.Render(1), options.harris);
  const ImageFeatures features2 = ExtractImageFeatures(scene.Render(2), options.harris);
  TwoViewMatchingOptions never = options;
  never.frame_prediction = FramePrediction::kNever;
  const TwoViewMatchingResult with =
      MatchTwoView(scene.camera, features1, scene.camera, features2, options);
  const TwoViewMatchingResult without =
      MatchTwoView(scene.camera, features1, scene.camera, features2, never);
  ASSERT_EQ(without.pose.status, RelativePoseStatus::kSuccess);
  EXPECT_FALSE(with.predicted_frame);
  EXPECT_EQ(with.matches, without.matches);
  EXPECT_EQ(with.pose.inlier_mask, without.pose.inlier_mask);
  EXPECT_EQ(with.pose.cam2_from_cam1.rotation.coeffs(),
            without.pose.cam2_from_cam1.rotation.coeffs());
}

TEST(MatchTwoView, SinglePlaneIsReportedAsDegenerate) {
  TwoPlaneScene scene;
  scene.near_plane.texture = GrayImage();  // no near panel: the far plane alone
  scene.near_plane.depth = -1.0;
  TwoViewMatchingOptions options;
  options.harris.num_threads = 2;
  options.matching.max_disparity_x_px = 80;
  options.matching.disparity_offset_x_px = -60;
  options.matching.max_disparity_y_px = 50;
  const ImageFeatures features1 = ExtractImageFeatures(scene.Render(1), options.harris);
  const ImageFeatures features2 = ExtractImageFeatures(scene.Render(2), options.harris);
  const TwoViewMatchingResult result =
      MatchTwoView(scene.camera, features1, scene.camera, features2, options);
  std::cout << "single plane: " << result.num_initial_matches << " matches, status "
            << RelativePoseStatusToString(result.pose.status) << ": " << result.pose.message
            << "\n";
  EXPECT_EQ(result.pose.status, RelativePoseStatus::kDegeneratePlanar);
  // No guided round without a pose.
  EXPECT_EQ(result.num_rounds, 1);
  int num_right = 0;
  for (const FeatureMatch& match : result.matches) {
    const auto x2_true = scene.Transfer(features1.corners[match.point2D_idx1].xy_px);
    num_right += x2_true && (*x2_true - features2.corners[match.point2D_idx2].xy_px).norm() < 1.5;
  }
  EXPECT_GE(result.num_initial_matches, 200);
  EXPECT_GE(num_right, 0.98 * result.num_initial_matches);
}

// Regression (opencv-doc chessboard rig, its own stereo calibration as the truth): on left02's 47
// unguided matches the refinement keeps 27 inliers with a variance factor of 0.13 and a pose 20
// deg off in azimuth; the a-posteriori covariance then narrowed the guided band onto that pose,
// and the pair came out "ok" 29 deg off with a standard deviation of 0.08 deg. The band is now
// never narrower than the a-priori covariance. Every pair must come out right or fail.
TEST(MatchTwoView, ChessboardRigPairsComeOutRightOrFail) {
  const auto opencv = OpenCVSampleDataDir();
  if (!opencv) GTEST_SKIP() << "opencv-doc sample images are not installed";
  const auto board = me::CalibrateOpenCVChessboardRig(*opencv);
  ASSERT_TRUE(board);
  TwoViewMatchingOptions options;
  options.harris.num_threads = 2;
  options.relative_pose.trivedi.sigma_px = 0.5;
  int num_ok = 0;
  for (const size_t k : {size_t{0}, size_t{1}, size_t{2}, size_t{6}}) {
    const auto& [left, right] = board->pairs[k];
    const ImageFeatures features1 = ExtractImageFeatures(ReadGrayImage(left), options.harris);
    const ImageFeatures features2 = ExtractImageFeatures(ReadGrayImage(right), options.harris);
    const TwoViewMatchingResult result =
        MatchTwoView(board->rig.camera1, features1, board->rig.camera2, features2, options);
    if (result.pose.status != RelativePoseStatus::kSuccess) {
      std::cout << left << ": " << RelativePoseStatusToString(result.pose.status) << "\n";
      continue;
    }
    ++num_ok;
    const double rotation_error_deg =
        kRadToDeg * RotationAngleBetween(result.pose.cam2_from_cam1.rotation,
                                         board->rig.cam2_from_cam1.rotation);
    const double translation_error_deg =
        kRadToDeg * std::acos(std::clamp(result.pose.cam2_from_cam1.translation.dot(
                                             board->rig.cam2_from_cam1.translation.normalized()),
                                         -1.0,
                                         1.0));
    std::cout << left << ": " << result.pose.num_inliers << " inliers, rotation error "
              << rotation_error_deg << " deg, translation error " << translation_error_deg
              << " deg\n";
    // Measured: rotation 0.2 to 0.4 deg, translation under 1.2 deg (left02 before: 2.9 and 29).
    EXPECT_LT(rotation_error_deg, 0.8) << left;
    EXPECT_LT(translation_error_deg, 3.0) << left;
  }
  // left01, left02 and left07 come out right (left03 fails: too few inliers).
  EXPECT_GE(num_ok, 3);
}

TEST(MatchTwoView, TooFewCornersFailsWithStatus) {
  TwoViewMatchingOptions options;
  const ImageFeatures features1 = ExtractImageFeatures(GrayImage(64, 48, 100.0f), options.harris);
  const ImageFeatures features2 = ExtractImageFeatures(GrayImage(64, 48, 100.0f), options.harris);
  const Camera camera = MakePinholeCamera(60, 64, 48);
  const TwoViewMatchingResult result = MatchTwoView(camera, features1, camera, features2, options);
  EXPECT_TRUE(result.matches.empty());
  EXPECT_EQ(result.pose.status, RelativePoseStatus::kTooFewMatches);
  EXPECT_EQ(result.num_rounds, 1);
  EXPECT_FALSE(result.pose.message.empty());
}

TEST(TwoViewMatchingOptions, Check) {
  TwoViewMatchingOptions options;
  EXPECT_TRUE(options.Check());
  options.num_guided_rounds = -1;
  EXPECT_FALSE(options.Check());
  options = TwoViewMatchingOptions();
  options.band_probability = 1.0;
  EXPECT_FALSE(options.Check());
  for (const std::vector<int>& rotations :
       {std::vector<int>{}, std::vector<int>{0, 45}, std::vector<int>{0, 180, 0}}) {
    options = TwoViewMatchingOptions();
    options.image_rotations_deg = rotations;
    EXPECT_FALSE(options.Check());
  }
  options = TwoViewMatchingOptions();
  options.image_rotations_deg = {180, 0};
  EXPECT_TRUE(options.Check());
  // Temporal loops are for an upright rig.
  options.temporal = true;
  EXPECT_FALSE(options.Check());
  options = TwoViewMatchingOptions();
  options.matching.patch_radius = -1;
  EXPECT_FALSE(options.Check());
  const ImageFeatures empty;
  EXPECT_THROW(MatchTwoView(Camera(), empty, Camera(), empty, options), std::invalid_argument);
}

}  // namespace
}  // namespace varcal
