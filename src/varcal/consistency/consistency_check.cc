#include "varcal/consistency/consistency_check.h"

#include "varcal/estimation/intrinsics_uncertainty.h"
#include "varcal/estimation/pose_manifold.h"
#include "varcal/estimation/trivedi_refinement.h"
#include "varcal/util/chi_square.h"
#include "varcal/util/logging.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <optional>
#include <random>
#include <set>

#include <Eigen/Cholesky>

namespace varcal {
namespace {

constexpr double kDegrees = 180.0 / M_PI;

// The whitened influence of one corner on a pair's rotation: A[0:3] L, L L^T = S (the corner's
// normalized covariance under the pair's noise model), so that the a-priori covariance of the
// rotation is sum W W^T and the cross-covariance of two pairs through a shared corner W_P W_Q^T.
struct CornerInfluence {
  point2D_t keypoint = 0;
  Eigen::Matrix<double, 3, 2> rotation = Eigen::Matrix<double, 3, 2>::Zero();
};

// The first-order effect of one camera's parameters on a pair's rotation, and their covariance.
struct CameraInfluence {
  Eigen::Matrix<double, 3, Eigen::Dynamic> rotation;
  Eigen::MatrixXd params_covariance;
};

struct PairData {
  // By keypoint index, for the corners of image 1 and image 2.
  std::vector<CornerInfluence> side1;
  std::vector<CornerInfluence> side2;
  // By camera, for the cameras with a parameter covariance.
  std::map<camera_t, CameraInfluence> cameras;
  // The judged covariance's scale over the a-priori one (ratio of the rotation blocks' traces).
  double scale = 1;
  bool has_influence = false;
};

// Inlier k of the pair: the pair's own points and covariances when it has them, else the
// keypoints (covariances null: the pair's sigma_px).
struct InlierPoints {
  Eigen::Vector2d point1_px;
  Eigen::Vector2d point2_px;
  const Eigen::Matrix2d* covariance1_px = nullptr;
  const Eigen::Matrix2d* covariance2_px = nullptr;
};
InlierPoints GetInlierPoints(const std::map<image_t, ConsistencyView>& views,
                             const ConsistencyPair& pair,
                             size_t k) {
  if (!pair.points1_px.empty()) {
    return {pair.points1_px.at(k),
            pair.points2_px.at(k),
            &pair.covariances1_px.at(k),
            &pair.covariances2_px.at(k)};
  }
  const FeatureMatch& match = pair.inlier_matches[k];
  return {views.at(pair.image_id1).keypoints.at(match.point2D_idx1),
          views.at(pair.image_id2).keypoints.at(match.point2D_idx2)};
}

PairData ComputePairData(const std::map<image_t, ConsistencyView>& views,
                         const ConsistencyPair& pair) {
  const ConsistencyView& view1 = views.at(pair.image_id1);
  const ConsistencyView& view2 = views.at(pair.image_id2);
  std::vector<TrivediCorrespondence> correspondences;
  std::vector<FeatureMatch> used;
  std::vector<Eigen::Vector2d> points1, points2;
  for (size_t k = 0; k < pair.inlier_matches.size(); ++k) {
    const InlierPoints inlier = GetInlierPoints(views, pair, k);
    const TrivediCorrespondence c =
        inlier.covariance1_px == nullptr
            ? MakeTrivediCorrespondence(
                  view1.camera, view2.camera, inlier.point1_px, inlier.point2_px, pair.trivedi)
            : MakeTrivediCorrespondence(view1.camera,
                                        view2.camera,
                                        inlier.point1_px,
                                        inlier.point2_px,
                                        *inlier.covariance1_px,
                                        *inlier.covariance2_px);
    if (!c.x1.allFinite() || !c.x2.allFinite() || !c.cov1.allFinite() || !c.cov2.allFinite() ||
        c.cov1.determinant() <= 0 || c.cov2.determinant() <= 0) {
      continue;
    }
    correspondences.push_back(c);
    used.push_back(pair.inlier_matches[k]);
    points1.push_back(inlier.point1_px);
    points2.push_back(inlier.point2_px);
  }
  PairData data;
  if (correspondences.size() < 6) return data;
  std::vector<int> indices(correspondences.size());
  std::iota(indices.begin(), indices.end(), 0);
  const auto influence = ComputeTrivediInfluence(correspondences, indices, pair.cam2_from_cam1);
  Eigen::Matrix3d a_priori = Eigen::Matrix3d::Zero();
  for (size_t k = 0; k < used.size(); ++k) {
    const Eigen::Matrix2d l1 = correspondences[k].cov1.llt().matrixL();
    const Eigen::Matrix2d l2 = correspondences[k].cov2.llt().matrixL();
    CornerInfluence corner1{used[k].point2D_idx1, influence[k].point1.topRows<3>() * l1};
    CornerInfluence corner2{used[k].point2D_idx2, influence[k].point2.topRows<3>() * l2};
    a_priori += corner1.rotation * corner1.rotation.transpose() +
                corner2.rotation * corner2.rotation.transpose();
    data.side1.push_back(corner1);
    data.side2.push_back(corner2);
  }
  if (!a_priori.allFinite() || a_priori.trace() <= 0) return data;
  // The intrinsics' part of the judged covariance, and each camera's influence for the cross terms.
  Eigen::Matrix3d intrinsics = Eigen::Matrix3d::Zero();
  if (view1.params_covariance.size() > 0 || view2.params_covariance.size() > 0) {
    const IntrinsicsPoseJacobian jacobian = ComputeIntrinsicsPoseJacobian(
        view1.camera, view2.camera, points1, points2, correspondences, pair.cam2_from_cam1);
    const auto add = [&](const ConsistencyView& view, const Matrix5Xd& g) {
      if (view.params_covariance.size() == 0) return;
      CameraInfluence& camera = data.cameras[view.camera.camera_id];
      if (camera.rotation.size() == 0) {
        camera.rotation = g.topRows<3>();
        camera.params_covariance = view.params_covariance;
      } else {
        camera.rotation += g.topRows<3>();  // both images of one camera
      }
    };
    add(view1, jacobian.camera1);
    add(view2, jacobian.camera2);
    for (const auto& [unused, camera] : data.cameras) {
      intrinsics += camera.rotation * camera.params_covariance * camera.rotation.transpose();
    }
  }
  const auto by_keypoint = [](const CornerInfluence& a, const CornerInfluence& b) {
    return a.keypoint < b.keypoint;
  };
  std::sort(data.side1.begin(), data.side1.end(), by_keypoint);
  std::sort(data.side2.begin(), data.side2.end(), by_keypoint);
  data.scale = (pair.covariance.topLeftCorner<3, 3>() - intrinsics).trace() / a_priori.trace();
  data.has_influence = std::isfinite(data.scale) && data.scale > 0;
  return data;
}

// sum over the corners both lists hold of W_a W_b^T, and how many they share.
Eigen::Matrix3d SharedCornerCovariance(const std::vector<CornerInfluence>& a,
                                       const std::vector<CornerInfluence>& b,
                                       int* num_shared) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (ia->keypoint < ib->keypoint) {
      ++ia;
    } else if (ib->keypoint < ia->keypoint) {
      ++ib;
    } else {
      sum.noalias() += ia->rotation * ib->rotation.transpose();
      ++*num_shared;
      ++ia;
      ++ib;
    }
  }
  return sum;
}

double Distance2(const Eigen::VectorXd& error, const Eigen::MatrixXd& covariance) {
  const Eigen::LLT<Eigen::MatrixXd> llt(covariance);
  if (llt.info() != Eigen::Success || !covariance.allFinite()) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return error.dot(llt.solve(error));
}

// The inverse of a loop's covariance, NaN when it is not positive definite (the distance is then
// NaN and the loop left out).
Eigen::Matrix3d Information(const Eigen::Matrix3d& covariance) {
  const Eigen::LLT<Eigen::Matrix3d> llt(covariance);
  if (llt.info() != Eigen::Success || !covariance.allFinite()) {
    return Eigen::Matrix3d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  return llt.solve(Eigen::Matrix3d::Identity());
}

// The triplets (i < j < k) whose three pairs are all in `index`.
std::vector<std::array<size_t, 3>> FindTriplets(
    const std::map<std::pair<image_t, image_t>, size_t>& index) {
  std::map<image_t, std::vector<image_t>> neighbours;  // larger ids only, sorted
  for (const auto& [ids, unused] : index) neighbours[ids.first].push_back(ids.second);
  std::vector<std::array<size_t, 3>> triplets;
  for (auto& [i, list] : neighbours) {
    std::sort(list.begin(), list.end());
    for (size_t a = 0; a < list.size(); ++a) {
      for (size_t b = a + 1; b < list.size(); ++b) {
        const auto jk = index.find({list[a], list[b]});
        if (jk == index.end()) continue;
        triplets.push_back({index.at({i, list[a]}), jk->second, index.at({i, list[b]})});
      }
    }
  }
  return triplets;
}

// E - V + C of the graph of the pairs used by the triplets: its number of independent loops.
int NumIndependentLoops(const std::vector<ConsistencyPair>& pairs,
                        const std::vector<std::array<size_t, 3>>& triplets) {
  std::set<size_t> edges;
  for (const auto& triplet : triplets) edges.insert(triplet.begin(), triplet.end());
  std::map<image_t, image_t> parent;
  const std::function<image_t(image_t)> find = [&](image_t x) {
    while (parent.at(x) != x) x = parent[x] = parent.at(parent.at(x));
    return x;
  };
  for (const size_t e : edges) {
    parent.emplace(pairs[e].image_id1, pairs[e].image_id1);
    parent.emplace(pairs[e].image_id2, pairs[e].image_id2);
  }
  int components = static_cast<int>(parent.size());
  for (const size_t e : edges) {
    const image_t a = find(pairs[e].image_id1);
    const image_t b = find(pairs[e].image_id2);
    if (a != b) {
      parent[a] = b;
      --components;
    }
  }
  return static_cast<int>(edges.size()) - static_cast<int>(parent.size()) + components;
}

// How a triplet's loop error depends on its pairs' rotation errors, dr = sum_x m[x] dtheta_x, and
// the inverses of the loop's covariance with and without the shared corners' correlation.
struct TripletLinearization {
  Eigen::Matrix3d m[3];
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d information_independent = Eigen::Matrix3d::Zero();
  // The loop's covariance in parts, for pair covariances scaled by s_x (cross-covariances by
  // sqrt(s_x s_y), as the check scales them): sum_x s_x own[x] + sum_{x<y} sqrt(s_x s_y)
  // cross[x + y - 1] (term and transpose; zero when the pairs are taken as independent), and each
  // pair's number of inliers.
  Eigen::Matrix3d own[3];
  Eigen::Matrix3d cross[3];
  double num_inliers[3] = {0, 0, 0};
};

// Cov(dtheta_p, dtheta_q) of two pairs: the judged covariance for p = q; otherwise the shared
// corners' term when they share an image (and correlated) plus the shared cameras' term.
Eigen::Matrix3d PairCrossCovariance(const std::vector<ConsistencyPair>& pairs,
                                    const std::vector<PairData>& data,
                                    size_t p,
                                    size_t q,
                                    bool correlated,
                                    int* num_shared) {
  if (p == q) return pairs[p].covariance.topLeftCorner<3, 3>();
  Eigen::Matrix3d cameras = Eigen::Matrix3d::Zero();
  for (const auto& [camera_id, camera] : data[p].cameras) {
    const auto other = data[q].cameras.find(camera_id);
    if (other == data[q].cameras.end()) continue;
    cameras += camera.rotation * camera.params_covariance * other->second.rotation.transpose();
  }
  if (!correlated || !data[p].has_influence || !data[q].has_influence) return cameras;
  const ConsistencyPair& a = pairs[p];
  const ConsistencyPair& b = pairs[q];
  const auto side = [](const PairData& d, const ConsistencyPair& pair, image_t image) {
    return image == pair.image_id1 ? &d.side1 : &d.side2;
  };
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const image_t image : {a.image_id1, a.image_id2}) {
    if (image != b.image_id1 && image != b.image_id2) continue;
    sum += SharedCornerCovariance(*side(data[p], a, image), *side(data[q], b, image), num_shared);
  }
  return std::sqrt(data[p].scale * data[q].scale) * sum + cameras;
}

// PairCrossCovariance cached, for p <= q.
Eigen::Matrix3d CachedPairCrossCovariance(
    const std::vector<ConsistencyPair>& pairs,
    const std::vector<PairData>& data,
    std::map<std::pair<size_t, size_t>, Eigen::Matrix3d>& cache,
    size_t p,
    size_t q,
    bool correlated) {
  const auto [it, inserted] = cache.try_emplace({p, q});
  if (inserted) {
    int num_shared = 0;
    it->second = PairCrossCovariance(pairs, data, p, q, correlated, &num_shared);
  }
  return it->second;
}

// The number of independent chi-square(3) variables whose mean scatters as the triplets' mean
// does, for Gaussian errors: T / (1 + (T - 1) rho), rho the mean correlation of two triplets' d^2,
//   Cov(d_s^2, d_t^2) = 2 tr(I_s C_st I_t C_st^T),  C_st = sum_xy m_s[x] Cov(dtheta, dtheta')
//   m_t[y]^T
// (I the loops' information, Var(d^2) = 6). Triplets share pairs and corners, so their d^2 are far
// from independent; rho is estimated on a random sample of at most kMaxSampledTriplets triplets.
// Over the triplets `which` (indices into triplets and linearizations).
constexpr int kMaxSampledTriplets = 300;

double EffectiveNumberOfTriplets(const std::vector<ConsistencyPair>& pairs,
                                 const std::vector<PairData>& data,
                                 const std::vector<std::array<size_t, 3>>& triplets,
                                 const std::vector<TripletLinearization>& linearizations,
                                 const std::vector<size_t>& which,
                                 bool correlated,
                                 uint64_t seed) {
  const size_t count = which.size();
  if (count < 2) return static_cast<double>(count);
  std::vector<size_t> sample = which;
  if (count > static_cast<size_t>(kMaxSampledTriplets)) {
    std::mt19937_64 rng(seed);
    std::shuffle(sample.begin(), sample.end(), rng);
    sample.resize(kMaxSampledTriplets);
  }
  std::map<std::pair<size_t, size_t>, Eigen::Matrix3d> cache;
  const auto cross = [&](size_t p, size_t q) -> Eigen::Matrix3d {
    if (p > q) return CachedPairCrossCovariance(pairs, data, cache, q, p, correlated).transpose();
    return CachedPairCrossCovariance(pairs, data, cache, p, q, correlated);
  };
  const auto images = [&](size_t t) {
    return std::array<image_t, 3>{pairs[triplets[t][0]].image_id1,
                                  pairs[triplets[t][0]].image_id2,
                                  pairs[triplets[t][1]].image_id2};
  };
  double correlation_sum = 0;
  for (size_t a = 0; a < sample.size(); ++a) {
    const size_t s = sample[a];
    const auto images_s = images(s);
    for (size_t b = a + 1; b < sample.size(); ++b) {
      const size_t t = sample[b];
      const auto images_t = images(t);
      const bool share = std::any_of(images_s.begin(), images_s.end(), [&](image_t image) {
        return std::find(images_t.begin(), images_t.end(), image) != images_t.end();
      });
      if (!share) continue;
      Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
      for (int x = 0; x < 3; ++x) {
        for (int y = 0; y < 3; ++y) {
          c += linearizations[s].m[x] * cross(triplets[s][x], triplets[t][y]) *
               linearizations[t].m[y].transpose();
        }
      }
      const Eigen::Matrix3d& info_s =
          correlated ? linearizations[s].information : linearizations[s].information_independent;
      const Eigen::Matrix3d& info_t =
          correlated ? linearizations[t].information : linearizations[t].information_independent;
      if (!info_s.allFinite() || !info_t.allFinite() || !c.allFinite()) continue;
      // Both orders (s, t) and (t, s): 2 * Cov(d_s^2, d_t^2) / Var(d^2).
      correlation_sum += 2 * (2 * (info_s * c * info_t * c.transpose()).trace()) / 6;
    }
  }
  const double n = static_cast<double>(sample.size());
  const double rho = correlation_sum / (n * (n - 1));
  const double effective = count / (1 + (count - 1) * rho);
  // A degenerate loop (no finite information) leaves the count as it is.
  if (!std::isfinite(effective)) return static_cast<double>(count);
  return std::clamp(effective, 1.0, static_cast<double>(count));
}

// The loop's covariance with its pairs' covariances scaled by scale[x] (their cross-covariances
// by the root of the two scales, as the check takes a scaled covariance to).
Eigen::Matrix3d ScaledLoopCovariance(const TripletLinearization& l,
                                     const double scale[3],
                                     bool correlated) {
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (int x = 0; x < 3; ++x) covariance += scale[x] * l.own[x];
  if (correlated) {
    for (int x = 0; x < 3; ++x) {
      for (int y = x + 1; y < 3; ++y) {
        covariance += std::sqrt(scale[x] * scale[y]) * l.cross[x + y - 1];
      }
    }
  }
  return covariance;
}

// The factor on each loop outlier's covariance (outliers: pair indices in the order found) that
// brings the mean d^2 of its loops to 3, the other pairs as judged and the outliers found before it
// at their factors. Its loops: those whose other two pairs are not outliers still to come, if it
// has any, else all of them. 1 where they are consistent already, at most 1e12.
std::vector<double> LoopOutlierFactors(const std::vector<std::array<size_t, 3>>& triplets,
                                       const std::vector<TripletCheck>& checks,
                                       const std::vector<TripletLinearization>& linearizations,
                                       const std::vector<size_t>& outliers,
                                       bool correlated) {
  std::map<size_t, double> factor;  // the outliers resolved so far
  std::vector<double> factors;
  for (size_t o = 0; o < outliers.size(); ++o) {
    const size_t pair = outliers[o];
    const auto pending = [&](size_t p) {
      return std::find(outliers.begin() + o + 1, outliers.end(), p) != outliers.end();
    };
    std::vector<size_t> all, clean;
    for (size_t t = 0; t < triplets.size(); ++t) {
      const auto& triplet = triplets[t];
      if (std::find(triplet.begin(), triplet.end(), pair) == triplet.end()) continue;
      all.push_back(t);
      if (std::none_of(triplet.begin(), triplet.end(), pending)) clean.push_back(t);
    }
    const std::vector<size_t>& used = clean.empty() ? all : clean;
    const auto mean_distance2 = [&](double s) {
      double sum = 0;
      int count = 0;
      for (const size_t t : used) {
        double scale[3];
        for (int x = 0; x < 3; ++x) {
          const size_t p = triplets[t][x];
          scale[x] = p == pair ? s : factor.count(p) ? factor.at(p) : 1.0;
        }
        const Eigen::LLT<Eigen::Matrix3d> llt(
            ScaledLoopCovariance(linearizations[t], scale, correlated));
        if (llt.info() != Eigen::Success) continue;
        const Eigen::Vector3d& loop = checks[t].loop_rad;
        const double d2 = loop.dot(llt.solve(loop));
        if (!std::isfinite(d2)) continue;
        sum += d2;
        ++count;
      }
      return count > 0 ? sum / count : 0.0;
    };
    // Bisection on log10 s in [0, 12].
    double low = 0, high = 12;
    if (mean_distance2(1) <= 3) {
      high = 0;
    } else if (mean_distance2(1e12) > 3) {
      low = 12;
    } else {
      for (int iteration = 0; iteration < 50; ++iteration) {
        const double mid = (low + high) / 2;
        (mean_distance2(std::pow(10.0, mid)) > 3 ? low : high) = mid;
      }
    }
    factor[pair] = std::pow(10.0, (low + high) / 2);
    factors.push_back(factor[pair]);
  }
  return factors;
}

// The correlation of a pair's correspondences that the loops call for (see
// CorrespondenceCorrelationFit): the profile likelihood of Gaussian loop errors,
//   r_t ~ N(0, k C_t(rho)),  k = mean_t r_t^T C_t(rho)^-1 r_t / 3,
//   -2 log L = 3 T log k + sum_t log det C_t(rho) + const,
// C_t(rho) the loop's covariance with each pair's scaled by 1 + (N_x - 1) rho (its
// cross-covariances by the root of the two scales: the correlated part of the error grows with
// the pair's, as the check takes a scaled covariance to),
// minimised over rho on a logarithmic grid, then by golden section between the grid's neighbours;
// rho is kept only where the likelihood ratio says so at the 1 % level.
CorrespondenceCorrelationFit FitCorrespondenceCorrelation(
    const std::vector<Eigen::Vector3d>& loops,
    const std::vector<const TripletLinearization*>& linearizations,
    bool correlated) {
  const auto evaluate = [&](double rho, double* k) {
    double sum = 0, log_det = 0;
    int count = 0;
    for (size_t t = 0; t < loops.size(); ++t) {
      const TripletLinearization& l = *linearizations[t];
      double scale[3];
      for (int x = 0; x < 3; ++x) scale[x] = 1 + rho * std::max(0.0, l.num_inliers[x] - 1);
      const Eigen::LLT<Eigen::Matrix3d> llt(ScaledLoopCovariance(l, scale, correlated));
      if (llt.info() != Eigen::Success) continue;
      const double d2 = loops[t].dot(llt.solve(loops[t]));
      if (!std::isfinite(d2)) continue;
      sum += d2;
      log_det += 2 * llt.matrixLLT().diagonal().array().log().sum();
      ++count;
    }
    *k = count > 0 ? sum / (3 * count) : 0;
    return count > 0 && *k > 0 ? 3 * count * std::log(*k) + log_det
                               : std::numeric_limits<double>::infinity();
  };
  std::vector<double> grid = {0};
  for (int e = -60; e <= 0; ++e) grid.push_back(std::pow(10.0, e / 10.0));
  std::vector<double> cost(grid.size()), k(grid.size());
  for (size_t g = 0; g < grid.size(); ++g) cost[g] = evaluate(grid[g], &k[g]);
  const size_t best = std::min_element(cost.begin(), cost.end()) - cost.begin();
  CorrespondenceCorrelationFit fit;
  fit.rho = grid[best];
  double cost_rho = cost[best], k_rho = k[best];
  if (best > 0 && best + 1 < grid.size()) {
    // Golden section between the grid's neighbours, one new point per step.
    double low = grid[best - 1], high = grid[best + 1];
    const double golden = (std::sqrt(5.0) - 1) / 2;
    double a = high - golden * (high - low), b = low + golden * (high - low);
    double k_a = 0, k_b = 0;
    double cost_a = evaluate(a, &k_a), cost_b = evaluate(b, &k_b);
    for (int iteration = 0; iteration < 40; ++iteration) {
      if (cost_a < cost_b) {
        high = b;
        b = a, cost_b = cost_a, k_b = k_a;
        a = high - golden * (high - low);
        cost_a = evaluate(a, &k_a);
      } else {
        low = a;
        a = b, cost_a = cost_b, k_a = k_b;
        b = low + golden * (high - low);
        cost_b = evaluate(b, &k_b);
      }
    }
    if (std::min(cost_a, cost_b) < cost_rho) {
      const bool take_a = cost_a < cost_b;
      fit.rho = take_a ? a : b;
      cost_rho = take_a ? cost_a : cost_b;
      k_rho = take_a ? k_a : k_b;
    }
  }
  fit.variance_factor = k[0];
  fit.log_likelihood_ratio = (cost[0] - cost_rho) / 2;
  // rho only where the loops call for it at the 1 % level (Wilks: 2 log LR ~ chi-square(1)).
  if (fit.log_likelihood_ratio >= ChiSquareQuantile(0.99, 1) / 2) {
    fit.variance_factor = k_rho;
  } else {
    fit.rho = 0;
  }
  return fit;
}

TripletCheck CheckTriplet(const std::vector<ConsistencyPair>& pairs,
                          const std::vector<PairData>& data,
                          const std::array<size_t, 3>& triplet,
                          bool correlated,
                          TripletLinearization* linearization) {
  const ConsistencyPair& ij = pairs[triplet[0]];
  const ConsistencyPair& jk = pairs[triplet[1]];
  const ConsistencyPair& ik = pairs[triplet[2]];
  TripletCheck check;
  check.image_id1 = ij.image_id1;
  check.image_id2 = ij.image_id2;
  check.image_id3 = jk.image_id2;
  const Eigen::Matrix3d r_ij = ij.cam2_from_cam1.rotation.toRotationMatrix();
  const Eigen::Matrix3d r_jk = jk.cam2_from_cam1.rotation.toRotationMatrix();
  const Eigen::Matrix3d r_ik = ik.cam2_from_cam1.rotation.toRotationMatrix();
  const Eigen::Matrix3d loop = r_jk * r_ij * r_ik.transpose();
  check.loop_rad = RotationLog(loop);
  check.loop_deg = check.loop_rad.norm() * kDegrees;
  // dr = Jl^-1(r) (R_jk a + b - L c), Jl^-1(r) = Jr^-1(-r).
  const Eigen::Matrix3d jl_inverse = RotationRightJacobianInverse(-check.loop_rad);
  Eigen::Matrix3d* m = linearization->m;
  m[0] = jl_inverse * r_jk;
  m[1] = jl_inverse;
  m[2] = -jl_inverse * loop;
  Eigen::Matrix3d independent = Eigen::Matrix3d::Zero();
  for (int x = 0; x < 3; ++x) {
    linearization->own[x] =
        m[x] * pairs[triplet[x]].covariance.topLeftCorner<3, 3>() * m[x].transpose();
    linearization->num_inliers[x] = static_cast<double>(pairs[triplet[x]].inlier_matches.size());
    independent += linearization->own[x];
  }
  Eigen::Matrix3d covariance = independent;
  for (int x = 0; x < 3; ++x) {
    for (int y = x + 1; y < 3; ++y) {
      const Eigen::Matrix3d term =
          m[x] *
          PairCrossCovariance(
              pairs, data, triplet[x], triplet[y], correlated, &check.num_shared_corners) *
          m[y].transpose();
      linearization->cross[x + y - 1] = term + term.transpose();
      covariance += linearization->cross[x + y - 1];
    }
  }
  linearization->information = Information(covariance);
  linearization->information_independent = Information(independent);
  check.distance2 = check.loop_rad.dot(linearization->information * check.loop_rad);
  check.distance2_independent =
      check.loop_rad.dot(linearization->information_independent * check.loop_rad);
  check.loop_std_deg = std::sqrt(std::max(covariance.trace(), 0.0)) * kDegrees;
  return check;
}

// CheckTriplet for every triplet, with the pairs' data that they use (*data, one per pair, empty
// for the others) and their linearizations.
std::vector<TripletCheck> CheckTriplets(const std::map<image_t, ConsistencyView>& views,
                                        const std::vector<ConsistencyPair>& pairs,
                                        const std::vector<std::array<size_t, 3>>& triplets,
                                        const ConsistencyCheckOptions& options,
                                        const StageProgressCallback& progress,
                                        std::vector<PairData>* data,
                                        std::vector<TripletLinearization>* linearizations) {
  data->assign(pairs.size(), PairData());
  std::vector<char> used(pairs.size(), 0);
  for (const auto& triplet : triplets) {
    for (const size_t p : triplet) used[p] = 1;
  }
  ParallelFor(
      pairs.size(),
      options.num_threads,
      [&](size_t p) {
        if (used[p]) (*data)[p] = ComputePairData(views, pairs[p]);
      },
      StageProgress(progress, "corner influence"));
  std::vector<TripletCheck> checks(triplets.size());
  linearizations->assign(triplets.size(), TripletLinearization());
  ParallelFor(
      triplets.size(),
      options.num_threads,
      [&](size_t t) {
        checks[t] = CheckTriplet(
            pairs, *data, triplets[t], options.shared_corner_correlation, &(*linearizations)[t]);
      },
      StageProgress(progress, "triplets"));
  return checks;
}

SplitHalfCheck CheckSplitHalves(const std::map<image_t, ConsistencyView>& views,
                                const ConsistencyPair& pair,
                                const ConsistencyCheckOptions& options,
                                HalvesSplit split,
                                double covariance_scale) {
  SplitHalfCheck check;
  check.split = split;
  check.covariance_scale = covariance_scale;
  check.image_id1 = pair.image_id1;
  check.image_id2 = pair.image_id2;
  check.num_inliers = static_cast<int>(pair.inlier_matches.size());
  const ConsistencyView& view1 = views.at(pair.image_id1);
  const ConsistencyView& view2 = views.at(pair.image_id2);
  std::vector<size_t> order(pair.inlier_matches.size());
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(options.random_seed ^
                      (ImagePairToPairId(pair.image_id1, pair.image_id2) * 0x9E3779B97F4A7C15ULL));
  std::shuffle(order.begin(), order.end(), rng);
  if (split != HalvesSplit::kRandom) {
    // Halves on either side of the median x (or y) of image 1's points.
    const int axis = split == HalvesSplit::kLeftRight ? 0 : 1;
    std::vector<double> coordinate(order.size());
    for (size_t k = 0; k < order.size(); ++k) {
      coordinate[k] = GetInlierPoints(views, pair, k).point1_px[axis];
    }
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return coordinate[a] < coordinate[b];
    });
  }
  RelativePoseOptions pose_options = options.split_pose;
  pose_options.trivedi = pair.trivedi;
  pose_options.prior_cam2_from_cam1 = pair.cam2_from_cam1;
  pose_options.ransac.random_seed = rng();
  // A half holds inliers of one pose only: no second motion to look for.
  pose_options.detect_multiple_motions = false;
  RelativePoseResult halves[2];
  for (int h = 0; h < 2; ++h) {
    std::vector<Eigen::Vector2d> x1, x2;
    std::vector<Eigen::Matrix2d> covariances1, covariances2;
    for (size_t k = h * order.size() / 2; k < (h + 1) * order.size() / 2; ++k) {
      const InlierPoints inlier = GetInlierPoints(views, pair, order[k]);
      x1.push_back(inlier.point1_px);
      x2.push_back(inlier.point2_px);
      if (inlier.covariance1_px != nullptr) {
        covariances1.push_back(*inlier.covariance1_px);
        covariances2.push_back(*inlier.covariance2_px);
      }
    }
    halves[h] = EstimateRelativePose(
        view1.camera, view2.camera, x1, x2, covariances1, covariances2, pose_options);
    if (halves[h].status != RelativePoseStatus::kSuccess) {
      check.message = "half " + std::to_string(h + 1) + ": " +
                      RelativePoseStatusToString(halves[h].status) + " (" + halves[h].message + ")";
      return check;
    }
  }
  const Rigid3d& pose_b = halves[1].cam2_from_cam1;
  const Vector5d difference = RelativePoseMinus(halves[0].cam2_from_cam1, pose_b);
  const Matrix5d covariance =
      covariance_scale * (ProjectTangentCovariance(halves[0].covariance, pose_b.translation) +
                          ProjectTangentCovariance(halves[1].covariance, pose_b.translation));
  check.success = true;
  check.rotation_diff_deg = difference.head<3>().norm() * kDegrees;
  check.translation_diff_deg =
      std::acos(
          std::clamp(halves[0].cam2_from_cam1.translation.dot(pose_b.translation), -1.0, 1.0)) *
      kDegrees;
  check.distance2 = Distance2(difference, covariance);
  return check;
}

}  // namespace

bool ConsistencyCheckOptions::Check() const {
  CHECK_OPTION_GT(max_triplets, 0);
  CHECK_OPTION_GE(min_split_inliers, 2 * split_pose.min_num_inliers);
  CHECK_OPTION_GT(gate_probability, 0.0);
  CHECK_OPTION_LT(gate_probability, 1.0);
  CHECK_OPTION_GT(interval_probability, 0.0);
  CHECK_OPTION_LT(interval_probability, 1.0);
  CHECK_OPTION_GE(loop_outlier_probability, 0.0);
  CHECK_OPTION_LT(loop_outlier_probability, 1.0);
  CHECK_OPTION_GE(min_loop_outlier_triplets, 1);
  return split_pose.Check();
}

std::vector<LoopOutlier> FindLoopOutliers(const std::vector<std::array<size_t, 3>>& triplets,
                                          const std::vector<double>& distance2,
                                          double threshold) {
  THROW_CHECK_EQ(triplets.size(), distance2.size());
  size_t num_pairs = 0;
  for (const auto& triplet : triplets) {
    for (const size_t p : triplet) num_pairs = std::max(num_pairs, p + 1);
  }
  std::vector<char> counted(triplets.size(), 1);
  std::vector<LoopOutlier> outliers;
  while (true) {
    std::vector<int> loops(num_pairs, 0), failed(num_pairs, 0);
    for (size_t t = 0; t < triplets.size(); ++t) {
      if (!counted[t]) continue;
      for (const size_t p : triplets[t]) {
        ++loops[p];
        failed[p] += distance2[t] > threshold;
      }
    }
    std::optional<size_t> worst;
    for (size_t p = 0; p < num_pairs; ++p) {
      if (failed[p] < 2 || 2 * failed[p] <= loops[p]) continue;
      // failed / loops compared without division: f_p l_w > f_w l_p.
      if (!worst || failed[p] > failed[*worst] ||
          (failed[p] == failed[*worst] && failed[p] * loops[*worst] > failed[*worst] * loops[p])) {
        worst = p;
      }
    }
    if (!worst) break;
    LoopOutlier outlier;
    outlier.pair = *worst;
    outlier.num_loops = loops[*worst];
    outlier.num_failed = failed[*worst];
    outliers.push_back(outlier);
    for (size_t t = 0; t < triplets.size(); ++t) {
      if (std::find(triplets[t].begin(), triplets[t].end(), *worst) != triplets[t].end()) {
        counted[t] = 0;
      }
    }
  }
  return outliers;
}

std::string HalvesSplitToString(HalvesSplit split) {
  switch (split) {
    case HalvesSplit::kRandom:
      return "random";
    case HalvesSplit::kLeftRight:
      return "left_right";
    case HalvesSplit::kTopBottom:
      return "top_bottom";
  }
  return "unknown";
}

std::string ConsistencyVerdictToString(ConsistencyVerdict verdict) {
  switch (verdict) {
    case ConsistencyVerdict::kNotJudged:
      return "not_judged";
    case ConsistencyVerdict::kConsistent:
      return "consistent";
    case ConsistencyVerdict::kOverconfident:
      return "overconfident";
    case ConsistencyVerdict::kConservative:
      return "conservative";
  }
  return "unknown";
}

ChiSquareTestSummary SummarizeChiSquareTest(const std::vector<double>& distance2,
                                            double dof,
                                            double num_independent,
                                            double gate_probability,
                                            double interval_probability) {
  ChiSquareTestSummary summary;
  summary.dof = dof;
  summary.gate = ChiSquareQuantile(gate_probability, dof);
  summary.interval_probability = interval_probability;
  std::vector<double> values;
  for (const double value : distance2) {
    if (std::isfinite(value)) values.push_back(value);
  }
  summary.count = static_cast<int>(values.size());
  if (values.empty()) return summary;
  summary.num_independent =
      std::isfinite(num_independent)
          ? std::clamp(num_independent, 1.0, static_cast<double>(summary.count))
          : static_cast<double>(summary.count);
  summary.mean = std::accumulate(values.begin(), values.end(), 0.0) / values.size();
  summary.median = Quantile(values, 0.5);
  summary.fraction_inside_gate =
      static_cast<double>(std::count_if(
          values.begin(), values.end(), [&](double value) { return value <= summary.gate; })) /
      values.size();
  const MeanInterval interval =
      ChiSquareMeanInterval(dof, summary.num_independent, interval_probability);
  summary.mean_low = interval.low;
  summary.mean_high = interval.high;
  summary.variance_factor = summary.mean / dof;
  summary.variance_factor_median = summary.median / ChiSquareQuantile(0.5, dof);
  summary.verdict = summary.mean > interval.high  ? ConsistencyVerdict::kOverconfident
                    : summary.mean < interval.low ? ConsistencyVerdict::kConservative
                                                  : ConsistencyVerdict::kConsistent;
  return summary;
}

ConsistencyReport CheckConsistency(const std::map<image_t, ConsistencyView>& views,
                                   const std::vector<ConsistencyPair>& pairs,
                                   const ConsistencyCheckOptions& options,
                                   const StageProgressCallback& progress) {
  THROW_CHECK(options.Check());
  std::map<std::pair<image_t, image_t>, size_t> index;
  for (size_t p = 0; p < pairs.size(); ++p) {
    const ConsistencyPair& pair = pairs[p];
    THROW_CHECK_LT(pair.image_id1, pair.image_id2);
    THROW_CHECK(views.count(pair.image_id1) && views.count(pair.image_id2));
    THROW_CHECK(index.emplace(std::make_pair(pair.image_id1, pair.image_id2), p).second);
    const size_t n1 = views.at(pair.image_id1).keypoints.size();
    const size_t n2 = views.at(pair.image_id2).keypoints.size();
    for (const FeatureMatch& match : pair.inlier_matches) {
      THROW_CHECK_LT(match.point2D_idx1, n1);
      THROW_CHECK_LT(match.point2D_idx2, n2);
    }
    if (!pair.points1_px.empty()) {
      for (const size_t size : {pair.points1_px.size(),
                                pair.points2_px.size(),
                                pair.covariances1_px.size(),
                                pair.covariances2_px.size()}) {
        THROW_CHECK_EQ(size, pair.inlier_matches.size());
      }
    }
  }
  ConsistencyReport report;
  if (options.check_split_halves) {
    std::vector<size_t> splittable;
    for (size_t p = 0; p < pairs.size(); ++p) {
      if (static_cast<int>(pairs[p].inlier_matches.size()) >= options.min_split_inliers) {
        splittable.push_back(p);
      }
    }
    report.split_halves.resize(splittable.size());
    report.spatial_halves.resize(2 * splittable.size());
    // The empirical floor of each pair, for its spatial halves (see the header).
    std::vector<double> floors(splittable.size(), 1.0);
    ParallelFor(splittable.size(), options.num_threads, [&](size_t s) {
      const ConsistencyPair& pair = pairs[splittable[s]];
      if (pair.trivedi.covariance_scaling != CovarianceScaling::kEmpirical) return;
      const PairData data = ComputePairData(views, pair);
      if (data.has_influence) {
        floors[s] = std::max(1.0, data.scale / std::max(1.0, pair.variance_factor));
      }
    });
    ParallelFor(
        3 * splittable.size(),
        options.num_threads,
        [&](size_t k) {
          const ConsistencyPair& pair = pairs[splittable[k / 3]];
          if (k % 3 == 0) {
            report.split_halves[k / 3] =
                CheckSplitHalves(views, pair, options, HalvesSplit::kRandom, 1.0);
          } else {
            report.spatial_halves[2 * (k / 3) + k % 3 - 1] =
                CheckSplitHalves(views,
                                 pair,
                                 options,
                                 k % 3 == 1 ? HalvesSplit::kLeftRight : HalvesSplit::kTopBottom,
                                 floors[k / 3]);
          }
        },
        StageProgress(progress, "split halves"));
    const auto summarize = [&](const std::vector<SplitHalfCheck>& checks) {
      std::vector<double> distance2;
      for (const auto& check : checks) {
        if (check.success) distance2.push_back(check.distance2);
      }
      return SummarizeChiSquareTest(distance2,
                                    5,
                                    static_cast<double>(distance2.size()),
                                    options.gate_probability,
                                    options.interval_probability);
    };
    report.split_summary = summarize(report.split_halves);
    report.spatial_summary = summarize(report.spatial_halves);
  }

  if (options.check_triplets) {
    std::vector<std::array<size_t, 3>> triplets = FindTriplets(index);
    report.num_triplets_found = static_cast<int>(triplets.size());
    if (static_cast<int>(triplets.size()) > options.max_triplets) {
      std::mt19937_64 rng(options.random_seed);
      std::shuffle(triplets.begin(), triplets.end(), rng);
      triplets.resize(options.max_triplets);
      std::sort(triplets.begin(), triplets.end());
    }
    std::vector<PairData> data;
    std::vector<TripletLinearization> linearizations;
    report.triplets =
        CheckTriplets(views, pairs, triplets, options, progress, &data, &linearizations);
    // At most the number of independent loops of the graph, at most what the triplets' mutual
    // correlation leaves.
    const auto effective = [&](const std::vector<size_t>& which, bool correlated) {
      std::vector<std::array<size_t, 3>> some;
      for (const size_t t : which) some.push_back(triplets[t]);
      return std::min(
          static_cast<double>(NumIndependentLoops(pairs, some)),
          EffectiveNumberOfTriplets(
              pairs, data, triplets, linearizations, which, correlated, options.random_seed));
    };
    std::vector<size_t> all(triplets.size());
    std::iota(all.begin(), all.end(), 0);
    std::vector<double> distance2, distance2_independent;
    for (const auto& check : report.triplets) {
      distance2.push_back(check.distance2);
      distance2_independent.push_back(check.distance2_independent);
    }
    report.triplet_summary =
        SummarizeChiSquareTest(distance2,
                               3,
                               effective(all, options.shared_corner_correlation),
                               options.gate_probability,
                               options.interval_probability);
    report.triplet_summary_independent = SummarizeChiSquareTest(distance2_independent,
                                                                3,
                                                                effective(all, false),
                                                                options.gate_probability,
                                                                options.interval_probability);
    report.triplet_summary_without_outliers = report.triplet_summary;
    if (options.loop_outlier_probability > 0 &&
        static_cast<int>(triplets.size()) >= options.min_loop_outlier_triplets) {
      report.loop_outlier_threshold = report.triplet_summary.variance_factor_median *
                                      ChiSquareQuantile(options.loop_outlier_probability, 3);
      report.loop_outliers = FindLoopOutliers(triplets, distance2, report.loop_outlier_threshold);
    }
    std::vector<char> outlier(pairs.size(), 0);
    std::vector<size_t> outlier_pairs;
    for (LoopOutlier& entry : report.loop_outliers) {
      entry.image_id1 = pairs[entry.pair].image_id1;
      entry.image_id2 = pairs[entry.pair].image_id2;
      outlier[entry.pair] = 1;
      outlier_pairs.push_back(entry.pair);
    }
    const std::vector<double> outlier_factors =
        LoopOutlierFactors(triplets,
                           report.triplets,
                           linearizations,
                           outlier_pairs,
                           options.shared_corner_correlation);
    for (size_t o = 0; o < outlier_factors.size(); ++o) {
      report.loop_outliers[o].variance_factor = outlier_factors[o];
    }
    const auto through_outlier = [&](size_t t) {
      return outlier[triplets[t][0]] || outlier[triplets[t][1]] || outlier[triplets[t][2]];
    };
    if (!report.loop_outliers.empty()) {
      std::vector<size_t> kept;
      std::vector<double> kept_distance2;
      for (size_t t = 0; t < triplets.size(); ++t) {
        if (through_outlier(t)) continue;
        kept.push_back(t);
        kept_distance2.push_back(distance2[t]);
      }
      report.triplet_summary_without_outliers = SummarizeChiSquareTest(
          kept_distance2,
          3,
          kept.empty() ? 0.0 : effective(kept, options.shared_corner_correlation),
          options.gate_probability,
          options.interval_probability);
    }
    std::vector<Eigen::Vector3d> loops;
    std::vector<const TripletLinearization*> fitted;
    for (size_t t = 0; t < triplets.size(); ++t) {
      if (through_outlier(t)) continue;
      loops.push_back(report.triplets[t].loop_rad);
      fitted.push_back(&linearizations[t]);
    }
    if (static_cast<int>(loops.size()) >= options.min_correlation_triplets) {
      report.correspondence_correlation =
          FitCorrespondenceCorrelation(loops, fitted, options.shared_corner_correlation);
    }
  }

  const ConsistencyVerdict verdicts[3] = {report.triplet_summary_without_outliers.verdict,
                                          report.split_summary.verdict,
                                          report.spatial_summary.verdict};
  const auto any = [&](ConsistencyVerdict verdict) {
    return std::find(std::begin(verdicts), std::end(verdicts), verdict) != std::end(verdicts);
  };
  report.verdict = any(ConsistencyVerdict::kOverconfident)  ? ConsistencyVerdict::kOverconfident
                   : any(ConsistencyVerdict::kConservative) ? ConsistencyVerdict::kConservative
                   : any(ConsistencyVerdict::kConsistent)   ? ConsistencyVerdict::kConsistent
                                                            : ConsistencyVerdict::kNotJudged;
  // The triplets see errors that random halves share; spatial halves see errors that depend on
  // where a point lies in the image, which random halves average and loops may not close on.
  report.suggested_variance_factor =
      std::max(report.triplet_summary_without_outliers.count > 0
                   ? report.triplet_summary_without_outliers.variance_factor
               : report.split_summary.count > 0 ? report.split_summary.variance_factor
                                                : 0.0,
               report.spatial_summary.count > 0 ? report.spatial_summary.variance_factor : 0.0);
  return report;
}

ConsistencyReport ApplyEmpiricalVarianceFactor(const std::map<image_t, ConsistencyView>& views,
                                               const std::vector<EstimatedPair>& pairs,
                                               const TrivediOptions& trivedi,
                                               const ConsistencyCheckOptions& options,
                                               EmpiricalFactors* factors,
                                               const StageProgressCallback& progress) {
  THROW_CHECK(factors != nullptr);
  std::vector<ConsistencyPair> checked;
  std::vector<RelativePoseResult*> scaled;
  for (const EstimatedPair& pair : pairs) {
    if (pair.result->status != RelativePoseStatus::kSuccess) continue;
    THROW_CHECK_EQ(pair.matches->size(), pair.result->inlier_mask.size());
    ConsistencyPair entry;
    entry.image_id1 = pair.image_id1;
    entry.image_id2 = pair.image_id2;
    entry.cam2_from_cam1 = pair.result->cam2_from_cam1;
    entry.covariance = pair.result->covariance;
    entry.trivedi = trivedi;
    entry.trivedi.covariance_scaling = CovarianceScaling::kConservative;
    entry.variance_factor = pair.result->variance_factor;
    for (size_t k = 0; k < pair.matches->size(); ++k) {
      if (!pair.result->inlier_mask[k]) continue;
      const FeatureMatch& match = (*pair.matches)[k];
      entry.inlier_matches.push_back(match);
      if (pair.refined_points2_px != nullptr) {
        entry.points1_px.push_back(views.at(pair.image_id1).keypoints.at(match.point2D_idx1));
        entry.points2_px.push_back(pair.refined_points2_px->at(k));
        entry.covariances1_px.push_back(pair.refined_covariances1_px->at(k));
        entry.covariances2_px.push_back(pair.refined_covariances2_px->at(k));
      }
    }
    checked.push_back(std::move(entry));
    scaled.push_back(pair.result);
  }
  const ConsistencyReport report = CheckConsistency(views, checked, options, progress);
  const ChiSquareTestSummary& random = report.split_summary;
  const bool noise_judged = random.verdict == ConsistencyVerdict::kConservative ||
                            random.verdict == ConsistencyVerdict::kOverconfident;
  factors->noise = noise_judged && random.variance_factor > 0 ? random.variance_factor : 1.0;
  // With a correlation of the correspondences, each pair's floor follows its number of inliers;
  // the spatial halves' factor stays a floor under it.
  const CorrespondenceCorrelationFit& fit = report.correspondence_correlation;
  const bool per_pair = fit.rho > 0;
  factors->common =
      per_pair ? report.spatial_summary.variance_factor : report.suggested_variance_factor;
  // When the spatial halves call for the floor, its excess is an error of the lens model that
  // every pair of these cameras carries alike: it joins the cameras' share, which fusion does not
  // average over pairs. An excess that only loops or random halves see stays each pair's own.
  const bool shared = report.spatial_summary.count > 0 &&
                      report.spatial_summary.variance_factor >= report.suggested_variance_factor;
  for (size_t p = 0; p < scaled.size(); ++p) {
    RelativePoseResult* result = scaled[p];
    const double v = result->variance_factor;
    const double base = std::max(factors->noise, v) / std::max(1.0, v);
    const double pair_floor =
        per_pair
            ? std::max(factors->common,
                       fit.VarianceFactorAt(static_cast<double>(checked[p].inlier_matches.size())))
            : factors->common;
    const Matrix6d own = result->covariance - result->covariance_intrinsics;
    result->covariance += (std::max(base, pair_floor) - 1.0) * own;
    if (shared && pair_floor > base) result->covariance_intrinsics += (pair_floor - base) * own;
    result->variance_factor /= factors->noise;
    result->chi2 /= factors->noise;
  }
  // A loop outlier's own loops measure its error (a wrong pose, or a covariance far too small for
  // it): it is scaled further, until they are consistent with the other pairs as now scaled.
  factors->loop_outliers.clear();
  if (report.loop_outliers.empty()) return report;
  std::map<std::pair<image_t, image_t>, size_t> index;
  for (size_t p = 0; p < checked.size(); ++p) {
    checked[p].covariance = scaled[p]->covariance;
    index[{checked[p].image_id1, checked[p].image_id2}] = p;
  }
  std::vector<size_t> outlier_pairs;
  for (const LoopOutlier& outlier : report.loop_outliers) outlier_pairs.push_back(outlier.pair);
  const auto is_outlier = [&](size_t p) {
    return std::find(outlier_pairs.begin(), outlier_pairs.end(), p) != outlier_pairs.end();
  };
  std::vector<std::array<size_t, 3>> through;
  for (const auto& triplet : FindTriplets(index)) {
    if (std::any_of(triplet.begin(), triplet.end(), is_outlier)) through.push_back(triplet);
  }
  std::vector<PairData> data;
  std::vector<TripletLinearization> linearizations;
  const std::vector<TripletCheck> loops =
      CheckTriplets(views, checked, through, options, progress, &data, &linearizations);
  factors->loop_outliers = LoopOutlierFactors(
      through, loops, linearizations, outlier_pairs, options.shared_corner_correlation);
  for (size_t o = 0; o < outlier_pairs.size(); ++o) {
    RelativePoseResult* result = scaled[outlier_pairs[o]];
    result->covariance +=
        (factors->loop_outliers[o] - 1.0) * (result->covariance - result->covariance_intrinsics);
  }
  return report;
}

}  // namespace varcal
