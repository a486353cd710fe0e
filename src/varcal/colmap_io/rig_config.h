#pragma once

// The rig configuration of colmap rig_bundle_adjuster (3.8, src/exe/sfm.cc ReadCameraRigConfig):
// a JSON list of rigs, each with ref_camera_id and cameras {camera_id, image_prefix, rel_tvec,
// rel_qvec}, the relative pose being cam_from_rig with the rig frame = the reference camera's.
// colmap uses rel_tvec/rel_qvec only with --estimate_rig_relative_poses 0 (else it replaces them
// by its mean over the snapshots), holds them fixed only with
// --RigBundleAdjustment.refine_relative_poses 0, and does not rescale the model: rel_tvec is in
// the model's units (metres for a model scaled to metres; on mapper's arbitrary units the bundle
// adjustment does not converge).

#include "varcal/geometry/rigid3.h"
#include "varcal/util/types.h"

#include <string>
#include <utility>
#include <vector>

namespace varcal {

// COLMAP groups the images of a snapshot by name: an image belongs to a rig camera when its name
// contains that camera's image_prefix, and images whose names continue alike after their
// prefixes are one snapshot. For "cam0/data/1.png" and "cam1/data/1.png" the prefixes are "cam0"
// and "cam1": the common ending of the two names, cut back to start at a separator.
struct RigImagePrefixes {
  std::string left;
  std::string right;
  std::string problem;  // empty when the prefixes are usable, else why the names do not fit
};
// The prefixes of the (left, right) image names of a two-camera rig's snapshots.
RigImagePrefixes FindRigImagePrefixes(
    const std::vector<std::pair<std::string, std::string>>& names);

// Writes a one-rig, two-camera configuration: the left camera is the reference, the right one is
// at right_from_left (translation in the model's units). Throws InputError when the file cannot be
// written.
void WriteRigConfig(const std::string& path,
                    camera_t left_camera_id,
                    const std::string& left_prefix,
                    camera_t right_camera_id,
                    const std::string& right_prefix,
                    const Rigid3d& right_from_left);

}  // namespace varcal
