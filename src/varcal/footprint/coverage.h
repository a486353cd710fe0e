#pragma once

// Areas, pairwise overlaps and a coverage raster of footprint polygons on the ground plane's 2-D
// frame, with Boost.Geometry's polygon operations (inside the .cc only).

#include <vector>

#include <Eigen/Core>

namespace varcal {

// A simple polygon, its vertices in order (either orientation), not closed.
using Polygon2d = std::vector<Eigen::Vector2d>;

// The area of the polygon. Every function here first makes a polygon valid: its orientation
// corrected, and a self-intersecting outline (as a fold of the distortion makes) replaced by its
// convex hull.
double PolygonArea(const Polygon2d& polygon);

// Whether the point lies inside the polygon or on its border.
bool PolygonContains(const Polygon2d& polygon, const Eigen::Vector2d& point);

// The areas of the pairwise intersections, symmetric, the polygons' own areas on the diagonal.
Eigen::MatrixXd PairwiseOverlapAreas(const std::vector<Polygon2d>& polygons);

struct CoverageRaster {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // the lower-left corner of cell (rows-1, 0)
  double cell_size = 1;
  // counts(row, col): how many polygons hold the centre of the cell; row 0 is the top (largest y),
  // as in an image.
  Eigen::MatrixXi counts;
  Eigen::Vector2d CellCentre(int row, int col) const {
    return origin + cell_size * Eigen::Vector2d(col + 0.5, counts.rows() - row - 0.5);
  }
};

// The raster over the polygons' bounding box. Throws std::invalid_argument for a cell size that is
// not positive or a raster of more than max_cells cells (choose a larger cell).
CoverageRaster ComputeCoverage(const std::vector<Polygon2d>& polygons,
                               double cell_size,
                               long max_cells = 25'000'000);

}  // namespace varcal
