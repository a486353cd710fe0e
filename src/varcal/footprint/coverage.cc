#include "varcal/footprint/coverage.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <limits>

// Boost 1.74's rescale policy trips GCC 12's -Wmaybe-uninitialized at -O3 (a false positive
// inside Boost.Geometry's headers).
// (clang has no such warning.)
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <boost/geometry.hpp>
#include <boost/geometry/geometries/box.hpp>
#include <boost/geometry/geometries/point_xy.hpp>
#include <boost/geometry/geometries/polygon.hpp>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

namespace varcal {
namespace {

namespace bg = boost::geometry;
using Point = bg::model::d2::point_xy<double>;
using Polygon = bg::model::polygon<Point>;
using MultiPolygon = bg::model::multi_polygon<Polygon>;
using Box = bg::model::box<Point>;

// The polygon as a valid Boost multi-polygon: closed and oriented; a self-intersecting outline
// (a fold of the distortion) is replaced by its convex hull.
MultiPolygon ToBoost(const Polygon2d& polygon) {
  Polygon boost_polygon;
  for (const auto& p : polygon) bg::append(boost_polygon.outer(), Point(p.x(), p.y()));
  bg::correct(boost_polygon);
  MultiPolygon result;
  if (polygon.size() < 3) return result;
  if (!bg::is_valid(boost_polygon)) {
    Polygon hull;
    bg::convex_hull(boost_polygon, hull);
    boost_polygon = hull;
  }
  if (bg::area(boost_polygon) > 0) result.push_back(boost_polygon);
  return result;
}

}  // namespace

double PolygonArea(const Polygon2d& polygon) { return bg::area(ToBoost(polygon)); }

bool PolygonContains(const Polygon2d& polygon, const Eigen::Vector2d& point) {
  return bg::covered_by(Point(point.x(), point.y()), ToBoost(polygon));
}

Eigen::MatrixXd PairwiseOverlapAreas(const std::vector<Polygon2d>& polygons) {
  const int n = static_cast<int>(polygons.size());
  std::vector<MultiPolygon> boost_polygons;
  std::vector<Box> boxes;
  for (const auto& polygon : polygons) {
    boost_polygons.push_back(ToBoost(polygon));
    boxes.push_back(bg::return_envelope<Box>(boost_polygons.back()));
  }
  Eigen::MatrixXd areas = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    areas(i, i) = bg::area(boost_polygons[i]);
    for (int j = i + 1; j < n; ++j) {
      if (boost_polygons[i].empty() || boost_polygons[j].empty() ||
          bg::disjoint(boxes[i], boxes[j])) {
        continue;
      }
      MultiPolygon intersection;
      bg::intersection(boost_polygons[i], boost_polygons[j], intersection);
      areas(i, j) = areas(j, i) = bg::area(intersection);
    }
  }
  return areas;
}

CoverageRaster ComputeCoverage(const std::vector<Polygon2d>& polygons,
                               double cell_size,
                               long max_cells) {
  THROW_CHECK_GT(cell_size, 0);
  CoverageRaster raster;
  raster.cell_size = cell_size;
  Eigen::Vector2d low = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d high = -low;
  for (const auto& polygon : polygons) {
    for (const auto& p : polygon) {
      low = low.cwiseMin(p);
      high = high.cwiseMax(p);
    }
  }
  if (!low.allFinite()) {
    raster.counts.resize(0, 0);
    return raster;
  }
  const double cols = std::ceil((high.x() - low.x()) / cell_size);
  const double rows = std::ceil((high.y() - low.y()) / cell_size);
  THROW_CHECK_LE(std::max(cols, 1.0) * std::max(rows, 1.0), static_cast<double>(max_cells));
  raster.origin = low;
  raster.counts = Eigen::MatrixXi::Zero(std::max(1, static_cast<int>(rows)),
                                        std::max(1, static_cast<int>(cols)));
  for (const auto& polygon : polygons) {
    const MultiPolygon boost_polygon = ToBoost(polygon);
    const Box box = bg::return_envelope<Box>(boost_polygon);
    // Only the cells of the polygon's bounding box.
    const int col_begin =
        std::max(0, static_cast<int>((box.min_corner().x() - low.x()) / cell_size));
    const int col_end = std::min<int>(
        raster.counts.cols() - 1, static_cast<int>((box.max_corner().x() - low.x()) / cell_size));
    for (int row = 0; row < raster.counts.rows(); ++row) {
      const double y = raster.CellCentre(row, 0).y();
      if (y < box.min_corner().y() || y > box.max_corner().y()) continue;
      for (int col = col_begin; col <= col_end; ++col) {
        const Eigen::Vector2d centre = raster.CellCentre(row, col);
        if (bg::within(Point(centre.x(), centre.y()), boost_polygon)) ++raster.counts(row, col);
      }
    }
  }
  return raster;
}

}  // namespace varcal
