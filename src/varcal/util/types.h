#pragma once

#include <cstdint>
#include <limits>
#include <utility>

#include <Eigen/Core>

namespace varcal {

// Identifiers as in COLMAP's database (util/types.h there).
using camera_t = uint32_t;
using image_t = uint32_t;
using pair_t = uint64_t;
using point2D_t = uint32_t;

inline constexpr image_t kInvalidImageId = std::numeric_limits<image_t>::max();
// COLMAP's kMaxNumImages: pair_id = kMaxNumImages * min(id1, id2) + max(id1, id2).
inline constexpr uint64_t kMaxNumImages = 2147483647;

using Matrix5d = Eigen::Matrix<double, 5, 5>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector5d = Eigen::Matrix<double, 5, 1>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// A match between feature idx1 of the first image and feature idx2 of the second.
struct FeatureMatch {
  point2D_t point2D_idx1 = 0;
  point2D_t point2D_idx2 = 0;
  bool operator==(const FeatureMatch& other) const {
    return point2D_idx1 == other.point2D_idx1 && point2D_idx2 == other.point2D_idx2;
  }
};

// True when (image_id1, image_id2) is not in COLMAP's canonical order (smaller id first), so the
// pair's data must be swapped or inverted before it is stored.
inline bool ShouldSwapImagePair(image_t image_id1, image_t image_id2) {
  return image_id1 > image_id2;
}

inline pair_t ImagePairToPairId(image_t image_id1, image_t image_id2) {
  if (ShouldSwapImagePair(image_id1, image_id2)) std::swap(image_id1, image_id2);
  return kMaxNumImages * image_id1 + image_id2;
}

// Returns (smaller id, larger id).
inline std::pair<image_t, image_t> PairIdToImagePair(pair_t pair_id) {
  const auto image_id2 = static_cast<image_t>(pair_id % kMaxNumImages);
  const auto image_id1 = static_cast<image_t>((pair_id - image_id2) / kMaxNumImages);
  return {image_id1, image_id2};
}

}  // namespace varcal
