#pragma once

// COLMAP databases of simulated scenes with known ground truth, for end-to-end tests and benches.

#include "varcal/colmap_io/database.h"
#include "varcal/testing/synthetic_two_view.h"

#include <random>
#include <string>
#include <vector>

namespace varcal {

struct SyntheticPairTruth {
  std::string name1;
  std::string name2;
  image_t image_id1 = 0;
  image_t image_id2 = 0;
  SyntheticTwoView pair;
};

// One independent image pair per SynthesizeTwoView draw: two images and two cameras per pair,
// keypoints = the pair's points, matches i <-> i. Written in one transaction to a new database.
// With swap_every_other, odd pairs are stored with the second image registered first, so that the
// canonical order (smaller id first) is the reverse of (name1, name2).
std::vector<SyntheticPairTruth> WriteSyntheticPairsDatabase(const std::string& path,
                                                            const SyntheticTwoViewOptions& options,
                                                            int num_pairs,
                                                            std::mt19937_64* rng,
                                                            bool swap_every_other = false);

// A rigid multi-view scene: num_views cameras on an arc around a cloud of points, one PINHOLE
// camera (f = 800 px, 640 x 480) shared by all images, every pair matched through its common points
// (plus a fraction of random wrong matches). Returns the cam_from_world poses of the images in id
// order.
struct SyntheticSceneOptions {
  int num_views = 6;
  int num_points = 400;
  double noise_px = 0.5;
  double outlier_ratio = 0.05;
  double arc_deg = 40;  // angle covered by the camera centres
};
std::vector<Rigid3d> WriteSyntheticSceneDatabase(const std::string& path,
                                                 const SyntheticSceneOptions& options,
                                                 std::mt19937_64* rng);

}  // namespace varcal
