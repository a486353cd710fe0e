#pragma once

// A frame warped to another attitude: the image the camera would have taken with the target
// attitude (a pure rotation about the optical centre), so that the horizon and the shoreline stay
// put across a sequence.

#include "varcal/features/image.h"
#include "varcal/geometry/camera_models.h"

#include <Eigen/Core>

namespace varcal {

// Every pixel of the result looks along its ray (camera model of `camera`, distortion included)
// rotated from the target attitude to the frame's, and takes the frame's value there (bilinear);
// outside the frame, 0.
GrayImage StabilizeFrame(const GrayImage& image,
                         const Camera& camera,
                         const Eigen::Matrix3d& frame_cam_from_level,
                         const Eigen::Matrix3d& target_cam_from_level);

}  // namespace varcal
