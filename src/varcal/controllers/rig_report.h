#pragma once

// The files `varcal rig` writes about a fused rig calibration: the poses of calibration.json, the
// state after every pair (trajectory.csv) and its plot (trajectory.png).

#include "varcal/fusion/rig_fusion.h"

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace varcal {

// A pose with its covariance and derived angles (pose_json.h), with the vergence and its std.
nlohmann::ordered_json RigPoseJson(const Rigid3d& pose, const Matrix6d& covariance);

// The difference of an estimate from a reference: rotation angle (and per axis), translation
// direction angle, the squared Mahalanobis distance under the estimate's covariance (5 degrees of
// freedom) and its p-value.
nlohmann::ordered_json ReferenceDifferenceJson(const Rigid3d& estimate,
                                               const Matrix6d& covariance,
                                               const Rigid3d& reference);

// trajectory.csv: one row per fused pair, the pair's own estimate and the state after it.
void WriteRigTrajectory(const std::string& path, const RigFusionOutcome& outcome);

// Like the paper's figure 3: per angle, the estimate after every pair with its 1-sigma band, the
// pairs' own estimates as points, the reference (if given) dashed, detected changes marked.
void WriteRigTrajectoryPlot(const std::string& path,
                            const RigFusionOutcome& outcome,
                            const std::optional<Rigid3d>& reference);

}  // namespace varcal
