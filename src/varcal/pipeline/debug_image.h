#pragma once

// A picture of the matches of one image pair, for checking a run by eye.

#include "varcal/geometry/camera_models.h"
#include "varcal/pipeline/two_view_matching.h"

#include <string>

namespace varcal {

// Writes (PNG/JPEG by extension) the two images side by side with all corners (small dots), the
// matches (lines; inliers green, rejected red) and a few epipolar lines (curves, for distorted
// cameras: sample the line in normalized coordinates and map through ImgFromCam) of the pose.
//
// The canvas is (w1 + w2) x max(h1, h2) pixels, image 1 on the left, image 2 on the right, both at
// the top. Corners are yellow dots. Matches are green when result.pose.inlier_mask marks them as
// inliers, red otherwise (all red when the pose failed). When the pose succeeded, up to 8 inliers
// spread over the list get their epipolar curves drawn in both images (l2 = E x1 in image 2,
// l1 = E^T x2 in image 1), one colour per pair, with the two corners circled in that colour.
// Throws InputError when the file cannot be written, std::invalid_argument when the images are
// empty or a match indexes a missing corner.
void WriteMatchesDebugImage(const std::string& path,
                            const Camera& camera1,
                            const ImageFeatures& f1,
                            const Camera& camera2,
                            const ImageFeatures& f2,
                            const TwoViewMatchingResult& result);

}  // namespace varcal
