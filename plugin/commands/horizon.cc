// varcal horizon --image_path DIR --output_path DIR: roll, pitch and heading of every frame from
// the horizon and the shoreline, fused with an optional IMU; rotation priors into a COLMAP
// database (controllers/horizon_controller.h).

#include "plugin/commands.h"
#include "plugin/option_manager.h"
#include "plugin/progress.h"
#include "varcal/controllers/horizon_controller.h"

#include <functional>
#include <iostream>

namespace varcal {
namespace {

void AddHorizonOptions(OptionManager* manager, HorizonControllerOptions* options) {
  manager->AddRequiredOption(
      "image_path", &options->image_path, "Folder of the frames (name order)");
  manager->AddRequiredOption(
      "output_path", &options->output_path, "Folder for horizon.csv and horizon.png");
  manager->AddDefaultOption(
      "times_path",
      &options->times_path,
      "CSV with the columns image, time (s); default: frame_interval_s apart");
  manager->AddDefaultOption(
      "database_path",
      &options->database_path,
      "COLMAP database: the frames' camera, and their rotation priors written into it");
  manager->AddDefaultOption("imu_path",
                            &options->imu_path,
                            "IMU CSV: time and any of roll, pitch, heading (deg), roll_rate, "
                            "pitch_rate, heading_rate (deg/s)");
  manager->AddDefaultOption("debug_path",
                            &options->debug_path,
                            "Folder for overlays: gradient extrema, inliers, horizon, search band");
  manager->AddDefaultOption("stabilized_path",
                            &options->stabilized_path,
                            "Folder for the frames warped to the first frame's attitude");
  manager->AddDefaultOption(
      "write_priors", &options->write_priors, "With --database_path: write the priors, 0 or 1");
  manager->AddDefaultOption(
      "overwrite", &options->overwrite, "Replace horizon.csv and existing priors, 0 or 1");
  manager->AddDefaultOption(
      "backup", &options->backup, "Copy the database before writing priors, 0 or 1");
  manager->AddDefaultOption(
      "ImageReader.camera_model", &options->camera_model, "Camera model of camera_params");
  manager->AddDefaultOption("ImageReader.camera_params",
                            &options->camera_params,
                            "Camera parameters, comma-separated (default: the database's camera, "
                            "else a pinhole of Horizon.fov_deg)");
  manager->AddDefaultOption("Horizon.fov_deg",
                            &options->fov_deg,
                            "Horizontal field of view of a pinhole centred on the image, degrees");
  manager->AddDefaultOption("Horizon.frame_interval_s",
                            &options->frame_interval_s,
                            "Time between frames without --times_path, seconds");
  manager->AddDefaultOption("Horizon.band_sigmas",
                            &options->band_sigmas,
                            "Search band: standard deviations of the predicted roll and pitch");
  manager->AddDefaultOption(
      "Horizon.min_band_deg", &options->min_band_deg, "Search band: least half-width, degrees");
  manager->AddDefaultOption("Horizon.imu_angle_std_deg",
                            &options->imu_angle_std_deg,
                            "Standard deviation of the IMU's angles, degrees");
  manager->AddDefaultOption("Horizon.imu_rate_std_deg",
                            &options->imu_rate_std_deg,
                            "Standard deviation of the IMU's rates, degrees per second");
  HorizonDetectorOptions& d = options->detector;
  manager->AddDefaultOption("Horizon.smoothing_sigma_px",
                            &d.smoothing_sigma_px,
                            "Gaussian smoothing before the vertical gradient, across rows, pixels");
  manager->AddDefaultOption("Horizon.smoothing_sigma_along_px",
                            &d.smoothing_sigma_along_px,
                            "Gaussian smoothing before the vertical gradient, along rows, pixels");
  manager->AddDefaultOption(
      "Horizon.min_gradient", &d.min_gradient, "Least |vertical gradient| of an extremum");
  manager->AddDefaultOption("Horizon.localization_sigma_along_px",
                            &d.localization_sigma_along_px,
                            "Inliers re-measured with this smoothing along rows, pixels (-1: not)");
  manager->AddDefaultOption("Horizon.localization_max_shift_px",
                            &d.localization_max_shift_px,
                            "Re-measured extremum within this many pixels of the inlier's row");
  manager->AddDefaultOption("Horizon.max_extrema_per_column",
                            &d.max_extrema_per_column,
                            "Strongest extrema kept per column (0: all)");
  manager->AddDefaultOption(
      "Horizon.inlier_angle_deg", &d.inlier_angle_deg, "RANSAC inlier test: ray to plane, degrees");
  manager->AddDefaultOption(
      "Horizon.num_ransac_iterations", &d.num_ransac_iterations, "RANSAC samples per frame");
  manager->AddDefaultOption("Horizon.max_sample_slope",
                            &d.max_sample_slope,
                            "RANSAC's second point: within this slope of the first's row");
  manager->AddDefaultOption("Horizon.weight_by_gradient",
                            &d.weight_by_gradient,
                            "Support: sum of |gradient| (1) or number (0) of the inliers");
  manager->AddDefaultOption("Horizon.max_planes", &d.max_planes, "Planes found one after another");
  manager->AddDefaultOption("Horizon.prefer_sky_above",
                            &d.prefer_sky_above,
                            "The highest strong plane (1) or the strongest (0)");
  manager->AddDefaultOption("Horizon.min_plane_gradient",
                            &d.min_plane_gradient,
                            "A strong plane's least mean |gradient| of its inliers");
  manager->AddDefaultOption("Horizon.min_relative_support",
                            &d.min_relative_support,
                            "A strong plane: this fraction of the best one's support");
  manager->AddDefaultOption("Horizon.min_inliers", &d.min_inliers, "Least inliers of a horizon");
  manager->AddDefaultOption("Horizon.ambiguity_ratio",
                            &d.ambiguity_ratio,
                            "Ambiguous when another plane holds this fraction of the support");
  HeadingOptions& h = options->heading;
  manager->AddDefaultOption("Heading.smoothing_sigma_px",
                            &h.smoothing_sigma_px,
                            "Gaussian smoothing before the horizontal gradient, pixels");
  manager->AddDefaultOption(
      "Heading.min_gradient", &h.min_gradient, "Least |horizontal gradient| of an extremum");
  manager->AddDefaultOption("Heading.max_link_offset_px",
                            &h.max_link_offset_px,
                            "Extrema of adjacent rows closer than this are linked, pixels");
  manager->AddDefaultOption("Heading.min_curve_rows", &h.min_curve_rows, "Least rows of a curve");
  manager->AddDefaultOption(
      "Heading.min_elevation_deg", &h.min_elevation_deg, "Elevation of the lowest slice, degrees");
  manager->AddDefaultOption(
      "Heading.elevation_step_deg", &h.elevation_step_deg, "Between slices, degrees");
  manager->AddDefaultOption("Heading.num_slices", &h.num_slices, "Number of slices");
  manager->AddDefaultOption(
      "Heading.bin_deg", &h.bin_deg, "Azimuth bin, degrees (0: one pixel's angle)");
  manager->AddDefaultOption(
      "Heading.smoothing_bins", &h.smoothing_bins, "Gaussian smoothing of the correlation, bins");
  manager->AddDefaultOption(
      "Heading.max_shift_deg", &h.max_shift_deg, "Largest heading change searched, degrees");
  manager->AddDefaultOption(
      "Heading.min_crossings", &h.min_crossings, "Least slice crossings of a frame");
  HorizonFilterOptions& f = options->filter;
  manager->AddDefaultOption(
      "HorizonFilter.roll_omega", &f.roll_omega, "Roll oscillator's angular frequency, rad/s");
  manager->AddDefaultOption("HorizonFilter.roll_gamma", &f.roll_gamma, "Roll damping, 1/s");
  manager->AddDefaultOption(
      "HorizonFilter.pitch_omega", &f.pitch_omega, "Pitch oscillator's angular frequency, rad/s");
  manager->AddDefaultOption("HorizonFilter.pitch_gamma", &f.pitch_gamma, "Pitch damping, 1/s");
  manager->AddDefaultOption(
      "HorizonFilter.heading_gamma", &f.heading_gamma, "Damping of the heading rate, 1/s");
  manager->AddDefaultOption("HorizonFilter.roll_acceleration_deg",
                            &f.roll_acceleration_deg,
                            "Roll acceleration noise density, deg/s^(3/2)");
  manager->AddDefaultOption("HorizonFilter.pitch_acceleration_deg",
                            &f.pitch_acceleration_deg,
                            "Pitch acceleration noise density, deg/s^(3/2)");
  manager->AddDefaultOption("HorizonFilter.heading_acceleration_deg",
                            &f.heading_acceleration_deg,
                            "Heading acceleration noise density, deg/s^(3/2)");
  manager->AddDefaultOption("HorizonFilter.gate_probability",
                            &f.gate_probability,
                            "Gate: chi-square probability of a measurement's innovation");
}

}  // namespace

void AddHorizonDefaultOptions(OptionManager* manager) {
  AddHorizonOptions(manager, manager->MakeOwned<HorizonControllerOptions>());
}

int RunHorizon(int argc, char** argv) {
  HorizonControllerOptions options;
  OptionManager manager("horizon", "Roll, pitch and heading of every frame from the horizon");
  AddHorizonOptions(&manager, &options);
  if (const int status = manager.Parse(argc, argv); status >= 0) return status;
  StagedProgress progress("horizon");
  std::cout << RunHorizonController(options, std::ref(progress)).summary;
  return 0;
}

}  // namespace varcal
