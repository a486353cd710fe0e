// `varcal footprint` end to end: the planning mode against the closed form's published figures,
// a simulated survey with control points (GeoJSON read back by GDAL's ogrinfo when installed),
// bad input, and the COPR aerial photographs (skipped without ../shared/data).

#include "tests/e2e_utils.h"
#include "varcal/colmap_io/sparse_model.h"
#include "varcal/footprint/synthetic_survey.h"
#include "varcal/testing/test_utils.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// Rows of a CSV file (no quoted commas in these files) as maps from the header's names.
std::vector<std::map<std::string, std::string>> ReadCsv(const std::string& path) {
  std::istringstream stream(ReadFileBytes(path));
  std::string line;
  std::vector<std::string> header;
  std::vector<std::map<std::string, std::string>> rows;
  const auto split = [](const std::string& text) {
    std::vector<std::string> fields;
    std::stringstream s(text);
    for (std::string field; std::getline(s, field, ',');) fields.push_back(field);
    if (!text.empty() && text.back() == ',') fields.push_back("");
    return fields;
  };
  if (std::getline(stream, line)) header = split(line);
  while (std::getline(stream, line)) {
    const auto fields = split(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < header.size() && i < fields.size(); ++i) row[header[i]] = fields[i];
    rows.push_back(row);
  }
  return rows;
}

double Field(const std::map<std::string, std::string>& row, const std::string& name) {
  const auto it = row.find(name);
  return it == row.end() || it->second.empty() ? std::nan("") : std::stod(it->second);
}

bool OgrinfoAvailable() { return RunShell("command -v ogrinfo").status == 0; }

void WriteGcpList(const std::string& path,
                  const std::string& projection,
                  const std::vector<GcpObservation>& observations) {
  std::ofstream file(path);
  file << projection << "\n";
  file.precision(12);
  for (const auto& o : observations) {
    file << o.xyz.x() << "\t" << o.xyz.y() << "\t" << o.xyz.z() << "\t" << o.pixel.x() << "\t"
         << o.pixel.y() << "\t" << o.image_name << "\t" << o.name << "\n";
  }
}

const char kUtm11[] = "+proj=utm +zone=11 +ellps=WGS84 +datum=WGS84 +units=m +no_defs";

// The second case: 36 x 24 mm sensor of 3600 x 2400 pixels, 50 mm lens (5000 px), 100 m
// high, tilted 30 degrees.
TEST(Footprint, PlanningMode) {
  const std::string dir = CreateTestDir();
  const CommandResult result = RunVarcal(
      "footprint --camera_model PINHOLE --camera_params 5000,5000,1800,1200 --width 3600 "
      "--height 2400 --height_m 100 --tilt_deg 30 --output_path " +
      dir);
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("from 29.63 to 94.88 m along the view"), std::string::npos)
      << result.out;
  EXPECT_NE(result.out.find("2.309 cm across, 2.667 cm along"), std::string::npos) << result.out;
  EXPECT_NE(result.out.find("near edge 29.63 m (half-width 36.51 m), far edge 94.88 m "
                            "(half-width 48.26 m), principal point at 57.74 m"),
            std::string::npos)
      << result.out;
  const auto rows = ReadCsv(dir + "/footprints.csv");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_NEAR(Field(rows[0], "gsd_across"), 0.023094, 1e-6);
  EXPECT_NEAR(Field(rows[0], "gsd_along"), 0.026667, 1e-6);
  EXPECT_NEAR(Field(rows[0], "area"), (36.5102 + 48.2557) * (94.8823 - 29.6294), 0.05);
  EXPECT_TRUE(fs::exists(dir + "/coverage.png"));
  const json geojson = json::parse(ReadFileBytes(dir + "/footprints.geojson"));
  EXPECT_EQ(geojson["features"].size(), 1u);
  EXPECT_FALSE(geojson.contains("crs"));
  // The results stay unless asked.
  const CommandResult again = RunVarcal(
      "footprint --camera_model PINHOLE --camera_params 5000,5000,1800,1200 --width 3600 "
      "--height 2400 --height_m 100 --tilt_deg 30 --output_path " +
      dir);
  EXPECT_EQ(again.status, 2);
  EXPECT_NE(again.err.find("--overwrite 1"), std::string::npos) << again.err;
}

// A simulated survey (0.3 px of noise) with its control points: the leave-one-out errors are a
// few millimetres, the GSD that of 24 m at 1443 px (1.66 cm), and the GeoJSON is a UTM 11N layer
// of 12 polygons that GDAL reads.
TEST(Footprint, SimulatedSurveyWithControlPoints) {
  const std::string dir = CreateTestDir();
  const SyntheticSurvey survey = MakeSyntheticSurvey(SyntheticSurveyControlPoints(), 0.3, 11);
  WriteSparseModelText(survey.model, dir + "/sparse");
  WriteGcpList(dir + "/gcp_list.txt", kUtm11, survey.observations);
  const CommandResult result = RunVarcal("footprint --model_path " + dir + "/sparse --gcp_path " +
                                         dir + "/gcp_list.txt --output_path " + dir + "/out");
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("georeferenced by 8 control points"), std::string::npos) << result.out;
  const auto gcp_rows = ReadCsv(dir + "/out/gcp_report.csv");
  ASSERT_EQ(gcp_rows.size(), 8u);
  for (const auto& row : gcp_rows) {
    EXPECT_LT(Field(row, "loo_error"), 0.02) << row.at("name");
    // 3-D: the triangulated height is less certain than the position on the ground.
    EXPECT_LT(Field(row, "residual"), 0.03) << row.at("name");
  }
  const auto rows = ReadCsv(dir + "/out/footprints.csv");
  ASSERT_EQ(rows.size(), 12u);
  for (const auto& row : rows) {
    EXPECT_NEAR(Field(row, "height"), 24, 0.05);
    // 24 m / 1443 px at the nadir; tilts up to 6 degrees add at most 1 %.
    EXPECT_NEAR(Field(row, "gsd_across"), 24.0 / 1443, 0.02 * 24.0 / 1443);
    EXPECT_GE(Field(row, "overlap_count"), 3);
    // About 17.8 x 11.8 m: 1068 x 712 pixels of 1.66 cm.
    EXPECT_NEAR(Field(row, "area"), 17.76 * 11.84, 0.06 * 17.76 * 11.84);
  }
  const json geojson = json::parse(ReadFileBytes(dir + "/out/footprints.geojson"));
  EXPECT_EQ(geojson["crs"]["properties"]["name"], "urn:ogc:def:crs:EPSG::32611");
  ASSERT_EQ(geojson["features"].size(), 12u);
  const auto& ring = geojson["features"][0]["geometry"]["coordinates"][0];
  EXPECT_EQ(ring.front(), ring.back());
  EXPECT_NEAR(ring[0][0].get<double>(), 235260, 30);
  EXPECT_NEAR(ring[0][1].get<double>(), 3811210, 30);
  EXPECT_TRUE(fs::exists(dir + "/out/coverage.png"));
  if (!OgrinfoAvailable()) {
    GTEST_SKIP() << "ogrinfo (Debian's gdal-bin) not installed: the GeoJSON was not read by GDAL";
  }
  const CommandResult ogr = RunShell("ogrinfo -so -al " + dir + "/out/footprints.geojson");
  ASSERT_EQ(ogr.status, 0) << ogr.err;
  EXPECT_NE(ogr.out.find("Geometry: Polygon"), std::string::npos) << ogr.out;
  EXPECT_NE(ogr.out.find("Feature Count: 12"), std::string::npos) << ogr.out;
  EXPECT_NE(ogr.out.find("UTM zone 11N"), std::string::npos) << ogr.out;
  EXPECT_NE(ogr.out.find("gsd_across: Real"), std::string::npos) << ogr.out;
  EXPECT_NE(ogr.out.find("image_name: String"), std::string::npos) << ogr.out;
}

// The simulated survey with one control point's coordinate wrong by 1.44 m: varcal names it on
// stderr and in gcp_report.csv and keeps it; with --Footprint.gcp_drop_outliers 1 it is left out
// and the others' leave-one-out errors are a few millimetres again.
TEST(Footprint, SimulatedSurveyWithAWrongControlPoint) {
  const std::string dir = CreateTestDir();
  const SyntheticSurvey survey = MakeSyntheticSurvey(SyntheticSurveyControlPoints(), 0.3, 11);
  WriteSparseModelText(survey.model, dir + "/sparse");
  std::vector<GcpObservation> observations = survey.observations;
  for (auto& observation : observations) {
    if (observation.name == "gcp5") observation.xyz += Eigen::Vector3d(1.2, -0.8, 0);
  }
  WriteGcpList(dir + "/gcp_list.txt", kUtm11, observations);
  const std::string command =
      "footprint --model_path " + dir + "/sparse --gcp_path " + dir + "/gcp_list.txt";
  const CommandResult kept = RunVarcal(command + " --output_path " + dir + "/kept");
  ASSERT_EQ(kept.status, 0) << kept.err;
  EXPECT_NE(kept.err.find("1 of 8 control points disagree with the transform of the 7 that agree "
                          "within 0.500 (--Footprint.gcp_outlier_m): gcp5 1."),
            std::string::npos)
      << kept.err;
  EXPECT_NE(kept.out.find("georeferenced by 8 control points"), std::string::npos) << kept.out;
  for (const auto& row : ReadCsv(dir + "/kept/gcp_report.csv")) {
    EXPECT_EQ(row.at("outlier"), row.at("name") == "gcp5" ? "1" : "0") << row.at("name");
    EXPECT_EQ(row.at("dropped"), "0") << row.at("name");
    if (row.at("name") == "gcp5") {
      EXPECT_NEAR(Field(row, "consensus_residual"), 1.4422, 0.05);
    }
  }

  const CommandResult dropped =
      RunVarcal(command + " --Footprint.gcp_drop_outliers 1 --output_path " + dir + "/dropped");
  ASSERT_EQ(dropped.status, 0) << dropped.err;
  EXPECT_NE(dropped.err.find(": gcp5 1."), std::string::npos) << dropped.err;
  EXPECT_NE(dropped.err.find("left out of the transform"), std::string::npos) << dropped.err;
  EXPECT_NE(dropped.out.find("georeferenced by 7 control points"), std::string::npos)
      << dropped.out;
  for (const auto& row : ReadCsv(dir + "/dropped/gcp_report.csv")) {
    if (row.at("name") == "gcp5") {
      EXPECT_EQ(row.at("dropped"), "1");
      EXPECT_EQ(row.at("used"), "0");
      EXPECT_NEAR(Field(row, "loo_error"), 1.4422, 0.02);
    } else {
      EXPECT_LT(Field(row, "loo_error"), 0.02) << row.at("name");
    }
  }
}

// Without control points: the plane fitted to the model's points, lengths in model units (the
// survey's 24 m are 1.68 units at its scale of 0.07).
TEST(Footprint, SimulatedSurveyWithoutControlPoints) {
  const std::string dir = CreateTestDir();
  const SyntheticSurvey survey = MakeSyntheticSurvey({}, 0, 12);
  WriteSparseModelText(survey.model, dir + "/sparse");
  const CommandResult result = RunVarcal("footprint --model_path " + dir +
                                         "/sparse --Footprint.grid_m 0.05 --output_path " + dir);
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("lengths in model units"), std::string::npos) << result.out;
  for (const auto& row : ReadCsv(dir + "/footprints.csv")) {
    EXPECT_NEAR(Field(row, "height"), 24 * 0.07, 1e-6);
  }
  EXPECT_FALSE(fs::exists(dir + "/gcp_report.csv"));
}

TEST(Footprint, BadInput) {
  const std::string dir = CreateTestDir();
  SyntheticSurvey survey = MakeSyntheticSurvey(SyntheticSurveyControlPoints(), 0, 13);
  WriteSparseModelText(survey.model, dir + "/sparse");
  const std::string model = " --model_path " + dir + "/sparse --output_path " + dir + "/out";

  std::vector<GcpObservation> unknown = survey.observations;
  unknown[2].image_name = "IMG_0999.jpg";
  WriteGcpList(dir + "/unknown.txt", kUtm11, unknown);
  ExpectBadInput("footprint" + model + " --gcp_path " + dir + "/unknown.txt", "IMG_0999.jpg");

  std::vector<GcpObservation> two;
  for (const auto& o : survey.observations) {
    if (o.name == "gcp0" || o.name == "gcp1") two.push_back(o);
  }
  WriteGcpList(dir + "/two.txt", kUtm11, two);
  ExpectBadInput("footprint" + model + " --gcp_path " + dir + "/two.txt", "3 are needed");

  const SyntheticSurvey line =
      MakeSyntheticSurvey({{-10, -6, 0}, {0, -1, 0}, {10, 4, 0}, {4, 1, 0}}, 0, 13);
  WriteGcpList(dir + "/line.txt", kUtm11, line.observations);
  ExpectBadInput("footprint" + model + " --gcp_path " + dir + "/line.txt", "one line");

  // Every camera turned upside down: they look away from the plane of the points.
  SparseModel away = survey.model;
  const Rigid3d flip(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
                     Eigen::Vector3d::Zero());
  for (auto& [id, image] : away.images) image.cam_from_world = flip * image.cam_from_world;
  WriteSparseModelText(away, dir + "/away");
  ExpectBadInput("footprint --model_path " + dir + "/away --output_path " + dir + "/out",
                 "looks away");

  ExpectBadInput("footprint" + model + " --Footprint.gcp_outlier_m -1",
                 "--Footprint.gcp_outlier_m");
  ExpectBadInput(
      "footprint" + model + " --Footprint.gcp_outlier_m 0 --Footprint.gcp_drop_outliers 1",
      "--Footprint.gcp_drop_outliers");
  ExpectBadInput("footprint --output_path " + dir + "/out", "either --model_path");
  ExpectBadInput("footprint" + model + " --camera_model PINHOLE", "either --model_path");
  ExpectBadInput("footprint --model_path " + dir + "/none --output_path " + dir + "/out", "none");
  ExpectBadInput("footprint" + model + " --gcp_path " + dir + "/none.txt", "none.txt");
  ExpectBadInput(
      "footprint --camera_model PINHOLE --camera_params 5000,5000 --width 3600 --height 2400 "
      "--height_m 100 --tilt_deg 30 --output_path " +
          dir + "/out",
      "PINHOLE");
  ExpectBadInput(
      "footprint --camera_model PINHOLE --camera_params 5000,5000,1800,1200 --width 3600 "
      "--height 2400 --height_m 100 --tilt_deg 95 --output_path " +
          dir + "/out",
      "--tilt_deg");
  EXPECT_FALSE(fs::exists(dir + "/out/footprints.geojson"));
}

// The COPR kite photographs (../shared/data/footprint_copr_aerial): the committed model of
// tests/data/footprint_copr_model (how it was made: its README.md) georeferenced by the data's
// control points, IMG_0031.jpg's observations left out (its list is known to be wrong). The
// figures are those measured on this model (README, "varcal footprint"), with a margin: a guard
// against regressions, not the targets, which this model misses.
constexpr size_t kCoprNumLoo = 9;         // 8 points seen twice or more, gcp01 seen once
constexpr double kCoprMedianLimit = 2.0;  // m; measured 1.81
constexpr double kCoprMaxLimit = 4.5;     // m; measured 4.29 (gcp06)
constexpr double kCoprGsdLow = 0.0110;    // m; measured 1.13-1.86 cm across
constexpr double kCoprGsdHigh = 0.0190;
constexpr int kCoprMinInside = 23;  // of 24 observations; measured 23

TEST(Footprint, CoprAerialPhotographs) {
  const auto aerial = SharedDataset("footprint_copr_aerial");
  if (!aerial) GTEST_SKIP() << "no ../shared/data/footprint_copr_aerial";
  const std::string dir = CreateTestDir();
  const CommandResult result =
      RunVarcal("footprint --model_path " + SourceDir() + "/tests/data/footprint_copr_model " +
                "--gcp_path " + *aerial + "/gcp_list.txt --gcp_exclude_images IMG_0031.jpg " +
                "--output_path " + dir);
  ASSERT_EQ(result.status, 0) << result.err;
  std::map<std::string, double> loo;
  for (const auto& row : ReadCsv(dir + "/gcp_report.csv")) {
    const double error = Field(row, "loo_error");
    if (std::isfinite(error)) loo[row.at("name")] = error;
  }
  ASSERT_EQ(loo.size(), kCoprNumLoo);
  std::vector<double> errors;
  for (const auto& [name, error] : loo) errors.push_back(error);
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], kCoprMedianLimit) << result.out;
  EXPECT_LT(errors.back(), kCoprMaxLimit) << result.out;
  for (const auto& row : ReadCsv(dir + "/footprints.csv")) {
    EXPECT_GT(Field(row, "gsd_across"), kCoprGsdLow) << row.at("image_name");
    EXPECT_LT(Field(row, "gsd_across"), kCoprGsdHigh) << row.at("image_name");
  }
  int inside = 0;
  const auto observations = ReadCsv(dir + "/gcp_observations.csv");
  for (const auto& row : observations) inside += row.at("inside_footprint") == "1" ? 1 : 0;
  EXPECT_GE(inside, kCoprMinInside) << observations.size();
  // The consistency check (0.5 m) names the four points that the other four put furthest from
  // their surveyed positions (measured: gcp06 3.93 m, gcp03 2.06, gcp08 1.63, gcp07 1.57).
  EXPECT_NE(
      result.err.find("4 of 8 control points disagree with the transform of the 4 that agree"),
      std::string::npos)
      << result.err;
  const std::set<std::string> kCoprOutliers = {"gcp03", "gcp06", "gcp07", "gcp08"};
  for (const auto& row : ReadCsv(dir + "/gcp_report.csv")) {
    if (row.at("outlier").empty()) continue;
    EXPECT_EQ(row.at("outlier"), kCoprOutliers.count(row.at("name")) > 0 ? "1" : "0")
        << row.at("name");
    if (kCoprOutliers.count(row.at("name")) > 0) {
      EXPECT_GT(Field(row, "consensus_residual"), 1.5) << row.at("name");
    }
  }
}

}  // namespace
}  // namespace varcal
