#pragma once

// The inner corners of a chessboard in grey images (OpenCV's detectors inside, Eigen outside), in
// COLMAP's pixel convention (the centre of the top-left pixel is (0.5, 0.5)), and the board's
// object points.

#include "varcal/features/image.h"

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

// A board of cols x rows inner corners (OpenCV's pattern size: cols corners per row).
struct ChessboardSize {
  int cols = 9;
  int rows = 6;
  int NumCorners() const { return cols * rows; }
};

struct ChessboardDetectionOptions {
  // Try cv::findChessboardCornersSB (the sector-based detector, with sub-pixel accuracy) first.
  bool use_sector_based = true;
  // Refine the sector-based corners with cv::cornerSubPix too. On rendered boards (40 px squares,
  // 1 px blur, axis-aligned) findChessboardCornersSB alone is off by up to 0.3 px at quarter-pixel
  // positions (0.28 px with CALIB_CB_ACCURACY, which also takes 2.5 times as long), cornerSubPix by
  // 0.03 px.
  bool refine_sector_based_with_subpix = true;
  // When it fails (or is disabled), try cv::findChessboardCorners followed by cv::cornerSubPix.
  bool use_classic_fallback = true;
  // Half side of cornerSubPix's search window, in pixels (OpenCV's winSize).
  int subpix_half_window = 5;
  int subpix_max_iterations = 100;
  double subpix_epsilon = 1e-3;
  // Then move every corner to varcal's own Harris corner (sub-pixel quadratic fit of the corner
  // strength, features/harris_detector.h) when one lies within harris_radius_px; corners without
  // one keep OpenCV's position. Coarser than cornerSubPix on X-junctions (chessboard_test.cc).
  bool refine_with_harris = false;
  double harris_radius_px = 1.5;

  bool Check() const;
};

// The inner corners, row-major over the board: corner (i, j) (column i < cols, row j < rows) at
// index j * cols + i. The ordering is made the same in every view, whatever the detector returned:
// (1) the board's axes (i, j) appear in the image with the handedness of the image axes (x right,
//     y down), i.e. the board is seen from its front with z = i x j pointing away from the camera;
// (2) the square between corners (0, 0) and (1, 1) is dark. This fixes the origin only when
//     cols + rows is odd (the board is not symmetric under a half turn, as the 9 x 6 board); for
//     other boards the origin may differ between views by a half turn.
// Returns nullopt when the board is not found. Throws InputError for an empty image or a board of
// fewer than 2 x 2 corners.
std::optional<std::vector<Eigen::Vector2d>> DetectChessboardCorners(
    const GrayImage& image,
    const ChessboardSize& board,
    const ChessboardDetectionOptions& options = ChessboardDetectionOptions());

// Corner (i, j) at (i * square_size, j * square_size, 0), in the order of DetectChessboardCorners.
std::vector<Eigen::Vector3d> ChessboardObjectPoints(const ChessboardSize& board,
                                                    double square_size);

// The corners found in a set of image files.
struct ChessboardObservations {
  int width = 0;
  int height = 0;
  std::vector<std::string> image_paths;
  // One entry per path; nullopt where the board was not found.
  std::vector<std::optional<std::vector<Eigen::Vector2d>>> corners;
  int NumFound() const;
};

// Reads every file (ReadGrayImage) and detects the board in it. Throws InputError naming the file
// when a file is not an image, or when images differ in size.
ChessboardObservations DetectChessboardCornersInImages(
    const std::vector<std::string>& image_paths,
    const ChessboardSize& board,
    const ChessboardDetectionOptions& options = ChessboardDetectionOptions());

}  // namespace varcal
