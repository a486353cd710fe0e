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

// A stereo rig: pair k has the relative pose cam2_from_cam1[k] (|t| = 1) and a new random scene
// (points at depths in [min_depth, max_depth] baselines in front of camera 1, seen by both). Two
// PINHOLE cameras (f = 800 px, 640 x 480) shared by all pairs: camera 1 for the left images
// "left/frame<k>.png", camera 2 for the right images "right/frame<k>.png". Every third pair
// registers its right image first, so that its canonical order is (right, left). Matches i <-> i.
struct SyntheticRigOptions {
  int num_points = 120;
  double noise_px = 0.5;
  double outlier_ratio = 0.05;
  double min_depth = 4;
  double max_depth = 30;
};
std::vector<SyntheticPairTruth> WriteSyntheticRigDatabase(
    const std::string& path,
    const std::vector<Rigid3d>& cam2_from_cam1,
    const SyntheticRigOptions& options,
    std::mt19937_64* rng);

// A new database at `path` with the tables of COLMAP 4.1.1 (docs/colmap.md section 3.1: rigs,
// frames, pose_priors with gravity, descriptors with type) and no rows, user_version 4010100, in
// WAL mode, as 4.x writes it. Throws std::runtime_error when it cannot be written.
void CreateColmap411Schema(const std::string& path);

// Every row of a table of the database at `path`, each as text (columns separated by '|', blobs
// in hex, NULL as "NULL"), sorted; empty when the table does not exist. For row-for-row
// comparisons of databases.
std::vector<std::string> DumpTableRows(const std::string& path, const std::string& table);

}  // namespace varcal
