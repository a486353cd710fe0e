// varcal import: EuRoC (the real excerpt when ../shared/data is there, and a generated one), a
// plain folder and the list format give the cameras, images and pairs the inputs say; bad inputs
// exit 2 with one line and create no database.

#include "tests/e2e_utils.h"
#include "varcal/colmap_io/database.h"
#include "varcal/testing/test_utils.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

namespace fs = std::filesystem;

void WriteText(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::vector<std::string> lines;
  std::ifstream file(path);
  for (std::string line; std::getline(file, line);) lines.push_back(line);
  return lines;
}

// A grey PGM image of the given size (any content: import reads only the size).
void WritePgm(const std::string& path, int width, int height) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream file(path, std::ios::binary);
  file << "P5\n" << width << " " << height << "\n255\n" << std::string(width * height, '\x80');
}

std::string SensorYaml(const std::string& distortion_model, const std::string& t_bs_row1) {
  return "%YAML:1.0\n"
         "sensor_type: camera\n"
         "T_BS:\n  cols: 4\n  rows: 4\n"
         "  data: [" +
         t_bs_row1 +
         ",\n"
         "         0.0, 1.0, 0.0, 0.0,\n         0.0, 0.0, 1.0, 0.0,\n"
         "         0.0, 0.0, 0.0, 1.0]\n"
         "rate_hz: 20\nresolution: [64, 48]\ncamera_model: pinhole\n"
         "intrinsics: [50.0, 51.0, 31.5, 23.5] #fu, fv, cu, cv\n"
         "distortion_model: " +
         distortion_model + "\ndistortion_coefficients: [-0.1, 0.01, 0.001, -0.002]\n";
}

// A two-camera EuRoC layout with three stereo frames, cam1 0.1 m to the right of cam0 (body =
// cam0), and one frame of cam1 listed in data.csv whose file is absent.
std::string MakeEurocLike(const std::string& dir, const std::string& distortion_model) {
  const std::string root = dir + "/euroc";
  WriteText(root + "/cam0/sensor.yaml", SensorYaml(distortion_model, "1.0, 0.0, 0.0, 0.0"));
  WriteText(root + "/cam1/sensor.yaml", SensorYaml(distortion_model, "1.0, 0.0, 0.0, 0.1"));
  for (const char* camera : {"cam0", "cam1"}) {
    std::string csv = "#timestamp [ns],filename\n";
    for (const char* t : {"1000", "2000", "3000"}) {
      csv += std::string(t) + "," + t + ".png\n";
      WritePgm(root + "/" + camera + "/data/" + t + ".png", 64, 48);
    }
    if (std::string(camera) == "cam1") csv += "4000,4000.png\n";
    WriteText(root + "/" + camera + "/data.csv", csv);
  }
  return root;
}

// Runs a bad import and checks: exit 2, one line containing `expected_words`, no database.
void ExpectBadImport(const std::string& arguments,
                     const std::string& database_path,
                     const std::string& expected_words) {
  const CommandResult result =
      RunVarcal("import " + arguments + " --database_path " + database_path);
  EXPECT_EQ(result.status, 2) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_NE(result.err.find(expected_words), std::string::npos)
      << "expected '" << expected_words << "' in: " << result.err;
  EXPECT_FALSE(fs::exists(database_path));
}

TEST(Import, RealEurocGivesTheSensorYamlCameras) {
  const auto dataset = SharedDataset("euroc_v1_01_stereo");
  if (!dataset) GTEST_SKIP() << "../shared/data/euroc_v1_01_stereo absent";
  const std::string& euroc = *dataset;
  const std::string dir = CreateTestDir();
  const CommandResult result =
      RunVarcal("import --format euroc --input_path " + euroc + " --database_path " + dir +
                "/db.db --pairs_path " + dir + "/pairs.txt --reference_path " + dir + "/ref.json");
  ASSERT_EQ(result.status, 0) << result.err;

  const Database database(dir + "/db.db", Database::OpenMode::kReadOnly);
  const std::vector<Camera> cameras = database.ReadAllCameras();
  ASSERT_EQ(cameras.size(), 2u);
  // cam0/sensor.yaml and cam1/sensor.yaml, principal point + 0.5.
  const std::vector<std::vector<double>> expected = {
      {458.654, 457.296, 367.715, 248.875, -0.28340811, 0.07395907, 0.00019359, 1.76187114e-05},
      {457.587, 456.134, 380.499, 255.738, -0.28368365, 0.07451284, -0.00010473, -3.55590700e-05}};
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(cameras[k].model_id, CameraModelId::kOpenCV);
    EXPECT_EQ(cameras[k].width, 752);
    EXPECT_EQ(cameras[k].height, 480);
    EXPECT_TRUE(cameras[k].has_prior_focal_length);
    ASSERT_EQ(cameras[k].params.size(), 8u);
    for (int i = 0; i < 8; ++i) EXPECT_NEAR(cameras[k].params[i], expected[k][i], 1e-12) << k;
  }
  const std::vector<Image> images = database.ReadAllImages();
  EXPECT_EQ(images.size(), 190u);  // 95 frames of each camera have files
  const std::vector<std::string> pairs = ReadLines(dir + "/pairs.txt");
  ASSERT_EQ(pairs.size(), 95u);
  std::string previous;
  for (const auto& line : pairs) {
    std::istringstream stream(line);
    std::string name0, name1;
    stream >> name0 >> name1;
    ASSERT_EQ(name0.substr(0, 10), "cam0/data/") << line;
    ASSERT_EQ(name1, "cam1/" + name0.substr(5)) << line;  // the same timestamp
    EXPECT_GT(name0, previous);                           // time order
    EXPECT_TRUE(fs::exists(euroc + "/" + name0));
    previous = name0;
    EXPECT_LT(database.ReadImageWithName(name0)->image_id,
              database.ReadImageWithName(name1)->image_id);
  }
  // The reference extrinsic of ../shared/data/README.md.
  const auto reference = nlohmann::json::parse(ReadFileBytes(dir + "/ref.json"))["cam1_from_cam0"];
  const std::vector<double> rotation_deg = {-0.8073, 0.0206, -0.1326};
  const std::vector<double> t = {-0.110074, 0.000399, -0.000854};
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(reference["rotation_vector_deg"][k].get<double>(), rotation_deg[k], 1e-4);
    EXPECT_NEAR(reference["tvec"][k].get<double>(), t[k], 1e-6);
  }

  // varcal match accepts the imported database as it is (images registered, no keypoints).
  WriteText(dir + "/two.txt", pairs[0] + "\n" + pairs[1] + "\n");
  const CommandResult match =
      RunVarcal("match --database_path " + dir + "/db.db --image_path " + euroc + " --pairs_path " +
                dir + "/two.txt --num_threads 2");
  EXPECT_EQ(match.status, 0) << match.err;
}

TEST(Import, GeneratedEurocAndReferenceExtrinsic) {
  const std::string dir = CreateTestDir();
  const std::string euroc = MakeEurocLike(dir, "radial-tangential");
  const CommandResult result =
      RunVarcal("import --format euroc --input_path " + euroc + " --database_path " + dir +
                "/db.db --pairs_path " + dir + "/pairs.txt --reference_path " + dir + "/ref.json");
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("1 images listed by the dataset are absent"), std::string::npos)
      << result.out;
  const Database database(dir + "/db.db", Database::OpenMode::kReadOnly);
  const std::vector<Camera> cameras = database.ReadAllCameras();
  ASSERT_EQ(cameras.size(), 2u);
  EXPECT_EQ(cameras[0].params,
            (std::vector<double>{50.0, 51.0, 32.0, 24.0, -0.1, 0.01, 0.001, -0.002}));
  const std::vector<Image> images = database.ReadAllImages();
  ASSERT_EQ(images.size(), 6u);
  // Ids by (timestamp, camera).
  EXPECT_EQ(images[0].name, "cam0/data/1000.png");
  EXPECT_EQ(images[1].name, "cam1/data/1000.png");
  EXPECT_EQ(images[5].name, "cam1/data/3000.png");
  EXPECT_EQ(images[1].camera_id, cameras[1].camera_id);
  EXPECT_EQ(ReadLines(dir + "/pairs.txt"),
            (std::vector<std::string>{"cam0/data/1000.png cam1/data/1000.png",
                                      "cam0/data/2000.png cam1/data/2000.png",
                                      "cam0/data/3000.png cam1/data/3000.png"}));
  // cam1 at x = 0.1 m in the body (= cam0) frame: x_in_cam1 = x_in_cam0 - (0.1, 0, 0).
  const auto reference = nlohmann::json::parse(ReadFileBytes(dir + "/ref.json"))["cam1_from_cam0"];
  EXPECT_NEAR(reference["tvec"][0].get<double>(), -0.1, 1e-15);
  EXPECT_NEAR(reference["rotation_angle_deg"].get<double>(), 0, 1e-12);

  // An existing database is refused, then replaced with --overwrite 1 (after a backup).
  const std::string again =
      "import --format euroc --input_path " + euroc + " --database_path " + dir + "/db.db";
  const CommandResult refused = RunVarcal(again);
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("--overwrite 1"), std::string::npos) << refused.err;
  const CommandResult replaced = RunVarcal(again + " --overwrite 1");
  EXPECT_EQ(replaced.status, 0) << replaced.err;
  EXPECT_NE(replaced.out.find("backup of the old database"), std::string::npos) << replaced.out;
}

TEST(Import, FolderWithOneCameraAndSequentialPairs) {
  const std::string dir = CreateTestDir();
  for (const char* name : {"a/1.pgm", "a/2.pgm", "b/3.PGM", "b/4.pgm"}) {
    WritePgm(dir + "/images/" + name, 40, 30);
  }
  WriteText(dir + "/images/notes.txt", "not an image");
  const std::string options = "--format folder --image_path " + dir +
                              "/images --ImageReader.camera_model PINHOLE "
                              "--ImageReader.camera_params 40,41,20,15 --pairs_path " +
                              dir + "/pairs.txt";
  const std::string base = "import " + options + " --database_path ";
  CommandResult result = RunVarcal(base + dir + "/seq.db --pairs sequential --overlap 2");
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_EQ(ReadLines(dir + "/pairs.txt"),
            (std::vector<std::string>{"a/1.pgm a/2.pgm",
                                      "a/1.pgm b/3.PGM",
                                      "a/2.pgm b/3.PGM",
                                      "a/2.pgm b/4.pgm",
                                      "b/3.PGM b/4.pgm"}));
  {
    const Database database(dir + "/seq.db", Database::OpenMode::kReadOnly);
    const std::vector<Camera> cameras = database.ReadAllCameras();
    ASSERT_EQ(cameras.size(), 1u);
    EXPECT_EQ(cameras[0].model_id, CameraModelId::kPinhole);
    EXPECT_EQ(cameras[0].width, 40);
    EXPECT_EQ(cameras[0].height, 30);
    EXPECT_EQ(cameras[0].params, (std::vector<double>{40, 41, 20, 15}));
    EXPECT_EQ(database.ReadAllImages().size(), 4u);
  }
  result = RunVarcal(base + dir + "/all.db");
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_EQ(ReadLines(dir + "/pairs.txt").size(), 6u);  // exhaustive: 4 * 3 / 2

  // One camera needs one image size; the parameters must fit the model.
  WritePgm(dir + "/images/b/5.pgm", 41, 30);
  ExpectBadImport(options, dir + "/bad.db", "unlike");
  fs::remove(dir + "/images/b/5.pgm");
  ExpectBadImport("--format folder --image_path " + dir +
                      "/images --ImageReader.camera_model OPENCV --ImageReader.camera_params 1,2,3",
                  dir + "/bad.db",
                  "OPENCV takes 8 parameters, 3 given");
}

// A folder of symbolic links to images kept elsewhere (as a user links a subset of a sequence):
// the images are named by the links, not by their targets ("../store/1.pgm").
TEST(Import, FolderOfSymbolicLinksKeepsTheLinksNames) {
  const std::string dir = CreateTestDir();
  fs::create_directories(dir + "/links");
  for (const char* name : {"1.pgm", "2.pgm"}) {
    WritePgm(dir + "/store/" + name, 40, 30);
    fs::create_symlink(dir + "/store/" + name, dir + "/links/frame_" + name);
  }
  const CommandResult result =
      RunVarcal("import --format folder --image_path " + dir +
                "/links --ImageReader.camera_model PINHOLE --ImageReader.camera_params 40,41,20,15 "
                "--pairs_path " +
                dir + "/pairs.txt --database_path " + dir + "/links.db");
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_EQ(ReadLines(dir + "/pairs.txt"), (std::vector<std::string>{"frame_1.pgm frame_2.pgm"}));
}

TEST(Import, ListFormat) {
  const std::string dir = CreateTestDir();
  WriteText(dir + "/list.txt",
            "# two cameras\n"
            "camera L OPENCV 64 48 50 51 32 24 -0.1 0.01 0.001 -0.002\n"
            "camera R\tPINHOLE 64 48 52 53 31 23   # a comment\n"
            "\n"
            "image left/1.png L\n"
            "image right/1.png R\n"
            "image left/2.png L\n"
            "pair right/1.png left/2.png\n"
            "pair left/1.png right/1.png\n");
  const CommandResult result =
      RunVarcal("import --format list --input_path " + dir + "/list.txt --database_path " + dir +
                "/db.db --pairs_path " + dir + "/pairs.txt");
  ASSERT_EQ(result.status, 0) << result.err;
  const Database database(dir + "/db.db", Database::OpenMode::kReadOnly);
  const std::vector<Camera> cameras = database.ReadAllCameras();
  ASSERT_EQ(cameras.size(), 2u);
  EXPECT_EQ(cameras[1].model_id, CameraModelId::kPinhole);
  EXPECT_EQ(cameras[1].params, (std::vector<double>{52, 53, 31, 23}));
  const std::vector<Image> images = database.ReadAllImages();
  ASSERT_EQ(images.size(), 3u);
  EXPECT_EQ(images[1].name, "right/1.png");
  EXPECT_EQ(images[1].camera_id, cameras[1].camera_id);
  EXPECT_EQ(images[2].camera_id, cameras[0].camera_id);
  // Pairs as listed, in the list's order and orientation.
  EXPECT_EQ(ReadLines(dir + "/pairs.txt"),
            (std::vector<std::string>{"right/1.png left/2.png", "left/1.png right/1.png"}));

  // Without pair lines: every pair.
  WriteText(dir + "/nopairs.txt",
            "camera c PINHOLE 64 48 50 50 32 24\nimage a.png c\nimage b.png c\nimage c.png c\n");
  ASSERT_EQ(RunVarcal("import --format list --input_path " + dir + "/nopairs.txt --database_path " +
                      dir + "/db2.db --pairs_path " + dir + "/pairs2.txt")
                .status,
            0);
  EXPECT_EQ(ReadLines(dir + "/pairs2.txt").size(), 3u);
}

TEST(Import, BadInputsExitTwoWithOneLine) {
  const std::string dir = CreateTestDir();
  const std::string db = dir + "/db.db";

  // EuRoC: a missing sensor.yaml, an unknown distortion model.
  const std::string euroc = MakeEurocLike(dir, "radial-tangential");
  fs::remove(euroc + "/cam1/sensor.yaml");
  ExpectBadImport("--format euroc --input_path " + euroc, db, "cam1/sensor.yaml not found");
  const std::string equidistant = MakeEurocLike(dir + "/eq", "equidistant");
  ExpectBadImport("--format euroc --input_path " + equidistant,
                  db,
                  "distortion_model 'equidistant' is not supported");
  WriteText(equidistant + "/cam0/sensor.yaml", "%YAML:1.0\nresolution: [64, 48\n");
  ExpectBadImport("--format euroc --input_path " + equidistant, db, "cam0/sensor.yaml");
  ExpectBadImport("--format euroc --input_path " + dir + "/none", db, "not found");

  // List: each kind of bad line names its line.
  const std::vector<std::pair<std::string, std::string>> bad_lists = {
      {"camera c PINHOLE 64 48 50 50 32\n", "line 1: PINHOLE takes 4 parameters, 3 given"},
      {"camera c FISHEYE_X 64 48 1 2 3\n", "line 1: camera model 'FISHEYE_X'"},
      {"camera c PINHOLE 64 -48 50 50 32 24\n", "line 1: height '-48'"},
      {"camera c PINHOLE 64 48 50 50 32 24\nimage a.png d\n", "line 2: camera 'd'"},
      {"camera c PINHOLE 64 48 50 50 32 24\nimage a.png c\npair a.png b.png\n",
       "line 3: image 'b.png'"},
      {"camera c PINHOLE 64 48 50 x 32 24\n", "line 1: camera parameter 'x'"},
      {"imag a.png c\n", "line 1: unknown record 'imag'"},
      {"# nothing\n", "no 'image' lines"},
  };
  for (const auto& [text, words] : bad_lists) {
    WriteText(dir + "/bad.txt", text);
    ExpectBadImport("--format list --input_path " + dir + "/bad.txt", db, words);
  }
  // With --image_path, the images must exist.
  WriteText(dir + "/bad.txt", "camera c PINHOLE 64 48 50 50 32 24\nimage a.png c\n");
  ExpectBadImport(
      "--format list --input_path " + dir + "/bad.txt --image_path " + dir, db, "not in");
  ExpectBadImport("--format tum --input_path " + dir, db, "--format tum is unknown");
}

}  // namespace
}  // namespace varcal
