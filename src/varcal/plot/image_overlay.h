#pragma once

// Marks drawn over a photograph, written as an image file (PNG or JPEG by the extension): for the
// pictures of a calibration (measured and reprojected points, magnified residual vectors) and of
// maps over an image (a value per grid cell as a colour, with its scale); and a map of the ground
// (counts per cell, outlines, labelled points and a scale bar).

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

// A map of the ground in a metric 2-D frame (x right, y up): a raster of counts per cell (e.g. how
// many images see it), outlines (e.g. image footprints) and labelled points (e.g. control points).
struct GroundMap {
  // counts(row, col) of the cell whose lower-left corner is origin + cell_size (col, rows-1-row):
  // row 0 at the top. Cells of count 0 stay white; 1, 2, ... get colours listed in a legend.
  Eigen::MatrixXi counts;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();
  double cell_size = 1;
  std::vector<std::vector<Eigen::Vector2d>> outlines;  // closed polygons, in ground units
  std::vector<Eigen::Vector2d> points;
  std::vector<std::string> point_labels;  // empty or one per point
  std::string title;
  std::string unit = "m";              // of the scale bar
  std::string count_label = "images";  // the legend's "1 images", "2 images"...
};

// Draws the map with its longer side max_side_px pixels (plus margins), a legend of the counts and
// a scale bar of a round length; throws InputError when the file cannot be written.
void WriteGroundMap(const std::string& path, const GroundMap& map, int max_side_px = 1200);

}  // namespace varcal
