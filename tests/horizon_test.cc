// varcal horizon end to end: the real sea frames against their ground-truth lines (with and
// without the filter), a simulated sequence with an IMU (images alone, IMU alone, fused), the
// priors written into a COLMAP 3.8 database (prior rotations) and a 4.x one (gravity) and read
// back, and bad input.

#include "tests/e2e_utils.h"
#include "varcal/colmap_io/database.h"
#include "varcal/horizon/camera_sphere.h"
#include "varcal/horizon/horizon_test_utils.h"
#include "varcal/horizon/synthetic_sea.h"
#include "varcal/testing/synthetic_database.h"
#include "varcal/testing/test_utils.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sqlite3.h>

namespace varcal {
namespace {

namespace fs = std::filesystem;

// horizon.csv as rows of named fields.
std::vector<std::map<std::string, std::string>> ReadHorizonCsv(const std::string& path) {
  std::ifstream stream(path);
  std::vector<std::string> header;
  std::vector<std::map<std::string, std::string>> rows;
  for (std::string line; std::getline(stream, line);) {
    std::vector<std::string> fields;
    std::stringstream split(line);
    for (std::string field; std::getline(split, field, ',');) fields.push_back(field);
    if (header.empty()) {
      header = fields;
      continue;
    }
    std::map<std::string, std::string> row;
    for (size_t k = 0; k < header.size() && k < fields.size(); ++k) row[header[k]] = fields[k];
    rows.push_back(row);
  }
  return rows;
}

double Number(const std::map<std::string, std::string>& row, const std::string& name) {
  return std::stod(row.at(name));
}

// The sea frames in time order through the command: the errors of the image's lines and of the
// filtered ones (printed for the note; bounds at what is reached, see horizon_detector_test).
TEST(Horizon, SeaFramesThroughTheCommand) {
  const std::optional<std::string> dir = SeaFramesDir();
  if (!dir) GTEST_SKIP() << "horizon_infml_hdd_sea not found (VARCAL_SHARED_DATA)";
  const std::string out = CreateTestDir();
  const CommandResult result = RunVarcal("horizon --image_path " + *dir + "/images --output_path " +
                                         out + " --Horizon.fov_deg 30");
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_TRUE(fs::exists(out + "/horizon.png"));
  const std::map<std::string, BorderLine> truth =
      ReadSeaGroundTruth(*dir + "/horizon_ground_truth.jsonl", 384);
  const auto rows = ReadHorizonCsv(out + "/horizon.csv");
  ASSERT_EQ(rows.size(), 466u);
  for (const std::string prefix : {"", "filtered_"}) {
    std::vector<double> angles, positions;
    for (const auto& row : rows) {
      const BorderLine line{{Number(row, prefix + "line_x0"), Number(row, prefix + "line_y0")},
                            {Number(row, prefix + "line_x1"), Number(row, prefix + "line_y1")}};
      const bool found = std::isfinite(line.left.y()) && std::isfinite(line.right.y());
      angles.push_back(found ? LineAngleErrorDeg(line, truth.at(row.at("image"))) : 90.0);
      positions.push_back(found ? LinePositionErrorPx(line, truth.at(row.at("image"))) : 288.0);
    }
    const LineErrorSummary summary = SummarizeLineErrors(angles, positions);
    std::cout << "sea frames, " << (prefix.empty() ? "images" : "filtered") << ": "
              << summary.ToString() << "\n";
    EXPECT_LE(summary.median_angle_deg, 0.19);
    EXPECT_LE(summary.median_position_px, 1.05);
    EXPECT_GE(summary.fraction_within, 0.84);
  }
}

struct SimulatedSequence {
  std::string image_dir;
  std::string imu_path;
  std::string times_path;
  std::vector<std::string> names;
  std::vector<BuoyMotionSample> truth;
  std::vector<Vector6d> imu;  // as written, radians
  Camera camera;
};

// Frames of the rendered sea (256 x 192, 40 degrees) from the buoy model, 16-bit PNG; an IMU with
// noise (0.5 deg, 0.1 deg/s) and a bias (0.3 deg) at the frames' times.
SimulatedSequence MakeSequence(const std::string& dir, int num_frames) {
  SimulatedSequence sequence;
  sequence.image_dir = dir + "/images";
  fs::create_directories(sequence.image_dir);
  sequence.camera = PinholeFromFieldOfView(256, 192, 40);
  const SeaScene scene = MakeSeaScene(21);
  Vector6d start;
  start << RadFromDeg(2), 0, RadFromDeg(-1), 0, RadFromDeg(5), 0;
  sequence.truth = SimulateBuoyMotion(HorizonFilterOptions{}, start, 0.2, num_frames, 5);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> normal;
  std::ofstream imu(sequence.imu_path = dir + "/imu.csv");
  std::ofstream times(sequence.times_path = dir + "/times.csv");
  imu << "time,roll,pitch,roll_rate,pitch_rate\n";
  times << "image,time\n";
  for (int i = 0; i < num_frames; ++i) {
    const Vector6d& x = sequence.truth[i].state;
    const GrayImage image = RenderSeaFrame(
        scene, sequence.camera, CamFromLevel({x(0), x(2), x(4)}), sequence.truth[i].time, 50 + i);
    cv::Mat picture(image.height, image.width, CV_16U);
    for (int y = 0; y < image.height; ++y) {
      for (int c = 0; c < image.width; ++c) {
        picture.at<uint16_t>(y, c) = cv::saturate_cast<uint16_t>(image.At(c, y) * 65535.0 / 255.0);
      }
    }
    char name[32];
    std::snprintf(name, sizeof(name), "frame%03d.png", i);
    sequence.names.push_back(name);
    cv::imwrite(sequence.image_dir + "/" + name, picture);
    Vector6d reading;
    reading << x(0) + RadFromDeg(0.3 + 0.5 * normal(rng)), x(1) + RadFromDeg(0.1 * normal(rng)),
        x(2) + RadFromDeg(0.3 + 0.5 * normal(rng)), x(3) + RadFromDeg(0.1 * normal(rng)), 0, 0;
    sequence.imu.push_back(reading);
    imu << sequence.truth[i].time << "," << DegFromRad(reading(0)) << "," << DegFromRad(reading(2))
        << "," << DegFromRad(reading(1)) << "," << DegFromRad(reading(3)) << "\n";
    times << name << "," << sequence.truth[i].time << "\n";
  }
  return sequence;
}

std::string CameraArguments(const Camera& camera) {
  std::ostringstream params;
  params.precision(17);
  for (size_t k = 0; k < camera.params.size(); ++k) params << (k ? "," : "") << camera.params[k];
  return " --ImageReader.camera_model PINHOLE --ImageReader.camera_params " + params.str();
}

// Roll and pitch RMS errors of the images alone, of the IMU alone and fused; the heading change
// against the truth within a tenth of a pixel's angle per frame.
TEST(Horizon, SimulatedSequenceWithImu) {
  const std::string dir = CreateTestDir();
  const SimulatedSequence sequence = MakeSequence(dir, 40);
  const std::string common = "horizon --image_path " + sequence.image_dir + " --times_path " +
                             sequence.times_path + CameraArguments(sequence.camera);
  const CommandResult result =
      RunVarcal(common + " --output_path " + dir + "/out --imu_path " + sequence.imu_path +
                " --Horizon.imu_angle_std_deg 0.6 --Horizon.imu_rate_std_deg 0.1");
  ASSERT_EQ(result.status, 0) << result.err;
  const auto rows = ReadHorizonCsv(dir + "/out/horizon.csv");
  ASSERT_EQ(rows.size(), sequence.names.size());
  double image_sq = 0, imu_sq = 0, fused_sq = 0, worst_heading_px = 0;
  int count = 0;
  const double pixel_deg = DegFromRad(1.0 / sequence.camera.MeanFocalLength());
  for (size_t i = 0; i < rows.size(); ++i) {
    const Vector6d& x = sequence.truth[i].state;
    for (const int a : {0, 2}) {
      const std::string name = a == 0 ? "roll" : "pitch";
      image_sq += std::pow(Number(rows[i], name + "_deg") - DegFromRad(x(a)), 2);
      imu_sq += std::pow(DegFromRad(sequence.imu[i](a) - x(a)), 2);
      fused_sq += std::pow(Number(rows[i], "filtered_" + name + "_deg") - DegFromRad(x(a)), 2);
      ++count;
    }
    if (i > 0) {
      const double change = Number(rows[i], "heading_deg") - Number(rows[i - 1], "heading_deg");
      const double truth = DegFromRad(x(4) - sequence.truth[i - 1].state(4));
      worst_heading_px = std::max(worst_heading_px, std::abs(change - truth) / pixel_deg);
    }
  }
  const double image_rms = std::sqrt(image_sq / count), imu_rms = std::sqrt(imu_sq / count),
               fused_rms = std::sqrt(fused_sq / count);
  std::cout << "simulated sequence, roll and pitch RMS: images " << image_rms << " deg, IMU "
            << imu_rms << " deg, fused " << fused_rms << " deg; heading change worst error "
            << worst_heading_px << " px\n";
  EXPECT_LT(fused_rms, imu_rms);
  EXPECT_LT(fused_rms, 1.1 * image_rms);
  EXPECT_LT(worst_heading_px, 0.1);
}

// The priors of a 3.8 database: one transaction, read back; refused a second time without
// --overwrite.
TEST(Horizon, PriorsIntoAColmapDatabase) {
  const std::string dir = CreateTestDir();
  const SimulatedSequence sequence = MakeSequence(dir, 6);
  const std::string database_path = dir + "/database.db";
  {
    Database database(database_path, Database::OpenMode::kCreate);
    Database::Transaction transaction(&database);
    Camera camera = sequence.camera;
    camera.camera_id = database.WriteCamera(camera);
    for (const std::string& name : sequence.names) database.WriteImage({0, name, camera.camera_id});
    transaction.Commit();
  }
  const std::string arguments = "horizon --image_path " + sequence.image_dir + " --times_path " +
                                sequence.times_path + " --database_path " + database_path +
                                " --backup 0 --output_path " + dir + "/out";
  const CommandResult result = RunVarcal(arguments);
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("wrote 6 prior rotations"), std::string::npos) << result.out;
  const auto rows = ReadHorizonCsv(dir + "/out/horizon.csv");
  const Database database(database_path, Database::OpenMode::kReadOnly);
  for (size_t i = 0; i < rows.size(); ++i) {
    const std::optional<Image> image = database.ReadImageWithName(sequence.names[i]);
    ASSERT_TRUE(image);
    const std::optional<Eigen::Quaterniond> prior =
        database.ReadImagePriorRotation(image->image_id);
    ASSERT_TRUE(prior);
    const Eigen::Matrix3d expected =
        CamFromLevel({RadFromDeg(Number(rows[i], "filtered_roll_deg")),
                      RadFromDeg(Number(rows[i], "filtered_pitch_deg")),
                      RadFromDeg(Number(rows[i], "filtered_heading_deg") -
                                 Number(rows[0], "filtered_heading_deg"))});
    EXPECT_LT((prior->toRotationMatrix() - expected).norm(), 1e-5);
    // Against the truth: the simulated attitude, heading from the first frame's.
    const Vector6d& x = sequence.truth[i].state;
    const Eigen::Matrix3d truth = CamFromLevel({x(0), x(2), x(4) - sequence.truth[0].state(4)});
    EXPECT_LT(DegFromRad(Eigen::AngleAxisd(prior->toRotationMatrix() * truth.transpose()).angle()),
              0.1);
  }
  const CommandResult again = RunVarcal(arguments + " --overwrite 1 --write_priors 1");
  EXPECT_EQ(again.status, 0) << again.err;
  const CommandResult refused = RunVarcal(arguments + "2");
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("already has a prior"), std::string::npos) << refused.err;
}

// One SQL statement on the database at `path` (a blob of doubles bound to ?1 when given); the
// first column of the first row as an integer (-1: no row).
int64_t ExecSql(const std::string& path,
                const std::string& sql,
                const std::vector<double>& blob = {}) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK) << path;
  sqlite3_stmt* stmt = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr), SQLITE_OK)
      << sql << ": " << sqlite3_errmsg(db);
  if (!blob.empty()) {
    sqlite3_bind_blob(
        stmt, 1, blob.data(), static_cast<int>(blob.size() * sizeof(double)), SQLITE_TRANSIENT);
  }
  const int rc = sqlite3_step(stmt);
  EXPECT_TRUE(rc == SQLITE_ROW || rc == SQLITE_DONE) << sql << ": " << sqlite3_errmsg(db);
  const int64_t value = rc == SQLITE_ROW ? sqlite3_column_int64(stmt, 0) : -1;
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return value;
}

// The gravity priors of a COLMAP 4.x database (the 4.1.1 schema, with pose_priors.gravity; its
// images written by varcal) through the command: one row per image, the gravity in the camera
// frame of the filtered roll and pitch, within 0.1 deg of the simulated truth; the position of a
// row already there kept.
TEST(Horizon, GravityPriorsIntoAColmap4Database) {
  const std::string dir = CreateTestDir();
  const SimulatedSequence sequence = MakeSequence(dir, 6);
  const std::string database_path = dir + "/database.db";
  CreateColmap411Schema(database_path);
  camera_t camera_id = 0;
  {
    Database database(database_path, Database::OpenMode::kReadWrite);
    ASSERT_TRUE(database.Layout().pose_priors_have_gravity);
    ASSERT_FALSE(database.Layout().images_have_priors);
    Database::Transaction transaction(&database);
    camera_id = database.WriteCamera(sequence.camera);
    for (const std::string& name : sequence.names) database.WriteImage({0, name, camera_id});
    transaction.Commit();
  }
  const image_t first_id = [&] {
    const Database database(database_path, Database::OpenMode::kReadOnly);
    return database.ReadImageWithName(sequence.names[0])->image_id;
  }();
  ExecSql(database_path,
          "INSERT INTO pose_priors(corr_data_id, corr_sensor_id, corr_sensor_type, position, "
          "coordinate_system) VALUES(" +
              std::to_string(first_id) + ", " + std::to_string(camera_id) + ", 0, ?1, 1)",
          {1, 2, 3});

  const CommandResult result = RunVarcal(
      "horizon --image_path " + sequence.image_dir + " --times_path " + sequence.times_path +
      " --database_path " + database_path + " --backup 0 --output_path " + dir + "/out");
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("wrote 6 gravity priors"), std::string::npos) << result.out;
  const auto rows = ReadHorizonCsv(dir + "/out/horizon.csv");
  ASSERT_EQ(rows.size(), sequence.names.size());
  const Database database(database_path, Database::OpenMode::kReadOnly);
  for (size_t i = 0; i < rows.size(); ++i) {
    const std::optional<Image> image = database.ReadImageWithName(sequence.names[i]);
    ASSERT_TRUE(image);
    const std::optional<Eigen::Vector3d> gravity = database.ReadGravityPrior(image->image_id);
    ASSERT_TRUE(gravity) << sequence.names[i];
    EXPECT_NEAR(gravity->norm(), 1.0, 1e-12);
    // Down in the camera: the level frame's y axis (heading plays no part).
    const Eigen::Vector3d expected =
        CamFromLevel({RadFromDeg(Number(rows[i], "filtered_roll_deg")),
                      RadFromDeg(Number(rows[i], "filtered_pitch_deg")),
                      0.0}) *
        Eigen::Vector3d::UnitY();
    EXPECT_LT((*gravity - expected).norm(), 1e-5) << sequence.names[i];
    const Vector6d& x = sequence.truth[i].state;
    const Eigen::Vector3d truth = CamFromLevel({x(0), x(2), 0.0}) * Eigen::Vector3d::UnitY();
    EXPECT_LT(DegFromRad(std::acos(std::min(1.0, gravity->dot(truth)))), 0.1) << sequence.names[i];
  }
  EXPECT_EQ(ExecSql(database_path, "SELECT COUNT(*) FROM pose_priors"), 6);
  EXPECT_EQ(ExecSql(database_path,
                    "SELECT COUNT(*) FROM pose_priors WHERE corr_sensor_type = 0 AND "
                    "corr_sensor_id = " +
                        std::to_string(camera_id)),
            6);
  EXPECT_EQ(ExecSql(database_path,
                    "SELECT length(position) FROM pose_priors WHERE corr_data_id = " +
                        std::to_string(first_id)),
            24);
  EXPECT_EQ(ExecSql(database_path,
                    "SELECT coordinate_system FROM pose_priors WHERE corr_data_id = " +
                        std::to_string(first_id)),
            1);
}

TEST(Horizon, BadInputExitsWithTwo) {
  const std::string dir = CreateTestDir();
  const SimulatedSequence sequence = MakeSequence(dir, 3);
  const std::string base = "horizon --image_path " + sequence.image_dir + " --output_path " + dir +
                           "/out" + CameraArguments(sequence.camera);
  auto expect_error = [](const std::string& arguments, const std::string& words) {
    const CommandResult result = RunVarcal(arguments);
    EXPECT_EQ(result.status, 2) << arguments << "\n" << result.err;
    EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
    EXPECT_NE(result.err.find(words), std::string::npos) << result.err;
  };
  fs::create_directories(dir + "/empty");
  expect_error(
      "horizon --image_path " + dir + "/empty --output_path " + dir + "/o --Horizon.fov_deg 30",
      "empty");
  expect_error("horizon --image_path " + sequence.image_dir + " --output_path " + dir + "/o",
               "needs a camera");
  std::ofstream(dir + "/no_time.csv") << "stamp,roll\n0,1\n";
  expect_error(base + " --imu_path " + dir + "/no_time.csv", "no 'time' column");
  std::ofstream(dir + "/backwards.csv") << "time,roll\n0,1\n2,1\n1,1\n";
  expect_error(base + " --imu_path " + dir + "/backwards.csv", "times must increase");
  std::ofstream(dir + "/times.csv")
      << "image,time\nframe000.png,0\nframe001.png,2\nframe002.png,1\n";
  expect_error(base + " --times_path " + dir + "/times.csv", "is not after");
  expect_error("horizon --image_path " + sequence.image_dir + " --output_path " + dir +
                   "/o --ImageReader.camera_model OPENCV --ImageReader.camera_params "
                   "200,200,128,96,-2.5,0,0,0",
               "cannot be computed");
  // A frame of another size.
  cv::imwrite(sequence.image_dir + "/frame999.png", cv::Mat(100, 120, CV_8U, cv::Scalar(50)));
  expect_error(base, "frame999.png is 120x100");
  EXPECT_FALSE(fs::exists(dir + "/out/horizon.csv"));
}

}  // namespace
}  // namespace varcal
