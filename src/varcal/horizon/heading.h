#pragma once

// The change of heading between frames from vertical structures on the shoreline (docs/method.md
// section 8): the row-wise extrema of the smoothed horizontal gradient, fitted to sub-pixel by a
// parabola, linked row to row into near-vertical curves; the curves' points rotated by the frame's
// roll and pitch onto elevation and azimuth; horizontal slices at several elevations above the
// horizon, +1 or -1 by the sign of the gradient where a curve crosses them; the azimuth shift
// between two frames as the peak of the circular correlation of their slices (FFTs, cv::dft) with
// a Gaussian smoothing, refined to sub-bin by a parabola.

#include "varcal/features/image.h"
#include "varcal/horizon/attitude.h"
#include "varcal/horizon/camera_sphere.h"

#include <complex>
#include <vector>

#include <Eigen/Core>

namespace varcal {

struct HeadingOptions {
  double smoothing_sigma_px = 1.0;
  // Least |horizontal gradient| of an extremum, grey levels per pixel (of the smoothed image).
  double min_gradient = 3.0;
  // Extrema of adjacent rows closer than this (pixels) and of the same sign are linked.
  double max_link_offset_px = 1.0;
  int min_curve_rows = 5;
  // Slices at elevations min_elevation_deg + k * elevation_step_deg, k < num_slices.
  double min_elevation_deg = 0.2;
  double elevation_step_deg = 0.25;
  int num_slices = 8;
  // Azimuth bin (degrees); 0: one pixel's angle at the first camera's principal point. Rounded so
  // that 360 degrees are a size the FFT handles fast.
  double bin_deg = 0;
  // The Gaussian smoothing of the correlation, bins (standard deviation).
  double smoothing_bins = 1.0;
  // Largest heading change searched, degrees.
  double max_shift_deg = 10;
  // Least number of slice crossings of each frame for a shift.
  int min_crossings = 10;

  bool Check() const;
};

struct VerticalCurve {
  int camera = 0;
  int sign = 1;                         // of the horizontal gradient
  std::vector<Eigen::Vector2d> points;  // COLMAP's pixel convention, one per row, top to bottom
};

std::vector<VerticalCurve> TraceVerticalCurves(const std::vector<GrayImage>& images,
                                               const CameraSphere& sphere,
                                               const HeadingOptions& options);

// Where a curve crosses a slice: the slice's index, the azimuth (radians, (-pi, pi]) and the sign
// of the curve's gradient.
struct SliceCrossing {
  int slice = 0;
  double azimuth_rad = 0;
  int sign = 1;
  int curve = 0;  // index of the curve in MakeAzimuthSlices' input
};

// The slices of one frame and their spectra, on num_bins azimuth bins of bin_rad over 2 pi; the
// crossings they were made of.
struct AzimuthSlices {
  double bin_rad = 0;
  int num_bins = 0;
  int num_crossings = 0;
  std::vector<std::vector<float>> slices;
  std::vector<std::vector<std::complex<float>>> spectra;
  std::vector<SliceCrossing> crossings;
};

// Fills slices.spectra from slices.slices (cv::dft).
void ComputeSliceSpectra(AzimuthSlices* slices);

// The bin for the options (bin_deg, or one pixel's angle of the first camera), rounded so that
// 2 pi / bin is an optimal DFT size.
int NumAzimuthBins(const CameraSphere& sphere, const HeadingOptions& options);

// The curves' crossings of the slices, after removing the sphere frame's roll and pitch; each
// crossing adds its sign to the two bins around its azimuth (linear weights).
AzimuthSlices MakeAzimuthSlices(const std::vector<VerticalCurve>& curves,
                                const CameraSphere& sphere,
                                const Attitude& roll_pitch,
                                int num_bins,
                                const HeadingOptions& options);

// w(k) = sum over slices of sum_n previous(n) current(n + k), circularly, smoothed by a Gaussian
// of smoothing_bins: IFFT(sum conj(P) C G).
std::vector<double> CircularCorrelation(const AzimuthSlices& previous,
                                        const AzimuthSlices& current,
                                        double smoothing_bins);

// The shift: the peak of w (in the search window of max_shift_deg), to sub-bin by the parabola
// through it and its neighbours; then refined by the crossings matched at that shift (same slice
// and sign, each the other's nearest within 2 smoothing widths or 2 bins): the shift plus the mean
// of their residuals, in two rounds. The parabola on the correlation alone has a bias of its own
// (the peak sampled at whole bins: 0.03 px RMS on the rendered shoreline, 0.008 px refined). The
// standard deviation is that of the mean of the residuals, clustered two ways (Cameron, Gelbach
// and Miller, "Robust inference with multiway clustering", 2011): V = V_curve + V_slice -
// V_crossing, each V = G / (G - 1) sum over its G clusters of (sum_i (r_i - mean))^2 / M^2 over M
// matched crossings. The crossings of one curve share its sub-pixel error (a vertical edge has the
// same sub-pixel phase in every row, so the parabola's bias is the same at every slice); those of
// one slice share an error too, most likely the frames' roll error (it turns every crossing at one
// height about the image centre by the same angle; not verified). On 40 rendered pairs the mean
// chi2 was 4.1 clustered by curve only, 2.5 by slice only, 1.5 both ways (1 expected, 99.9 %
// interval 0.42 - 1.90). With fewer than 3 matched curves: the parabola's shift, and a
// standard deviation from the peak's curvature against the correlation's spread off the peak
// (conservative).
struct AzimuthShift {
  bool valid = false;
  double shift_rad = 0;  // current azimuths = previous azimuths + shift
  double std_rad = 0;
  double peak = 0;             // w at the peak
  int num_matched = 0;         // crossings matched (0: the parabola's shift)
  int num_matched_curves = 0;  // their curves
};
AzimuthShift EstimateAzimuthShift(const AzimuthSlices& previous,
                                  const AzimuthSlices& current,
                                  const HeadingOptions& options);

namespace internal {
// A crossing of `current` matched to one of `previous`: its curve (of the current frame) and
// (current azimuth - previous azimuth) - shift.
struct MatchedCrossing {
  int curve = 0;
  int slice = 0;
  double residual_rad = 0;
};
// The crossings of `current` and `previous` of the same slice and sign that are each the other's
// nearest within window_rad once shifted by shift_rad.
std::vector<MatchedCrossing> MatchCrossings(const AzimuthSlices& previous,
                                            const AzimuthSlices& current,
                                            double shift_rad,
                                            double window_rad);
}  // namespace internal

// The heading change of a shift: the camera turns right (heading grows) as the scene moves left.
inline double HeadingChangeFromShift(double shift_rad) { return -shift_rad; }

}  // namespace varcal
