#include "varcal/controllers/horizon_controller.h"

#include "varcal/colmap_io/database.h"
#include "varcal/colmap_io/dataset_import.h"
#include "varcal/features/image.h"
#include "varcal/horizon/camera_sphere.h"
#include "varcal/horizon/stabilization.h"
#include "varcal/plot/image_overlay.h"
#include "varcal/plot/plot.h"
#include "varcal/util/logging.h"
#include "varcal/util/text_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include <Eigen/Geometry>

namespace varcal {
namespace {

namespace fs = std::filesystem;

constexpr const char* kCsvFile = "horizon.csv";
constexpr const char* kPlotFile = "horizon.png";
const char* const kImuColumns[] = {
    "roll", "roll_rate", "pitch", "pitch_rate", "heading", "heading_rate"};  // state order

// A CSV file with a header: its column names and rows of fields.
struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<int> line_numbers;

  int Column(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  }
};

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  for (std::string field; std::getline(stream, field, ',');) {
    const size_t begin = field.find_first_not_of(" \t\r");
    const size_t end = field.find_last_not_of(" \t\r");
    fields.push_back(begin == std::string::npos ? "" : field.substr(begin, end - begin + 1));
  }
  return fields;
}

CsvTable ReadCsv(const std::string& path, const std::string& flag) {
  std::ifstream stream(path);
  if (!stream) throw InputError(flag + " " + path + ": cannot read the file");
  CsvTable table;
  int line_number = 0;
  for (std::string line; std::getline(stream, line);) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
    if (table.header.empty()) {
      table.header = SplitCsvLine(line);
      continue;
    }
    table.rows.push_back(SplitCsvLine(line));
    table.line_numbers.push_back(line_number);
    if (table.rows.back().size() != table.header.size()) {
      throw InputError(flag + " " + path + " line " + std::to_string(line_number) + ": " +
                       std::to_string(table.rows.back().size()) + " fields, the header has " +
                       std::to_string(table.header.size()));
    }
  }
  if (table.header.empty()) throw InputError(flag + " " + path + ": empty file (no header)");
  return table;
}

double ParseNumber(const std::string& text, const std::string& where) {
  size_t used = 0;
  double value = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || !std::isfinite(value)) {
    throw InputError(where + ": '" + text + "' is not a number");
  }
  return value;
}

// IMU samples: time and, per state element, the value (NaN where the file has no column).
struct ImuTrack {
  std::vector<double> times;
  std::vector<Vector6d> values;  // radians (per second)
  bool has[6] = {false, false, false, false, false, false};

  // Linear interpolation at t; nullopt outside the samples' span.
  std::optional<Vector6d> At(double t) const {
    if (times.empty() || t < times.front() || t > times.back()) return std::nullopt;
    const size_t k = std::upper_bound(times.begin(), times.end(), t) - times.begin();
    if (k == times.size()) return values.back();
    const double a = (t - times[k - 1]) / (times[k] - times[k - 1]);
    Vector6d v = values[k - 1];
    for (int i = 0; i < 6; ++i) {
      const double delta =
          i % 2 == 0 ? WrapAngle(values[k](i) - values[k - 1](i)) : values[k](i) - values[k - 1](i);
      v(i) += a * delta;
    }
    return v;
  }
};

ImuTrack ReadImu(const std::string& path) {
  const CsvTable table = ReadCsv(path, "--imu_path");
  const int time_column = table.Column("time");
  if (time_column < 0) {
    throw InputError("--imu_path " + path +
                     ": no 'time' column in the header (time, then any of roll, pitch, heading, "
                     "roll_rate, pitch_rate, heading_rate)");
  }
  ImuTrack track;
  int columns[6];
  bool any = false;
  for (int i = 0; i < 6; ++i) {
    columns[i] = table.Column(kImuColumns[i]);
    track.has[i] = columns[i] >= 0;
    any = any || track.has[i];
  }
  if (!any) {
    throw InputError("--imu_path " + path +
                     ": none of the columns roll, pitch, heading, roll_rate, pitch_rate, "
                     "heading_rate");
  }
  for (size_t r = 0; r < table.rows.size(); ++r) {
    const std::string where =
        "--imu_path " + path + " line " + std::to_string(table.line_numbers[r]);
    const double time = ParseNumber(table.rows[r][time_column], where);
    if (!track.times.empty() && time <= track.times.back()) {
      throw InputError(where + ": time " + table.rows[r][time_column] +
                       " is not after the previous line's (times must increase)");
    }
    Vector6d value = Vector6d::Constant(NAN);
    for (int i = 0; i < 6; ++i) {
      if (track.has[i]) value(i) = RadFromDeg(ParseNumber(table.rows[r][columns[i]], where));
    }
    track.times.push_back(time);
    track.values.push_back(value);
  }
  if (track.times.empty()) throw InputError("--imu_path " + path + ": no samples");
  return track;
}

std::vector<double> ReadFrameTimes(const HorizonControllerOptions& options,
                                   const std::vector<std::string>& names) {
  std::vector<double> times(names.size());
  if (options.times_path.empty()) {
    for (size_t i = 0; i < names.size(); ++i) times[i] = i * options.frame_interval_s;
    return times;
  }
  const CsvTable table = ReadCsv(options.times_path, "--times_path");
  const int image_column = table.Column("image");
  const int time_column = table.Column("time");
  if (image_column < 0 || time_column < 0) {
    throw InputError("--times_path " + options.times_path +
                     ": the header needs the columns 'image' and 'time'");
  }
  std::map<std::string, double> by_name;
  for (size_t r = 0; r < table.rows.size(); ++r) {
    by_name[table.rows[r][image_column]] = ParseNumber(
        table.rows[r][time_column],
        "--times_path " + options.times_path + " line " + std::to_string(table.line_numbers[r]));
  }
  for (size_t i = 0; i < names.size(); ++i) {
    const auto it = by_name.find(names[i]);
    if (it == by_name.end()) {
      throw InputError("--times_path " + options.times_path + ": no time for image " + names[i]);
    }
    times[i] = it->second;
    if (i > 0 && times[i] <= times[i - 1]) {
      throw InputError("--times_path " + options.times_path + ": the time of " + names[i] +
                       " is not after that of " + names[i - 1] +
                       " (frames are taken in name order)");
    }
  }
  return times;
}

Camera ChooseCamera(const HorizonControllerOptions& options,
                    const std::vector<std::string>& names,
                    int width,
                    int height) {
  if (!options.camera_params.empty()) {
    return CameraFromParamsText(options.camera_model, options.camera_params, width, height);
  }
  if (!options.database_path.empty()) {
    const Database database(options.database_path, Database::OpenMode::kReadOnly);
    for (const std::string& name : names) {
      if (const std::optional<Image> image = database.ReadImageWithName(name)) {
        std::optional<Camera> camera = database.ReadCamera(image->camera_id);
        if (!camera) throw InputError(options.database_path + ": image " + name + " has no camera");
        if (camera->width != width || camera->height != height) {
          throw InputError(options.database_path + ": camera " + std::to_string(camera->camera_id) +
                           " is " + std::to_string(camera->width) + "x" +
                           std::to_string(camera->height) + ", the frames are " +
                           std::to_string(width) + "x" + std::to_string(height));
        }
        return *camera;
      }
    }
    throw InputError(options.database_path +
                     ": none of the frames of --image_path is in the "
                     "database (names relative to the image folder)");
  }
  if (options.fov_deg > 0 && options.fov_deg < 180) {
    return PinholeFromFieldOfView(width, height, options.fov_deg);
  }
  throw InputError(
      "varcal horizon needs a camera: --ImageReader.camera_params (with "
      "--ImageReader.camera_model), --database_path, or --Horizon.fov_deg (a pinhole of that "
      "horizontal field of view, 0 < fov < 180)");
}

Eigen::Vector4d LineOf(const CameraSphere& sphere, const Eigen::Vector3d& up, bool* found) {
  Eigen::Vector2d left, right;
  *found = HorizonLineEndpoints(sphere, 0, up, &left, &right);
  if (!*found) return Eigen::Vector4d::Constant(NAN);
  return Eigen::Vector4d(left.x(), left.y(), right.x(), right.y());
}

std::string Fixed(double value, int precision) {
  return std::isfinite(value) ? FormatFixed(value, precision) : "nan";
}

double StdDeg(const Matrix6d& covariance, int index) {
  return DegFromRad(std::sqrt(std::max(0.0, covariance(index, index))));
}

std::string CsvText(const std::vector<HorizonFrameResult>& frames) {
  std::ostringstream csv;
  csv << "image,time,roll_deg,pitch_deg,heading_deg,roll_std_deg,pitch_std_deg,heading_std_deg,"
         "inliers,status,filtered_roll_deg,filtered_pitch_deg,filtered_heading_deg,"
         "filtered_roll_std_deg,filtered_pitch_std_deg,filtered_heading_std_deg,"
         "line_x0,line_y0,line_x1,line_y1,"
         "filtered_line_x0,filtered_line_y0,filtered_line_x1,filtered_line_y1\n";
  for (const HorizonFrameResult& f : frames) {
    const bool angles = f.status != HorizonStatus::kNoHorizon;
    csv << CsvField(f.name) << "," << Fixed(f.time, 4) << ","
        << Fixed(angles ? DegFromRad(f.image.roll) : NAN, 4) << ","
        << Fixed(angles ? DegFromRad(f.image.pitch) : NAN, 4) << ","
        << Fixed(f.heading_valid ? DegFromRad(f.image.heading) : NAN, 4) << ","
        << Fixed(f.image_std(0), 4) << "," << Fixed(f.image_std(1), 4) << ","
        << Fixed(f.image_std(2), 4) << "," << f.num_inliers << "," << HorizonStatusName(f.status)
        << "," << Fixed(DegFromRad(f.filtered(0)), 4) << "," << Fixed(DegFromRad(f.filtered(2)), 4)
        << "," << Fixed(DegFromRad(f.filtered(4)), 4) << ","
        << Fixed(StdDeg(f.filtered_covariance, 0), 4) << ","
        << Fixed(StdDeg(f.filtered_covariance, 2), 4) << ","
        << Fixed(StdDeg(f.filtered_covariance, 4), 4);
    for (int k = 0; k < 4; ++k) csv << "," << Fixed(f.line(k), 3);
    for (int k = 0; k < 4; ++k) csv << "," << Fixed(f.filtered_line(k), 3);
    csv << "\n";
  }
  return csv.str();
}

void WriteAnglePlot(const std::string& path,
                    const std::vector<HorizonFrameResult>& frames,
                    const std::optional<ImuTrack>& imu) {
  const char* names[3] = {"roll", "pitch", "heading"};
  std::vector<PlotPanel> panels;
  for (int a = 0; a < 3; ++a) {
    PlotPanel panel;
    panel.title = std::string(names[a]) + ": image, IMU and filtered (1-sigma bands)";
    panel.x_label = "time (s)";
    panel.y_label = std::string(names[a]) + " (deg)";
    PlotSeries image{PlotSeries::Style::kPoints, "image", {30, 90, 200}, {}, {}, {}, {}};
    PlotSeries filtered{PlotSeries::Style::kLine, "filtered", {200, 60, 30}, {}, {}, {}, {}};
    for (const HorizonFrameResult& f : frames) {
      const double value = a == 0 ? f.image.roll : a == 1 ? f.image.pitch : f.image.heading;
      const bool valid = a < 2 ? f.status != HorizonStatus::kNoHorizon : f.heading_valid;
      image.x.push_back(f.time);
      image.y.push_back(valid ? DegFromRad(value) : NAN);
      image.band_low.push_back(valid ? image.y.back() - f.image_std(a) : NAN);
      image.band_high.push_back(valid ? image.y.back() + f.image_std(a) : NAN);
      const double filtered_deg = DegFromRad(f.filtered(2 * a));
      const double filtered_std = StdDeg(f.filtered_covariance, 2 * a);
      filtered.x.push_back(f.time);
      filtered.y.push_back(filtered_deg);
      filtered.band_low.push_back(filtered_deg - filtered_std);
      filtered.band_high.push_back(filtered_deg + filtered_std);
    }
    panel.series.push_back(std::move(image));
    if (imu && imu->has[2 * a]) {
      PlotSeries series{PlotSeries::Style::kLine, "IMU", {40, 160, 60}, {}, {}, {}, {}};
      for (size_t k = 0; k < imu->times.size(); ++k) {
        if (imu->times[k] < frames.front().time || imu->times[k] > frames.back().time) continue;
        series.x.push_back(imu->times[k]);
        series.y.push_back(DegFromRad(imu->values[k](2 * a)));
      }
      panel.series.push_back(std::move(series));
    }
    panel.series.push_back(std::move(filtered));
    panels.push_back(std::move(panel));
  }
  WritePlot(path, panels);
}

void WriteOverlay(const std::string& path,
                  const GrayImage& image,
                  const CameraSphere& sphere,
                  const HorizonEstimate& estimate,
                  const std::optional<HorizonPrediction>& prediction,
                  const HorizonFrameResult& frame) {
  ImageOverlay overlay;
  overlay.marker_size_px = 3;
  std::vector<bool> inlier(estimate.candidates.size(), false);
  for (const int k : estimate.inliers) inlier[k] = true;
  for (size_t k = 0; k < estimate.candidates.size(); ++k) {
    if (estimate.candidates[k].camera != 0) continue;
    overlay.markers.push_back({estimate.candidates[k].point_px,
                               OverlayMarker::Shape::kCross,
                               inlier[k] ? PlotColor{40, 220, 40} : PlotColor{230, 210, 40}});
  }
  if (frame.has_line) {
    overlay.segments.push_back({frame.line.head<2>(), frame.line.tail<2>(), {255, 140, 0}});
  }
  if (prediction) {
    // The band's borders: the planes tilted by +-band about the horizontal direction.
    const Eigen::Vector3d up = prediction->up;
    for (const double sign : {-1.0, 1.0}) {
      const Eigen::Vector3d along = up.cross(Eigen::Vector3d::UnitZ()).normalized();
      const Eigen::Vector3d tilted = Eigen::AngleAxisd(sign * prediction->band_rad, along) * up;
      Eigen::Vector2d left, right;
      if (HorizonLineEndpoints(sphere, 0, tilted, &left, &right)) {
        overlay.segments.push_back({left, right, {60, 120, 255}});
      }
    }
  }
  overlay.legend.push_back({"gradient extrema", {230, 210, 40}});
  overlay.legend.push_back({"inliers", {40, 220, 40}});
  overlay.legend.push_back({"horizon (" + HorizonStatusName(frame.status) + ")", {255, 140, 0}});
  if (prediction) overlay.legend.push_back({"search band", {60, 120, 255}});
  WriteImageOverlay(path, image, overlay);
}

// The level frame's direction `up` of the sphere from a filter state or an IMU sample.
Eigen::Vector3d UpOf(double roll, double pitch) { return UpFromAttitude({roll, pitch, 0.0}); }

}  // namespace

HorizonControllerResult RunHorizonController(const HorizonControllerOptions& options,
                                             const StageProgressCallback& progress) {
  if (!options.detector.Check()) throw InputError("--Horizon.*: " + TakeOptionFailure());
  if (!options.heading.Check()) throw InputError("--Heading.*: " + TakeOptionFailure());
  if (!options.filter.Check()) throw InputError("--HorizonFilter.*: " + TakeOptionFailure());
  if (!(options.frame_interval_s > 0)) {
    throw InputError("--Horizon.frame_interval_s must be positive");
  }
  if (!(options.imu_angle_std_deg > 0) || !(options.imu_rate_std_deg > 0)) {
    throw InputError("--Horizon.imu_angle_std_deg and --Horizon.imu_rate_std_deg must be positive");
  }
  const fs::path dir(options.output_path);
  if (fs::exists(dir) && !fs::is_directory(dir)) {
    throw InputError("--output_path " + options.output_path + " is a file, not a folder");
  }
  if (!options.overwrite && fs::exists(dir / kCsvFile)) {
    throw InputError((dir / kCsvFile).string() +
                     " exists; pass --overwrite 1 to replace the results in " +
                     options.output_path);
  }

  const std::vector<std::string> names = ListImageFiles(options.image_path);
  const std::vector<double> times = ReadFrameTimes(options, names);
  std::optional<ImuTrack> imu;
  if (!options.imu_path.empty()) imu = ReadImu(options.imu_path);
  GrayImage first = ReadGrayImage((fs::path(options.image_path) / names.front()).string());
  const Camera camera = ChooseCamera(options, names, first.width, first.height);
  const CameraSphere sphere(camera);
  const int num_bins = NumAzimuthBins(sphere, options.heading);
  const double imu_angle_var = std::pow(RadFromDeg(options.imu_angle_std_deg), 2);
  const double imu_rate_var = std::pow(RadFromDeg(options.imu_rate_std_deg), 2);

  HorizonFilter filter(options.filter);
  HorizonControllerResult result;
  std::vector<HorizonFrameResult>& frames = result.frames;
  AzimuthSlices previous_slices, reference_slices;
  double previous_heading = 0, reference_heading = 0;
  double previous_heading_var = 0, reference_heading_var = 0;
  bool have_reference = false;
  std::optional<double> imu_heading_origin;
  int num_gated = 0, num_headings = 0;
  const ProgressCallback report = StageProgress(progress, "frames");
  if (!options.debug_path.empty()) fs::create_directories(options.debug_path);

  for (size_t i = 0; i < names.size(); ++i) {
    const std::string path = (fs::path(options.image_path) / names[i]).string();
    const GrayImage image = i == 0 ? std::move(first) : ReadGrayImage(path);
    if (image.width != camera.width || image.height != camera.height) {
      throw InputError(path + " is " + std::to_string(image.width) + "x" +
                       std::to_string(image.height) + ", the frames before it " +
                       std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                       " (one camera for all frames; put other sizes in another folder)");
    }
    HorizonFrameResult frame;
    frame.name = names[i];
    frame.time = times[i];
    const std::optional<Vector6d> imu_sample =
        imu ? imu->At(frame.time) : std::optional<Vector6d>();

    // The prediction: the filter's, else the IMU's roll and pitch.
    std::optional<HorizonPrediction> prediction;
    if (filter.IsInitialized()) {
      filter.Predict(frame.time);
      const Matrix6d& p = filter.Covariance();
      prediction =
          HorizonPrediction{UpOf(filter.State()(0), filter.State()(2)),
                            std::max(RadFromDeg(options.min_band_deg),
                                     options.band_sigmas * std::sqrt(std::max(p(0, 0), p(2, 2))))};
    } else if (imu_sample && imu->has[0] && imu->has[2]) {
      prediction =
          HorizonPrediction{UpOf((*imu_sample)(0), (*imu_sample)(2)),
                            std::max(RadFromDeg(options.min_band_deg),
                                     options.band_sigmas * RadFromDeg(options.imu_angle_std_deg))};
    }
    HorizonEstimate estimate = DetectHorizon({image}, sphere, options.detector, prediction);
    if (estimate.status == HorizonStatus::kNoHorizon && prediction) {
      estimate = DetectHorizon({image}, sphere, options.detector);  // the whole columns
    }
    frame.status = estimate.status;
    frame.num_inliers = static_cast<int>(estimate.inliers.size());
    const bool has_angles = estimate.status != HorizonStatus::kNoHorizon;
    if (has_angles) {
      frame.image.roll = estimate.attitude.roll;
      frame.image.pitch = estimate.attitude.pitch;
      frame.image_std.head<2>() = estimate.covariance.diagonal().cwiseSqrt().unaryExpr(
          [](double v) { return DegFromRad(v); });
      frame.line = LineOf(sphere, estimate.up, &frame.has_line);
    }

    // Heading: the shift against the reference frame, else against the previous one.
    const Attitude roll_pitch =
        has_angles ? estimate.attitude
                   : (filter.IsInitialized() ? Attitude{filter.State()(0), filter.State()(2), 0}
                                             : Attitude{});
    const AzimuthSlices slices =
        MakeAzimuthSlices(TraceVerticalCurves({image}, sphere, options.heading),
                          sphere,
                          roll_pitch,
                          num_bins,
                          options.heading);
    if (!have_reference) {
      // A new chain of headings: from 0 at the first frame, from the filter's after a gap.
      if (slices.num_crossings >= options.heading.min_crossings) {
        have_reference = true;
        reference_slices = previous_slices = slices;
        reference_heading = previous_heading = i == 0 ? 0.0 : filter.State()(4);
        reference_heading_var = previous_heading_var = i == 0 ? 0.0 : filter.Covariance()(4, 4);
        if (i == 0) {
          frame.heading_valid = true;  // the origin of the headings
          frame.image.heading = 0;
          frame.image_std(2) = 0;
        }
      }
    } else {
      AzimuthShift shift = EstimateAzimuthShift(reference_slices, slices, options.heading);
      double base = reference_heading, base_var = reference_heading_var;
      if (!shift.valid) {
        shift = EstimateAzimuthShift(previous_slices, slices, options.heading);
        base = previous_heading;
        base_var = previous_heading_var;
      }
      if (shift.valid) {
        frame.heading_valid = true;
        frame.image.heading = base + HeadingChangeFromShift(shift.shift_rad);
        const double variance = base_var + shift.std_rad * shift.std_rad;
        frame.image_std(2) = DegFromRad(std::sqrt(variance));
        if (base != reference_heading || base_var != reference_heading_var) {
          // The reference is lost: this frame becomes the next one.
          reference_slices = slices;
          reference_heading = frame.image.heading;
          reference_heading_var = variance;
        }
        previous_slices = slices;
        previous_heading = frame.image.heading;
        previous_heading_var = variance;
        ++num_headings;
      } else {
        have_reference = false;
      }
    }

    // The filter: started at the first frame, then the IMU's and the images' measurements.
    if (!filter.IsInitialized()) {
      Vector6d x0 = Vector6d::Zero();
      Matrix6d p0 = Matrix6d::Zero();
      p0.diagonal() << std::pow(RadFromDeg(20), 2), std::pow(RadFromDeg(20), 2),
          std::pow(RadFromDeg(20), 2), std::pow(RadFromDeg(20), 2), 1e-12,
          std::pow(RadFromDeg(10), 2);
      filter.Initialize(frame.time, x0, p0);
    }
    if (imu_sample) {
      FilterMeasurement measurement{"IMU", {}, Eigen::VectorXd(), Eigen::MatrixXd()};
      std::vector<double> values, variances;
      for (int k = 0; k < 6; ++k) {
        if (!imu->has[k]) continue;
        double value = (*imu_sample)(k);
        if (k == 4) {
          // The IMU's heading has its own origin: taken relative to its value at the first frame.
          if (!imu_heading_origin) imu_heading_origin = value;
          value = WrapAngle(value - *imu_heading_origin);
        }
        measurement.state_index.push_back(k);
        values.push_back(value);
        variances.push_back(k % 2 == 0 ? imu_angle_var : imu_rate_var);
      }
      if (!values.empty()) {
        measurement.value = Eigen::Map<Eigen::VectorXd>(values.data(), values.size());
        measurement.covariance =
            Eigen::Map<Eigen::VectorXd>(variances.data(), variances.size()).asDiagonal();
        num_gated += !filter.Update(measurement);
      }
    }
    if (has_angles) {
      FilterMeasurement measurement{"image roll, pitch",
                                    {0, 2},
                                    Eigen::Vector2d(frame.image.roll, frame.image.pitch),
                                    estimate.covariance};
      num_gated += !filter.Update(measurement);
    }
    if (frame.heading_valid && i > 0) {
      FilterMeasurement measurement{
          "image heading",
          {4},
          Eigen::VectorXd::Constant(1, frame.image.heading),
          Eigen::MatrixXd::Constant(1, 1, std::pow(RadFromDeg(frame.image_std(2)), 2))};
      num_gated += !filter.Update(measurement);
    }
    frame.filtered = filter.State();
    frame.filtered_covariance = filter.Covariance();
    bool filtered_found = false;
    frame.filtered_line =
        LineOf(sphere, UpOf(frame.filtered(0), frame.filtered(2)), &filtered_found);

    if (!options.debug_path.empty()) {
      WriteOverlay(
          (fs::path(options.debug_path) / (fs::path(names[i]).stem().string() + ".png")).string(),
          image,
          sphere,
          estimate,
          prediction,
          frame);
    }
    frames.push_back(std::move(frame));
    if (report) report(i + 1, names.size());
  }

  // Stabilised frames: each warped to the first frame's filtered attitude.
  if (!options.stabilized_path.empty()) {
    fs::create_directories(options.stabilized_path);
    const Eigen::Matrix3d target = CamFromLevel(
        {frames.front().filtered(0), frames.front().filtered(2), frames.front().filtered(4)});
    for (size_t i = 0; i < frames.size(); ++i) {
      const GrayImage image =
          ReadGrayImage((fs::path(options.image_path) / frames[i].name).string());
      const Eigen::Matrix3d cam_from_level =
          CamFromLevel({frames[i].filtered(0), frames[i].filtered(2), frames[i].filtered(4)});
      WriteImageOverlay(
          (fs::path(options.stabilized_path) / (fs::path(frames[i].name).stem().string() + ".png"))
              .string(),
          StabilizeFrame(image, camera, cam_from_level, target),
          ImageOverlay{});
    }
  }

  // Priors into the database, one transaction.
  std::string database_summary;
  if (!options.database_path.empty() && options.write_priors) {
    Database database(options.database_path, Database::OpenMode::kReadWrite);
    const DatabaseLayout& layout = database.Layout();
    if (!layout.images_have_priors && !layout.pose_priors_have_gravity) {
      throw InputError(options.database_path +
                       ": the schema has neither images.prior_qw..prior_qz (COLMAP 3.8/3.9) nor "
                       "pose_priors.gravity (COLMAP >= 4.0); pass --write_priors 0");
    }
    std::vector<std::pair<image_t, size_t>> targets;
    for (size_t i = 0; i < frames.size(); ++i) {
      if (const std::optional<Image> image = database.ReadImageWithName(frames[i].name)) {
        targets.emplace_back(image->image_id, i);
        const bool has_prior = layout.images_have_priors
                                   ? database.ReadImagePriorRotation(image->image_id).has_value()
                                   : database.ReadGravityPrior(image->image_id).has_value();
        if (has_prior && !options.overwrite) {
          throw InputError(options.database_path + ": image " + frames[i].name +
                           " already has a prior; pass --overwrite 1 to replace the priors");
        }
      }
    }
    std::string backup_path;
    if (options.backup && !targets.empty()) backup_path = database.Backup();
    Database::Transaction transaction(&database);
    int num_unmeasured_heading = 0;
    for (const auto& [image_id, i] : targets) {
      const HorizonFrameResult& f = frames[i];
      const Eigen::Matrix3d cam_from_level =
          CamFromLevel({f.filtered(0), f.filtered(2), f.filtered(4) - frames.front().filtered(4)});
      if (layout.images_have_priors) {
        database.WriteImagePriorRotation(image_id, Eigen::Quaterniond(cam_from_level));
      } else {
        database.WriteGravityPrior(image_id, cam_from_level * Eigen::Vector3d::UnitY());
      }
      num_unmeasured_heading += !f.heading_valid;
    }
    transaction.Commit();
    result.num_priors_written = static_cast<int>(targets.size());
    database_summary =
        "wrote " + std::to_string(targets.size()) + " " +
        (layout.images_have_priors
             ? "prior rotations (images.prior_qw..prior_qz: roll, pitch, heading from the first "
               "frame; level frame x right, y down)"
             : "gravity priors (pose_priors.gravity, the camera frame)") +
        " into " + options.database_path + " (" + std::to_string(frames.size() - targets.size()) +
        " frames not in the database" +
        (layout.images_have_priors && num_unmeasured_heading > 0
             ? ", " + std::to_string(num_unmeasured_heading) +
                   " without an image heading: the filter's"
             : std::string()) +
        (backup_path.empty() ? std::string() : ", backup " + backup_path) + ")\n";
  }

  fs::create_directories(dir);
  WriteTextFile((dir / kCsvFile).string(), CsvText(frames), "check --output_path");
  WriteAnglePlot((dir / kPlotFile).string(), frames, imu);

  int num_ok = 0, num_ambiguous = 0;
  for (const HorizonFrameResult& f : frames) {
    num_ok += f.status == HorizonStatus::kOk;
    num_ambiguous += f.status == HorizonStatus::kAmbiguous;
  }
  std::ostringstream summary;
  summary << frames.size() << " frames: horizon ok " << num_ok << ", ambiguous " << num_ambiguous
          << ", none " << frames.size() - num_ok - num_ambiguous << "; heading change measured in "
          << num_headings << " of " << frames.size() - 1 << "; " << num_gated
          << " measurements refused by the filter's gate" << (imu ? " (with the IMU)" : "") << "\n";
  summary << "wrote " << (dir / kCsvFile).string() << " and " << (dir / kPlotFile).string();
  if (!options.debug_path.empty()) summary << ", overlays in " << options.debug_path;
  if (!options.stabilized_path.empty())
    summary << ", stabilised frames in " << options.stabilized_path;
  summary << "\n" << database_summary;
  result.summary = summary.str();
  return result;
}

}  // namespace varcal
