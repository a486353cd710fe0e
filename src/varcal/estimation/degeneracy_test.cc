#include "varcal/estimation/degeneracy.h"

#include "varcal/estimation/relative_pose.h"
#include "varcal/estimation/relative_pose_steps.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/testing/random_draws.h"
#include "varcal/testing/synthetic_two_view.h"
#include "varcal/util/chi_square.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

namespace varcal {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNoisePx = 0.5;

SyntheticTwoViewOptions SceneOptions(int num_points, double noise_px) {
  SyntheticTwoViewOptions options;
  options.num_points = num_points;
  options.noise_px = noise_px;
  return options;
}

RelativePoseOptions EstimatorOptions(double sigma_px) {
  RelativePoseOptions options;
  options.trivedi.sigma_px = sigma_px;
  options.ransac.random_seed = 42;
  return options;
}

// Matched pixels of one camera pair as the degeneracy tests take them, with S from sigma_px.
struct Matches {
  Camera camera1;
  Camera camera2;
  Rigid3d cam2_from_cam1;
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;

  std::vector<TrivediCorrespondence> Correspondences(double sigma_px) const {
    TrivediOptions options;
    options.sigma_px = sigma_px;
    std::vector<TrivediCorrespondence> correspondences;
    for (size_t i = 0; i < points1_px.size(); ++i) {
      correspondences.push_back(
          MakeTrivediCorrespondence(camera1, camera2, points1_px[i], points2_px[i], options));
    }
    return correspondences;
  }
  std::vector<int> AllIndices() const {
    std::vector<int> indices(points1_px.size());
    for (size_t i = 0; i < indices.size(); ++i) indices[i] = static_cast<int>(i);
    return indices;
  }
};

Matches FromView(const SyntheticTwoView& view) {
  return {view.camera1, view.camera2, view.cam2_from_cam1, view.points1_px, view.points2_px};
}

// A general scene: 100 points at depths 4 to 12, 0.5 px noise.
Matches GeneralPair(uint64_t seed) {
  std::mt19937_64 rng(seed);
  return FromView(SynthesizeTwoView(SceneOptions(100, kNoisePx), &rng));
}

// All points on one plane, 0.5 px noise.
Matches PlanarPair(uint64_t seed, double noise_px = kNoisePx) {
  std::mt19937_64 rng(seed);
  SyntheticTwoViewOptions options = SceneOptions(100, noise_px);
  options.planar = true;
  return FromView(SynthesizeTwoView(options, &rng));
}

// x2 = R x1: the rays of a general scene seen again from the same centre, rotated (those that stay
// well in front of camera 2), with noise_px noise on both images.
Matches PureRotationPair(uint64_t seed, double noise_px = kNoisePx) {
  std::mt19937_64 rng(seed);
  const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(100, 0.0), &rng);
  Matches matches = FromView(view);
  matches.points1_px.clear();
  matches.points2_px.clear();
  for (size_t i = 0; i < view.points1_px.size(); ++i) {
    const Eigen::Vector3d ray = view.camera1.CamFromImg(view.points1_px[i]).homogeneous();
    const Eigen::Vector3d rotated = view.cam2_from_cam1.rotation * ray;
    if (rotated.z() <= 0.2) continue;
    matches.points1_px.push_back(view.points1_px[i]);
    matches.points2_px.push_back(view.camera2.ImgFromCam(rotated.hnormalized()));
  }
  matches.points1_px = AddPixelNoise(matches.points1_px, noise_px, 1.0, &rng);
  matches.points2_px = AddPixelNoise(matches.points2_px, noise_px, 1.0, &rng);
  return matches;
}

double Quantile(double probability, int dof) { return ChiSquareQuantile(probability, dof); }

TEST(TransferChi2, IsChiSquareWithTwoDegreesOfFreedomPerPoint) {
  // Noise-free: the rotation explains every point exactly.
  const Matches exact = PureRotationPair(1, /*noise_px=*/0.0);
  const Eigen::Matrix3d rotation = exact.cam2_from_cam1.rotation.toRotationMatrix();
  EXPECT_LT(internal::TransferChi2(rotation, exact.Correspondences(kNoisePx), exact.AllIndices()),
            /*max_chi2=*/1e-16);
  // With noise, at the true rotation: mean chi2 / (2n) is 1 (standard error 0.014 over 50 pairs).
  constexpr int kNumPairs = 50;
  double sum_ratio = 0;
  for (int k = 0; k < kNumPairs; ++k) {
    const Matches pair = PureRotationPair(100 + k);
    const double chi2 = internal::TransferChi2(pair.cam2_from_cam1.rotation.toRotationMatrix(),
                                               pair.Correspondences(kNoisePx),
                                               pair.AllIndices());
    sum_ratio += chi2 / (2.0 * pair.points1_px.size());
  }
  EXPECT_NEAR(sum_ratio / kNumPairs, 1.0, /*abs_error=*/0.05);
  // A singular homography maps no point: not finite, reported as +inf.
  EXPECT_EQ(internal::TransferChi2(
                Eigen::Matrix3d::Zero(), exact.Correspondences(kNoisePx), exact.AllIndices()),
            std::numeric_limits<double>::infinity());
}

TEST(FitPureRotationChi2, FitsRotationsAndRejectsTranslations) {
  for (int seed = 0; seed < 10; ++seed) {
    SCOPED_TRACE(seed);
    const Matches pair = PureRotationPair(200 + seed);
    const std::vector<TrivediCorrespondence> correspondences = pair.Correspondences(kNoisePx);
    const std::vector<int> indices = pair.AllIndices();
    const int dof = 2 * static_cast<int>(indices.size()) - 3;
    // A start 3 degrees off; decisive limits that always refine.
    const Eigen::Matrix3d guess =
        Eigen::AngleAxisd(3 * kPi / 180, Eigen::Vector3d::UnitY()).toRotationMatrix() *
        pair.cam2_from_cam1.rotation.toRotationMatrix();
    const double chi2 = internal::FitPureRotationChi2(correspondences,
                                                      indices,
                                                      guess,
                                                      /*decisive_low=*/-1,
                                                      /*decisive_high=*/1e300);
    // The minimum is at most the chi-square of the true rotation, and a chi-square(2n - 3).
    const double chi2_true = internal::TransferChi2(
        pair.cam2_from_cam1.rotation.toRotationMatrix(), correspondences, indices);
    EXPECT_LE(chi2, chi2_true * (1 + 1e-9));
    EXPECT_GT(chi2, Quantile(0.001, dof));
    EXPECT_LT(chi2, Quantile(0.999, dof));
    // A start that is decisive is returned unrefined: above the minimum.
    const double unrefined = internal::FitPureRotationChi2(correspondences,
                                                           indices,
                                                           guess,
                                                           /*decisive_low=*/1e300,
                                                           /*decisive_high=*/1e300);
    EXPECT_GE(unrefined, chi2);
  }
  // A pair with a baseline: no rotation explains it, by far.
  for (int seed = 0; seed < 5; ++seed) {
    const Matches pair = GeneralPair(300 + seed);
    const std::vector<int> indices = pair.AllIndices();
    const double limit = Quantile(0.999, 2 * static_cast<int>(indices.size()) - 3);
    EXPECT_GT(internal::FitPureRotationChi2(pair.Correspondences(kNoisePx),
                                            indices,
                                            pair.cam2_from_cam1.rotation.toRotationMatrix(),
                                            -1,
                                            1e300),
              internal::kSkipRefinementFactor * limit)
        << "seed " << seed;
  }
}

// The transfer error |pi(H x1) - x2| of every point, normalized units.
double MaxTransferError(const Eigen::Matrix3d& h, const Matches& pair) {
  double max_error = 0;
  for (const TrivediCorrespondence& c : pair.Correspondences(kNoisePx)) {
    max_error = std::max(max_error, ((h * c.x1).hnormalized() - c.x2.head<2>()).norm());
  }
  return max_error;
}

TEST(HomographyDlt, RecoversThePlaneWithoutNoise) {
  for (int seed = 0; seed < 5; ++seed) {
    const Matches pair = PlanarPair(400 + seed, /*noise_px=*/0.0);
    const Eigen::Matrix3d h =
        internal::HomographyDlt(pair.Correspondences(kNoisePx), pair.AllIndices());
    EXPECT_NEAR(h.norm(), 1.0, 1e-12);
    EXPECT_LT(MaxTransferError(h, pair), /*max_error=*/1e-9) << "seed " << seed;
    // Of a general scene, it explains nothing within a pixel (1 / 800 normalized).
    const Matches general = GeneralPair(400 + seed);
    EXPECT_GT(MaxTransferError(
                  internal::HomographyDlt(general.Correspondences(kNoisePx), general.AllIndices()),
                  general),
              /*min_error=*/10.0 / 800);
  }
}

TEST(FitHomographyChi2, PlaneWithinNoiseGeneralSceneFarOutside) {
  for (int seed = 0; seed < 10; ++seed) {
    SCOPED_TRACE(seed);
    const Matches pair = PlanarPair(500 + seed);
    const std::vector<TrivediCorrespondence> correspondences = pair.Correspondences(kNoisePx);
    const std::vector<int> indices = pair.AllIndices();
    const int dof = 2 * static_cast<int>(indices.size()) - 8;
    const double chi2 = internal::FitHomographyChi2(correspondences, indices, -1, 1e300);
    EXPECT_GT(chi2, Quantile(0.001, dof));
    EXPECT_LT(chi2, Quantile(0.999, dof));
    // The refinement lowers the chi-square of the DLT, never raises it.
    EXPECT_LE(chi2,
              internal::TransferChi2(
                  internal::HomographyDlt(correspondences, indices), correspondences, indices));
  }
  for (int seed = 0; seed < 5; ++seed) {
    const Matches general = GeneralPair(600 + seed);
    const std::vector<int> indices = general.AllIndices();
    const double limit = Quantile(0.999, 2 * static_cast<int>(indices.size()) - 8);
    EXPECT_GT(internal::FitHomographyChi2(general.Correspondences(kNoisePx), indices, -1, 1e300),
              internal::kSkipRefinementFactor * limit);
  }
}

// num_plane points on a plane and num_off points at depths 4 to 12, one relative pose, 0.5 px
// noise; the plane's points first. The same points without noise in *noise_free if given.
Matches PlanePlusPoints(int num_plane, int num_off, uint64_t seed, Matches* noise_free = nullptr) {
  std::mt19937_64 rng(seed);
  SyntheticTwoViewOptions options = SceneOptions(num_plane, 0.0);
  options.planar = true;
  const SyntheticTwoView plane = SynthesizeTwoView(options, &rng);
  options.planar = false;
  options.num_points = num_off;
  options.cam2_from_cam1 = plane.cam2_from_cam1;
  const SyntheticTwoView off = SynthesizeTwoView(options, &rng);
  Matches matches = FromView(plane);
  matches.points1_px.insert(matches.points1_px.end(), off.points1_px.begin(), off.points1_px.end());
  matches.points2_px.insert(matches.points2_px.end(), off.points2_px.begin(), off.points2_px.end());
  if (noise_free != nullptr) *noise_free = matches;
  matches.points1_px = AddPixelNoise(matches.points1_px, kNoisePx, 1.0, &rng);
  matches.points2_px = AddPixelNoise(matches.points2_px, kNoisePx, 1.0, &rng);
  return matches;
}

TEST(DominantPlane, FindsThePlaneAndOnlyIt) {
  constexpr int kNumScenes = 10;
  constexpr int kNumPlane = 150;
  int sum_on = 0;
  for (int seed = 0; seed < kNumScenes; ++seed) {
    SCOPED_TRACE(seed);
    Matches noise_free;
    const Matches pair = PlanePlusPoints(kNumPlane, 50, 700 + seed, &noise_free);
    const std::vector<int> plane = internal::DominantPlane(
        pair.Correspondences(kNoisePx), pair.AllIndices(), /*noise_scale=*/1, /*seed=*/seed);
    // The plane's homography, from its noise-free points (exact, see HomographyDlt).
    std::vector<int> plane_indices(kNumPlane);
    for (int i = 0; i < kNumPlane; ++i) plane_indices[i] = i;
    const std::vector<TrivediCorrespondence> exact = noise_free.Correspondences(kNoisePx);
    const Eigen::Matrix3d h = internal::HomographyDlt(exact, plane_indices);
    int num_on = 0;
    for (const int i : plane) {
      if (i < kNumPlane) {
        ++num_on;
        continue;
      }
      // A point off the plane may fit when its parallax against the plane is within the noise
      // (the cut, chi2_2(0.999) = 13.8 of the transfer error, whose sigma is 0.5 sqrt(2) px, is at
      // 2.6 px); never one 5 px off it.
      const double parallax_px =
          800 * ((h * exact[i].x1).hnormalized() - exact[i].x2.head<2>()).norm();
      EXPECT_LT(parallax_px, /*max_parallax_px=*/5.0) << "point " << i;
    }
    // The consensus of 4-point homographies (no refit) misses some of the plane's points, as the
    // rogue test of the estimator does not; at least three quarters, 90 % on average.
    EXPECT_GE(num_on, /*min_num_on=*/0.75 * kNumPlane);
    sum_on += num_on;
  }
  EXPECT_GE(sum_on, /*min_mean_on=*/0.9 * kNumPlane * kNumScenes);
  // No plane in a general scene, nor when it holds less than half of the points.
  for (int seed = 0; seed < 5; ++seed) {
    const Matches general = GeneralPair(800 + seed);
    EXPECT_TRUE(
        internal::DominantPlane(general.Correspondences(kNoisePx), general.AllIndices(), 1, seed)
            .empty());
    const Matches minority = PlanePlusPoints(60, 140, 850 + seed);
    EXPECT_TRUE(
        internal::DominantPlane(minority.Correspondences(kNoisePx), minority.AllIndices(), 1, seed)
            .empty());
  }
}

// An aerial pair: camera 1 looks down at a ground plane 100 m below (its normal tilted a little),
// camera 2 is 30 m to the side and turned about the vertical by 40 deg and about a random axis by
// up to 5 deg; the ground holds 100 points within its footprint, at heights N(0, relief_m) off the
// plane, seen with 0.5 px noise by a 1000 px camera of 1068 x 712 pixels.
// A direction drawn uniformly on the sphere.
Eigen::Vector3d RandomDirection(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0, 1);
  return DrawVector3(normal, rng).normalized();
}

Matches AerialPair(uint64_t seed, double relief_m) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::normal_distribution<double> relief(0, relief_m);
  const Camera camera = CameraFromFocalLength(CameraModelId::kPinhole, 1000, 1068, 712);
  const Eigen::Vector3d axis = RandomDirection(&rng);
  const double tilt = 5 * kPi / 180 * std::abs(unit(rng));
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(40 * kPi / 180, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(tilt, axis));
  // cam2_from_cam1 with camera 2's centre at c2 = (30, 5, 0) in camera 1: t = -R c2.
  const Rigid3d cam2_from_cam1(rotation, -(rotation * Eigen::Vector3d(30, 5, 0)));
  const Eigen::Vector3d normal = Eigen::Vector3d(0.1, 0.05, 1).normalized();
  Matches pair{camera, camera, cam2_from_cam1, {}, {}};
  while (pair.points1_px.size() < 100) {
    // A ray through the image (inner 80 %), met with the plane normal^T X = 100, then moved along
    // the normal by the relief.
    const double x = 534 + 0.8 * 534 * unit(rng);
    const double y = 356 + 0.8 * 356 * unit(rng);
    const Eigen::Vector2d px(x, y);
    const Eigen::Vector2d xy = camera.CamFromImg(px);
    const Eigen::Vector3d ray(xy.x(), xy.y(), 1);
    const Eigen::Vector3d point = ray * (100 / normal.dot(ray)) + relief(rng) * normal;
    const Eigen::Vector3d in2 = cam2_from_cam1 * point;
    if (in2.z() <= 0) continue;
    const Eigen::Vector2d px2 = camera.ImgFromCam(in2.hnormalized());
    if (px2.x() < 0 || px2.y() < 0 || px2.x() > 1068 || px2.y() > 712) continue;
    const Eigen::Vector2d px1 = camera.ImgFromCam(point.hnormalized());
    pair.points1_px.push_back(px1);
    pair.points2_px.push_back(px2);
  }
  pair.points1_px = AddPixelNoise(pair.points1_px, kNoisePx, 1.0, &rng);
  pair.points2_px = AddPixelNoise(pair.points2_px, kNoisePx, 1.0, &rng);
  pair.cam2_from_cam1.translation.normalize();
  return pair;
}

TEST(DecomposeHomography, OneOfTheFourIsThePlanesPose) {
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> unit(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    SCOPED_TRACE(trial);
    const double angle = 0.5 * std::abs(unit(rng));
    const Eigen::Matrix3d rotation =
        Eigen::AngleAxisd(angle, RandomDirection(&rng)).toRotationMatrix();
    const Eigen::Vector3d t = RandomDirection(&rng);
    Eigen::Vector3d normal = RandomDirection(&rng);
    if (normal.z() < 0) normal = -normal;
    const double d = 3 + 2 * std::abs(unit(rng));
    const double scale = 0.1 + std::abs(unit(rng));
    const Eigen::Matrix3d h = scale * (rotation + t * normal.transpose() / d);
    const std::vector<internal::HomographyPose> poses = internal::DecomposeHomography(h);
    ASSERT_EQ(poses.size(), 4u);
    double best = 1e9;
    for (const internal::HomographyPose& pose : poses) {
      // Every decomposition reproduces H up to its scale.
      const Eigen::Matrix3d again = pose.rotation + pose.translation * pose.normal.transpose();
      EXPECT_LT((again / again.norm() - h / h.norm()).norm(), 1e-9);
      EXPECT_NEAR(pose.rotation.determinant(), 1.0, 1e-9);
      best = std::min(best,
                      (pose.rotation - rotation).norm() + (pose.translation - t / d).norm() +
                          (pose.normal - normal).norm());
    }
    EXPECT_LT(best, 1e-9);
  }
  // A rotation (no translation) has no plane.
  EXPECT_TRUE(internal::DecomposeHomography(Eigen::Matrix3d::Identity()).empty());
}

TEST(SignedRankZ, StandardNormalForSymmetricDifferences) {
  // Heavy-tailed symmetric differences (a Student t with 2 degrees of freedom, no variance), 50
  // per draw: z's mean and spread over 4000 draws are those of N(0, 1); shifted, z is large.
  std::mt19937_64 rng(5);
  std::student_t_distribution<double> heavy(2);
  double sum = 0, sum2 = 0;
  constexpr int kDraws = 4000;
  for (int draw = 0; draw < kDraws; ++draw) {
    std::vector<double> d(50);
    for (double& x : d) x = heavy(rng);
    const double z = internal::SignedRankZ(d);
    sum += z;
    sum2 += z * z;
  }
  const double mean = sum / kDraws;
  EXPECT_NEAR(mean, 0, 0.05);  // 3.2 standard errors
  EXPECT_NEAR(std::sqrt(sum2 / kDraws - mean * mean), 1, 0.04);
  std::vector<double> shifted(50);
  for (double& x : shifted) x = heavy(rng) + 2;
  EXPECT_GT(internal::SignedRankZ(shifted), 4);
  // Ties share their rank: all equal and positive gives the largest W = n (n + 1) / 2.
  EXPECT_NEAR(internal::SignedRankZ(std::vector<double>(10, 1.0)),
              (55 - 27.5) / std::sqrt(10 * 11 * 21 / 24.0),
              1e-12);
}

// CheckPlanarTwin at the pose refined from the truth, as EstimateRelativePose calls it.
internal::StepStatus TwinAtRefinedPose(const Matches& pair) {
  const std::vector<TrivediCorrespondence> correspondences = pair.Correspondences(kNoisePx);
  Rigid3d pose = pair.cam2_from_cam1;
  RefineRelativePoseTrivedi(correspondences, pair.AllIndices(), TrivediRefinementOptions(), &pose);
  return internal::CheckPlanarTwin(correspondences, pair.AllIndices(), pose);
}

// The number of 5 aerial pairs (seeds 2000-2004) with heights N(0, relief_m) off the ground whose
// pose, refined from the truth, CheckPlanarTwin calls ambiguous; and how many CheckPlanar calls
// planar.
std::pair<int, int> CountPlanarTwins(double relief_m) {
  int twins = 0;
  int planar = 0;
  for (int seed = 0; seed < 5; ++seed) {
    const Matches pair = AerialPair(2000 + seed, relief_m);
    const internal::StepStatus twin = TwinAtRefinedPose(pair);
    if (!twin.ok()) {
      EXPECT_EQ(twin.status, RelativePoseStatus::kDegeneratePlanar);
      EXPECT_NE(twin.message.find("two-fold"), std::string::npos) << twin.message;
    }
    twins += !twin.ok();
    planar += !internal::CheckPlanar(pair.Correspondences(kNoisePx), pair.AllIndices(), 1).ok();
  }
  return {twins, planar};
}

// Measured (twins, planar of 5): relief 0 m (5, 5), 0.1 m (5, 5), 0.3 m (4, 0), 1 m (0, 0), 3 m
// (0, 0), 10 m (0, 0). At 0.3 m the homography no longer explains the inliers within noise, and
// the twin still fits about as well by the rank test (conservative: the right poses' twins fit
// worse in chi-square by 14-103, carried by a few points; see degeneracy.h).
TEST(CheckPlanarTwin, NearlyPlanarGroundIsAmbiguous) {
  EXPECT_EQ(CountPlanarTwins(0.0), std::make_pair(5, 5));
  EXPECT_EQ(CountPlanarTwins(0.1).first, 5);
  const auto [twins, planar] = CountPlanarTwins(0.3);
  EXPECT_EQ(planar, 0);
  EXPECT_GE(twins, 3);
  for (const double relief_m : {1.0, 3.0, 10.0}) {
    EXPECT_EQ(CountPlanarTwins(relief_m), std::make_pair(0, 0)) << relief_m;
  }
  // General scenes (depths 4 to 12), at their refined poses: no twin.
  for (int seed = 0; seed < 20; ++seed) {
    const internal::StepStatus twin = TwinAtRefinedPose(GeneralPair(2100 + seed));
    EXPECT_TRUE(twin.ok()) << seed << ": " << twin.message;
  }
}

TEST(CheckPureRotation, RotationOrUnobservableTranslationIsDegenerate) {
  for (int seed = 0; seed < 5; ++seed) {
    SCOPED_TRACE(seed);
    const Matches rotation = PureRotationPair(900 + seed);
    EXPECT_EQ(internal::CheckPureRotation(rotation.Correspondences(kNoisePx),
                                          rotation.AllIndices(),
                                          rotation.cam2_from_cam1,
                                          /*noise_scale=*/1,
                                          /*translation_std_rad=*/0)
                  .status,
              RelativePoseStatus::kDegeneratePureRotation);
    const Matches general = GeneralPair(900 + seed);
    const internal::StepStatus ok = internal::CheckPureRotation(
        general.Correspondences(kNoisePx), general.AllIndices(), general.cam2_from_cam1, 1, 0.1);
    EXPECT_TRUE(ok.ok()) << ok.message;
    // The same pair with a translation direction known to 0.6 rad only.
    EXPECT_EQ(
        internal::CheckPureRotation(
            general.Correspondences(kNoisePx), general.AllIndices(), general.cam2_from_cam1, 1, 0.6)
            .status,
        RelativePoseStatus::kDegeneratePureRotation);
  }
}

TEST(CheckPlanar, PlaneIsDegenerate) {
  for (int seed = 0; seed < 5; ++seed) {
    SCOPED_TRACE(seed);
    const Matches plane = PlanarPair(1000 + seed);
    const internal::StepStatus planar =
        internal::CheckPlanar(plane.Correspondences(kNoisePx), plane.AllIndices(), 1);
    EXPECT_EQ(planar.status, RelativePoseStatus::kDegeneratePlanar);
    EXPECT_FALSE(planar.message.empty());
    const Matches general = GeneralPair(1000 + seed);
    EXPECT_TRUE(
        internal::CheckPlanar(general.Correspondences(kNoisePx), general.AllIndices(), 1).ok());
    // A noise scale of 4 (sigma_px = 0.25 for 0.5 px noise, as the rogue test measures it) widens
    // the limit four times, and the plane is still found.
    EXPECT_EQ(
        internal::CheckPlanar(plane.Correspondences(kNoisePx / 2), plane.AllIndices(), 4).status,
        RelativePoseStatus::kDegeneratePlanar);
  }
}

// A dominant plane and two groups of points off it, each seen under its own pose; both poses
// explain the plane: they are the two decompositions of its homography H = R + t n^T (x2 ~ H x1)
// that put it in front of both cameras (the translation is mostly forward: for a sideways one the
// other decomposition sees the plane edge-on).
struct PlaneWithRival {
  Camera camera;
  Rigid3d pose;
  Rigid3d rival;
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;
};

PlaneWithRival SynthesizePlaneWithRival(int num_plane, int num_pose, int num_rival, uint64_t seed) {
  PlaneWithRival scene;
  scene.camera = CameraFromFocalLength(CameraModelId::kPinhole, 800, 640, 480);
  scene.pose = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.06, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
      Eigen::Vector3d(-0.3, 0.1, 1).normalized());
  const Eigen::Vector3d n = Eigen::Vector3d(0.05, -0.08, 1) / 5;  // the plane n^T X = 1
  const Eigen::Matrix3d h =
      scene.pose.rotation.toRotationMatrix() + scene.pose.translation * n.transpose();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, 0.5);
  // A point of camera 1's image at a depth, kept when camera 2 (pose) sees it in front.
  const auto add = [&](const Rigid3d& pose,
                       bool on_plane,
                       std::vector<Eigen::Vector3d>* x1s,
                       std::vector<Eigen::Vector3d>* x2s) {
    for (;;) {
      const Eigen::Vector2d x1 =
          scene.camera.CamFromImg(Eigen::Vector2d(640, 480).cwiseProduct(DrawVector2(u, &rng)));
      const double depth = on_plane ? 1 / n.dot(x1.homogeneous()) : 3 + 9 * u(rng);
      const Eigen::Vector3d point2 = pose * (depth * x1.homogeneous());
      const Eigen::Vector2d x2_px = scene.camera.ImgFromCam(point2.hnormalized());
      if (depth <= 0 || point2.z() <= 0 || x2_px.x() < 0 || x2_px.x() > 640 || x2_px.y() < 0 ||
          x2_px.y() > 480) {
        continue;
      }
      x1s->push_back(x1.homogeneous());
      x2s->push_back(point2.hnormalized().homogeneous());
      scene.points1_px.push_back(scene.camera.ImgFromCam(x1) + DrawVector2(noise, &rng));
      scene.points2_px.push_back(x2_px + DrawVector2(noise, &rng));
      return;
    }
  };
  std::vector<Eigen::Vector3d> plane1, plane2, unused1, unused2;
  for (int i = 0; i < num_plane; ++i) add(scene.pose, true, &plane1, &plane2);
  // The rival: the other decomposition of H (cv::decomposeHomographyMat with K = I) that puts the
  // whole plane in front of both cameras.
  cv::Mat h_cv(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) h_cv.at<double>(i, j) = h(i, j);
  }
  std::vector<cv::Mat> rotations, translations, normals;
  cv::decomposeHomographyMat(h_cv, cv::Mat::eye(3, 3, CV_64F), rotations, translations, normals);
  bool found = false;
  for (size_t k = 0; k < rotations.size() && !found; ++k) {
    Eigen::Matrix3d r;
    Eigen::Vector3d t, normal;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = rotations[k].at<double>(i, j);
      t(i) = translations[k].at<double>(i);
      normal(i) = normals[k].at<double>(i);
    }
    const Rigid3d candidate(Eigen::Quaterniond(r), t);
    bool in_front = RotationError(candidate, scene.pose) > 1e-3;
    for (size_t i = 0; i < plane1.size() && in_front; ++i) {
      const double inverse_depth = normal.dot(plane1[i]);
      in_front = inverse_depth > 0 && (candidate * (plane1[i] / inverse_depth)).z() > 0;
    }
    if (in_front) {
      scene.rival = Rigid3d(candidate.rotation, t.normalized());
      found = true;
    }
  }
  EXPECT_TRUE(found);
  for (int i = 0; i < num_pose; ++i) add(scene.pose, false, &unused1, &unused2);
  for (int i = 0; i < num_rival; ++i) add(scene.rival, false, &unused1, &unused2);
  return scene;
}

TEST(CheckRivalPose, RivalOffTheDominantPlaneIsAmbiguous) {
  TrivediOptions trivedi;
  trivedi.sigma_px = kNoisePx;
  RansacOptions ransac;
  ransac.random_seed = 42;
  for (const uint64_t seed : {1, 2, 3, 4, 5}) {
    SCOPED_TRACE(seed);
    // At the true pose: 30 points off the plane agree with the rival (ambiguous), or none do.
    for (const int num_rival : {30, 0}) {
      const PlaneWithRival scene = SynthesizePlaneWithRival(150, 30, num_rival, seed);
      internal::PreparedMatches matches;
      ASSERT_TRUE(internal::PrepareMatches(scene.camera,
                                           scene.camera,
                                           scene.points1_px,
                                           scene.points2_px,
                                           {},
                                           {},
                                           trivedi,
                                           /*min_num_matches=*/8,
                                           &matches)
                      .ok());
      const internal::StepStatus step =
          internal::CheckRivalPose(matches, scene.pose, /*noise_scale=*/1, ransac);
      if (num_rival > 0) {
        EXPECT_EQ(step.status, RelativePoseStatus::kAmbiguous) << step.message;
      } else {
        EXPECT_TRUE(step.ok()) << step.message;
      }
    }
    // No dominant plane: nothing to test.
    std::mt19937_64 rng(seed);
    SyntheticTwoViewOptions options = SceneOptions(200, kNoisePx);
    options.outlier_ratio = 0.2;
    const SyntheticTwoView view = SynthesizeTwoView(options, &rng);
    internal::PreparedMatches matches;
    ASSERT_TRUE(internal::PrepareMatches(view.camera1,
                                         view.camera2,
                                         view.points1_px,
                                         view.points2_px,
                                         {},
                                         {},
                                         trivedi,
                                         8,
                                         &matches)
                    .ok());
    EXPECT_TRUE(internal::CheckRivalPose(matches, view.cam2_from_cam1, 1, ransac).ok());
  }
}

// End to end (EstimateRelativePose).

TEST(EstimateRelativePose, PureRotationIsDegenerate) {
  for (int seed = 0; seed < 5; ++seed) {
    std::mt19937_64 rng(1000 + seed);
    const SyntheticTwoView view = SynthesizeTwoView(SceneOptions(100, 0.0), &rng);
    // x2 = R x1: the same rays seen from the same centre.
    std::vector<Eigen::Vector2d> points2(view.points1_px.size());
    std::vector<Eigen::Vector2d> points1;
    for (size_t i = 0; i < view.points1_px.size(); ++i) {
      const Eigen::Vector3d ray = view.camera1.CamFromImg(view.points1_px[i]).homogeneous();
      const Eigen::Vector3d rotated = view.cam2_from_cam1.rotation * ray;
      if (rotated.z() <= 0.2) continue;
      points1.push_back(view.points1_px[i]);
      points2[points1.size() - 1] = view.camera2.ImgFromCam(rotated.hnormalized());
    }
    points2.resize(points1.size());
    const std::vector<Eigen::Vector2d> noisy1 = AddPixelNoise(points1, 0.5, 1.0, &rng);
    const std::vector<Eigen::Vector2d> noisy2 = AddPixelNoise(points2, 0.5, 1.0, &rng);
    const RelativePoseResult result =
        EstimateRelativePose(view.camera1, view.camera2, noisy1, noisy2, EstimatorOptions(0.5));
    EXPECT_NE(result.status, RelativePoseStatus::kSuccess);
    EXPECT_EQ(result.status, RelativePoseStatus::kDegeneratePureRotation) << result.message;
  }
}

TEST(EstimateRelativePose, PlanarSceneIsDegenerate) {
  for (int seed = 0; seed < 5; ++seed) {
    std::mt19937_64 rng(1100 + seed);
    SyntheticTwoViewOptions scene_options = SceneOptions(100, 0.5);
    scene_options.planar = true;
    const SyntheticTwoView view = SynthesizeTwoView(scene_options, &rng);
    const RelativePoseResult result = EstimateRelativePose(
        view.camera1, view.camera2, view.points1_px, view.points2_px, EstimatorOptions(0.5));
    EXPECT_NE(result.status, RelativePoseStatus::kSuccess);
    EXPECT_EQ(result.status, RelativePoseStatus::kDegeneratePlanar) << result.message;
  }
}

TEST(EstimateRelativePose, PlaneWithRivalPoseOffItIsAmbiguous) {
  for (const uint64_t seed : {1, 2, 3, 4, 5}) {
    SCOPED_TRACE(seed);
    const PlaneWithRival both = SynthesizePlaneWithRival(150, 30, 30, seed);
    // The two poses differ clearly and both fit every plane point.
    EXPECT_GT(RotationError(both.pose, both.rival) * 180 / kPi, 2.0);
    const RelativePoseResult ambiguous = EstimateRelativePose(
        both.camera, both.camera, both.points1_px, both.points2_px, EstimatorOptions(0.5));
    EXPECT_EQ(ambiguous.status, RelativePoseStatus::kAmbiguous) << ambiguous.message;
    // Without the rival set, or with fewer rival points than kMinRivalOnlySupport, the pose is
    // found and reported.
    for (const int num_rival : {0, 6}) {
      const PlaneWithRival one = SynthesizePlaneWithRival(150, 30, num_rival, seed);
      const RelativePoseResult result = EstimateRelativePose(
          one.camera, one.camera, one.points1_px, one.points2_px, EstimatorOptions(0.5));
      ASSERT_EQ(result.status, RelativePoseStatus::kSuccess) << result.message;
      EXPECT_LT(RotationError(result.cam2_from_cam1, one.pose) * 180 / kPi, 0.5);
    }
  }
}

}  // namespace
}  // namespace varcal
