#pragma once

// A simulated aerial survey for the footprint tests, like the COPR site's: a 4 x 3 grid of
// cameras 24 m above the plane z = 0 of a UTM frame (8 m apart), tilted up to 6 degrees, control
// points on the ground seen in the images, and ground points for a plane fit. The model is the
// survey through a similarity (scale 0.07, a rotation, a shift), as a reconstruction would give it.

#include "varcal/colmap_io/sparse_model.h"
#include "varcal/footprint/georeference.h"

#include <vector>

#include <Eigen/Core>

namespace varcal {

struct SyntheticSurvey {
  SparseModel model;                         // in model units, with 3-D points on the ground
  std::vector<GcpObservation> observations;  // of the control points, with pixel noise
  double model_from_gcp_scale = 0.07;
  Eigen::Matrix3d model_from_gcp_rotation;
  Eigen::Vector3d model_from_gcp_translation;
  Eigen::Vector3d site;  // the survey's centre on the ground, in the UTM frame

  Eigen::Vector3d ToModel(const Eigen::Vector3d& x_gcp) const;
};

// The control points at site + offset; pixel noise of standard deviation noise_px; seed for the
// tilts and the noise.
SyntheticSurvey MakeSyntheticSurvey(const std::vector<Eigen::Vector3d>& gcp_offsets,
                                    double noise_px,
                                    int seed);

// Eight control points spread over the site (offsets in metres).
std::vector<Eigen::Vector3d> SyntheticSurveyControlPoints();

}  // namespace varcal
