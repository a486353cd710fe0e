#pragma once

// Marks drawn over a photograph, written as an image file (PNG or JPEG by the extension): for the
// pictures of a calibration (measured and reprojected points, magnified residual vectors) and of
// maps over an image (a value per grid cell as a colour, with its scale).

#include "varcal/features/image.h"
#include "varcal/plot/plot.h"

#include <string>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct OverlayMarker {
  enum class Shape { kCross, kCircle };
  Eigen::Vector2d xy;  // COLMAP's pixel convention
  Shape shape = Shape::kCross;
  PlotColor color;
};

struct OverlaySegment {
  Eigen::Vector2d from;
  Eigen::Vector2d to;
  PlotColor color;
};

struct ImageOverlay {
  std::vector<OverlayMarker> markers;
  std::vector<OverlaySegment> segments;
  // Lines of text in the top-left corner, each with its colour (a legend).
  std::vector<std::pair<std::string, PlotColor>> legend;
  double marker_size_px = 6;
};

// The grey image in colour with the overlay. Throws InputError when the file cannot be written.
void WriteImageOverlay(const std::string& path,
                       const GrayImage& image,
                       const ImageOverlay& overlay);

// A map of values over an image of width x height: values(row, col) of a grid of cells
// (cell_px square, from the top-left corner) as colours from blue (low) to red (high), the photo
// faintly below when given (else grey), and a colour bar labelled in `unit`. Non-finite cells are
// left uncoloured.
void WriteImageValueMap(const std::string& path,
                        const GrayImage& image,
                        int width,
                        int height,
                        double cell_px,
                        const Eigen::MatrixXd& values,
                        const std::string& title,
                        const std::string& unit);

}  // namespace varcal
