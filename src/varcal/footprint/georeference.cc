#include "varcal/footprint/georeference.h"

#include "varcal/footprint/ray_casting.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include <Eigen/Dense>
#include <Eigen/Geometry>

namespace varcal {
namespace {

// Below this ratio of the second to the first principal extent the points lie on one line.
constexpr double kMinLinearity = 1e-3;
// The consistency check tries every triple of control points up to this many, else draws this
// many.
constexpr size_t kMaxTriples = 20000;

struct Similarity {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

Similarity EstimateSimilarity(const std::vector<Eigen::Vector3d>& from,
                              const std::vector<Eigen::Vector3d>& to) {
  Eigen::Matrix3Xd src(3, from.size());
  Eigen::Matrix3Xd dst(3, to.size());
  for (size_t i = 0; i < from.size(); ++i) {
    src.col(i) = from[i];
    dst.col(i) = to[i];
  }
  const Eigen::Matrix4d transform = Eigen::umeyama(src, dst, true);
  Similarity similarity;
  const Eigen::Matrix3d scaled_rotation = transform.topLeftCorner<3, 3>();
  similarity.scale = scaled_rotation.col(0).norm();
  similarity.rotation = scaled_rotation / similarity.scale;
  similarity.translation = transform.topRightCorner<3, 1>();
  return similarity;
}

// The residuals |T(model_xyz) - surveyed| of all points under the similarity T fitted to
// `subset`; nullopt when the subset's surveyed points lie on one line.
std::optional<std::vector<double>> ResidualsOfFit(const std::vector<Eigen::Vector3d>& model_xyz,
                                                  const std::vector<Eigen::Vector3d>& surveyed,
                                                  const std::vector<size_t>& subset) {
  std::vector<Eigen::Vector3d> from;
  std::vector<Eigen::Vector3d> to;
  for (const size_t i : subset) {
    from.push_back(model_xyz[i]);
    to.push_back(surveyed[i]);
  }
  double linearity = 0;
  FitPlaneLeastSquares(to, &linearity);
  if (linearity < kMinLinearity) return std::nullopt;
  const Similarity similarity = EstimateSimilarity(from, to);
  std::vector<double> residuals;
  for (size_t i = 0; i < model_xyz.size(); ++i) {
    residuals.push_back((similarity.scale * (similarity.rotation * model_xyz[i]) +
                         similarity.translation - surveyed[i])
                            .norm());
  }
  return residuals;
}

struct Support {
  std::vector<size_t> members;  // residual below the threshold
  double sum_squared = 0;       // of the members' residuals
  bool BetterThan(const Support& other) const {
    if (members.size() != other.members.size()) return members.size() > other.members.size();
    return sum_squared < other.sum_squared;
  }
};

Support SupportOf(const std::vector<double>& residuals, double threshold) {
  Support support;
  for (size_t i = 0; i < residuals.size(); ++i) {
    if (residuals[i] < threshold) {
      support.members.push_back(i);
      support.sum_squared += residuals[i] * residuals[i];
    }
  }
  return support;
}

// RANSAC over the control points (GeoreferenceOptions): the residuals of every point under the
// consensus transform, or nullopt when no three points agree within the threshold.
std::optional<std::vector<double>> ConsensusResiduals(const std::vector<Eigen::Vector3d>& model_xyz,
                                                      const std::vector<Eigen::Vector3d>& surveyed,
                                                      double threshold) {
  const size_t n = model_xyz.size();
  std::vector<std::vector<size_t>> triples;
  if (n * (n - 1) * (n - 2) / 6 <= kMaxTriples) {
    for (size_t a = 0; a < n; ++a) {
      for (size_t b = a + 1; b < n; ++b) {
        for (size_t c = b + 1; c < n; ++c) triples.push_back({a, b, c});
      }
    }
  } else {
    std::mt19937 random(0);
    std::uniform_int_distribution<size_t> draw(0, n - 1);
    while (triples.size() < kMaxTriples) {
      const size_t a = draw(random);
      const size_t b = draw(random);
      const size_t c = draw(random);
      if (a != b && b != c && a != c) triples.push_back({a, b, c});
    }
  }
  Support best;
  std::vector<double> best_residuals;
  for (const auto& triple : triples) {
    const auto residuals = ResidualsOfFit(model_xyz, surveyed, triple);
    if (!residuals) continue;
    Support support = SupportOf(*residuals, threshold);
    if (support.members.size() >= 3 && support.BetterThan(best)) {
      best = std::move(support);
      best_residuals = *residuals;
    }
  }
  if (best.members.size() < 3) return std::nullopt;
  // Refit to the support until it no longer changes.
  for (int iteration = 0; iteration < 20; ++iteration) {
    const auto residuals = ResidualsOfFit(model_xyz, surveyed, best.members);
    if (!residuals) break;
    Support support = SupportOf(*residuals, threshold);
    if (support.members.size() < 3) break;
    const bool same = support.members == best.members;
    best = std::move(support);
    best_residuals = *residuals;
    if (same) break;
  }
  return best_residuals;
}

struct ControlPoint {
  std::string name;
  Eigen::Vector3d surveyed;
  std::vector<std::pair<const ModelImage*, Eigen::Vector2d>> observations;  // pixels
};

// The observations cast to the ground plane through the similarity, averaged; nullopt when none
// meets the plane.
std::optional<Eigen::Vector3d> CastToGround(const SparseModel& model,
                                            const ControlPoint& point,
                                            const Similarity& similarity,
                                            const Plane& plane) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (const auto& [image, pixel] : point.observations) {
    const Camera& camera = model.cameras.at(image->camera_id);
    const Eigen::Vector3d ray =
        similarity.rotation * WorldRayOfPixel(camera, image->cam_from_world, pixel);
    const Eigen::Vector3d centre =
        similarity.scale * (similarity.rotation * image->cam_from_world.Inverse().translation) +
        similarity.translation;
    const GroundHit hit =
        IntersectRayWithPlane(centre, ray, plane, std::numeric_limits<double>::infinity());
    if (hit.clipped) continue;
    sum += hit.xyz;
    ++count;
  }
  if (count == 0) return std::nullopt;
  return sum / count;
}

// The plane through the surveyed points (least squares), up towards the cameras; nullopt when
// the points lie on one line.
std::optional<Plane> GroundOfPoints(const std::vector<Eigen::Vector3d>& surveyed,
                                    const std::vector<Eigen::Vector3d>& camera_centres) {
  double linearity = 0;
  Plane plane = FitPlaneLeastSquares(surveyed, &linearity);
  if (linearity < kMinLinearity) return std::nullopt;
  plane.OrientTowards(camera_centres);
  return plane;
}

}  // namespace

GcpList ReadGcpList(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw InputError("cannot read the control points " + path + "; check --gcp_path");
  std::vector<std::string> lines;
  for (std::string line; std::getline(file, line);) lines.push_back(line);
  GcpList list;
  bool have_projection = false;
  for (size_t i = 0; i < lines.size(); ++i) {
    std::string line = lines[i];
    if (const size_t hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    if (!have_projection) {
      list.projection = line.substr(line.find_first_not_of(" \t"));
      while (!list.projection.empty() &&
             std::isspace(static_cast<unsigned char>(list.projection.back()))) {
        list.projection.pop_back();
      }
      have_projection = true;
      continue;
    }
    std::istringstream stream(line);
    GcpObservation observation;
    observation.line = static_cast<int>(i + 1);
    if (!(stream >> observation.xyz.x() >> observation.xyz.y() >> observation.xyz.z() >>
          observation.pixel.x() >> observation.pixel.y() >> observation.image_name)) {
      throw InputError(path + " line " + std::to_string(i + 1) +
                       ": expected 'x y z u v image_name [gcp_name]'");
    }
    if (!(stream >> observation.name)) {
      std::ostringstream name;
      name.precision(12);
      name << observation.xyz.x() << "," << observation.xyz.y() << "," << observation.xyz.z();
      observation.name = name.str();
    }
    list.observations.push_back(observation);
  }
  if (!have_projection) throw InputError(path + ": empty, expected a projection line first");
  return list;
}

std::optional<Eigen::Vector3d> TriangulateMultiView(const std::vector<Rigid3d>& cams_from_world,
                                                    const std::vector<Eigen::Vector2d>& x) {
  THROW_CHECK_EQ(cams_from_world.size(), x.size());
  if (x.size() < 2) return std::nullopt;
  // DLT: x (P row 3) - P row 1 = 0, y (P row 3) - P row 2 = 0.
  Eigen::MatrixXd a(2 * x.size(), 4);
  for (size_t i = 0; i < x.size(); ++i) {
    Eigen::Matrix<double, 3, 4> p;
    p.leftCols<3>() = cams_from_world[i].rotation.toRotationMatrix();
    p.col(3) = cams_from_world[i].translation;
    a.row(2 * i) = x[i].x() * p.row(2) - p.row(0);
    a.row(2 * i + 1) = x[i].y() * p.row(2) - p.row(1);
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d singular = svd.singularValues();
  if (!(singular(2) > 1e-12 * singular(0)) || std::abs(svd.matrixV()(3, 3)) < 1e-300) {
    return std::nullopt;
  }
  Eigen::Vector3d point = svd.matrixV().col(3).hnormalized();
  // Gauss-Newton on the normalized reprojection error.
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < x.size(); ++i) {
      const Eigen::Matrix3d rotation = cams_from_world[i].rotation.toRotationMatrix();
      const Eigen::Vector3d p = rotation * point + cams_from_world[i].translation;
      if (!(p.z() > 0)) return std::nullopt;
      Eigen::Matrix<double, 2, 3> d_projection;
      d_projection << 1 / p.z(), 0, -p.x() / (p.z() * p.z()), 0, 1 / p.z(),
          -p.y() / (p.z() * p.z());
      const Eigen::Matrix<double, 2, 3> jacobian = d_projection * rotation;
      const Eigen::Vector2d residual = x[i] - p.hnormalized();
      normal += jacobian.transpose() * jacobian;
      gradient += jacobian.transpose() * residual;
    }
    const Eigen::Vector3d step = normal.ldlt().solve(gradient);
    if (!step.allFinite()) break;
    point += step;
    if (step.norm() < 1e-12 * (1 + point.norm())) break;
  }
  for (size_t i = 0; i < x.size(); ++i) {
    if (!((cams_from_world[i].rotation * point + cams_from_world[i].translation).z() > 0)) {
      return std::nullopt;
    }
  }
  return point;
}

Rigid3d Georeference::CamFromGcpFrame(const Rigid3d& cam_from_model) const {
  // x_cam = R_c R^T (x_gcp - t) / s + t_c; the camera frame scaled by s leaves the image alone.
  const Eigen::Matrix3d rotation_cam =
      cam_from_model.rotation.toRotationMatrix() * rotation.transpose();
  return Rigid3d(Eigen::Quaterniond(rotation_cam),
                 scale * cam_from_model.translation - rotation_cam * translation);
}

Georeference GeoreferenceModel(const SparseModel& model,
                               const std::vector<GcpObservation>& observations,
                               const std::vector<std::string>& exclude_images,
                               const GeoreferenceOptions& options) {
  THROW_CHECK(options.outlier_threshold >= 0 && std::isfinite(options.outlier_threshold));
  std::map<std::string, const ModelImage*> images_by_name;
  for (const auto& [id, image] : model.images) images_by_name[image.name] = &image;
  const std::set<std::string> excluded(exclude_images.begin(), exclude_images.end());

  std::vector<ControlPoint> points;
  std::map<std::string, size_t> index_by_name;
  for (const auto& observation : observations) {
    auto [it, inserted] = index_by_name.emplace(observation.name, points.size());
    if (inserted) points.push_back({observation.name, observation.xyz, {}});
    ControlPoint& point = points[it->second];
    if ((point.surveyed - observation.xyz).norm() > 1e-6 * (1 + point.surveyed.norm())) {
      throw InputError("control point " + observation.name + " has two surveyed positions (line " +
                       std::to_string(observation.line) + "); give each point one name");
    }
    if (excluded.count(observation.image_name) > 0) continue;
    const auto image = images_by_name.find(observation.image_name);
    if (image == images_by_name.end()) {
      throw InputError("control point " + observation.name + " (line " +
                       std::to_string(observation.line) + ") is in image " +
                       observation.image_name +
                       ", which the model does not have; remove its lines or exclude the image");
    }
    point.observations.emplace_back(image->second, observation.pixel);
  }

  std::vector<Eigen::Vector3d> camera_centres_model;
  for (const auto& [id, image] : model.images) {
    camera_centres_model.push_back(image.cam_from_world.Inverse().translation);
  }

  Georeference result;
  std::vector<size_t> used;
  for (size_t i = 0; i < points.size(); ++i) {
    ControlPointResult point_result;
    point_result.name = points[i].name;
    point_result.surveyed = points[i].surveyed;
    point_result.num_observations = static_cast<int>(points[i].observations.size());
    std::vector<Rigid3d> poses;
    std::vector<Eigen::Vector2d> x;
    for (const auto& [image, pixel] : points[i].observations) {
      poses.push_back(image->cam_from_world);
      x.push_back(model.cameras.at(image->camera_id).CamFromImg(pixel));
    }
    if (const auto xyz = TriangulateMultiView(poses, x)) {
      point_result.triangulated = true;
      point_result.used = true;
      point_result.model_xyz = *xyz;
      double sum = 0;
      for (const auto& [image, pixel] : points[i].observations) {
        const Camera& camera = model.cameras.at(image->camera_id);
        const Eigen::Vector3d p = image->cam_from_world * *xyz;
        sum += (camera.ImgFromCam(p.hnormalized()) - pixel).squaredNorm();
      }
      point_result.reprojection_rms_px = std::sqrt(sum / point_result.num_observations);
      used.push_back(i);
    }
    result.points.push_back(point_result);
  }
  if (used.size() < 3) {
    throw InputError("only " + std::to_string(used.size()) +
                     " control points are seen in 2 or more registered images (3 are needed to "
                     "georeference); add observations of more points");
  }
  result.outlier_threshold = options.outlier_threshold;
  if (options.outlier_threshold > 0) {
    std::vector<Eigen::Vector3d> model_xyz;
    std::vector<Eigen::Vector3d> surveyed;
    for (const size_t i : used) {
      model_xyz.push_back(result.points[i].model_xyz);
      surveyed.push_back(result.points[i].surveyed);
    }
    if (const auto residuals = ConsensusResiduals(model_xyz, surveyed, options.outlier_threshold)) {
      std::vector<size_t> kept;
      for (size_t k = 0; k < used.size(); ++k) {
        ControlPointResult& point = result.points[used[k]];
        point.consensus_residual = (*residuals)[k];
        point.outlier = !((*residuals)[k] < options.outlier_threshold);
        if (!point.outlier) ++result.consensus_size;
        if (point.outlier && options.drop_outliers) {
          point.dropped = true;
          point.used = false;
        } else {
          kept.push_back(used[k]);
        }
      }
      used = kept;
    }
  }
  const auto solve = [&](const std::vector<size_t>& subset, Similarity* similarity, Plane* plane) {
    std::vector<Eigen::Vector3d> from;
    std::vector<Eigen::Vector3d> to;
    for (const size_t i : subset) {
      from.push_back(result.points[i].model_xyz);
      to.push_back(result.points[i].surveyed);
    }
    double linearity = 0;
    FitPlaneLeastSquares(to, &linearity);
    if (linearity < kMinLinearity) return false;
    *similarity = EstimateSimilarity(from, to);
    std::vector<Eigen::Vector3d> centres;
    for (const auto& c : camera_centres_model) {
      centres.push_back(similarity->scale * (similarity->rotation * c) + similarity->translation);
    }
    const std::optional<Plane> ground = GroundOfPoints(to, centres);
    if (!ground) return false;
    *plane = *ground;
    return true;
  };
  Similarity similarity;
  if (!solve(used, &similarity, &result.ground)) {
    throw InputError(
        "the control points seen in 2 or more images lie on one line; survey points "
        "that span the area");
  }
  result.scale = similarity.scale;
  result.rotation = similarity.rotation;
  result.translation = similarity.translation;
  for (auto& point : result.points) {
    if (point.triangulated)
      point.residual = (result.Apply(point.model_xyz) - point.surveyed).norm();
  }
  for (size_t i = 0; i < points.size(); ++i) {
    Similarity others_similarity = similarity;
    Plane others_plane = result.ground;
    if (result.points[i].used) {
      std::vector<size_t> others;
      for (const size_t j : used) {
        if (j != i) others.push_back(j);
      }
      if (others.size() < 3 || !solve(others, &others_similarity, &others_plane)) continue;
    }
    if (const auto ground = CastToGround(model, points[i], others_similarity, others_plane)) {
      result.points[i].loo_ground = *ground;
      result.points[i].loo_error = (*ground - points[i].surveyed).norm();
    }
  }
  return result;
}

}  // namespace varcal
