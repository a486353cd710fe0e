#pragma once

// Random vectors drawn in a fixed order, for simulated scenes. In a call such as
// Eigen::Vector3d(n(rng), n(rng), n(rng)), C++ leaves the order of evaluation of the arguments
// unspecified: GCC draws the last one first, clang the first, so one seed gave the two compilers
// two scenes, and the bounds of the seeded tests were set on GCC's. These draw in GCC's order, the
// last component first, which keeps every scene the tests were written against.

#include <Eigen/Core>

namespace varcal {

// (x, y) with x from distribution_x and y from distribution_y; y is drawn first.
template <typename DistributionX, typename DistributionY, typename Rng>
Eigen::Vector2d DrawVector2(DistributionX& distribution_x,
                            DistributionY& distribution_y,
                            Rng* rng) {
  const double y = distribution_y(*rng);
  return Eigen::Vector2d(distribution_x(*rng), y);
}

template <typename Distribution, typename Rng>
Eigen::Vector2d DrawVector2(Distribution& distribution, Rng* rng) {
  return DrawVector2(distribution, distribution, rng);
}

// (x, y, z), each from distribution; z is drawn first, then y.
template <typename Distribution, typename Rng>
Eigen::Vector3d DrawVector3(Distribution& distribution, Rng* rng) {
  const double z = distribution(*rng);
  const double y = distribution(*rng);
  return Eigen::Vector3d(distribution(*rng), y, z);
}

}  // namespace varcal
