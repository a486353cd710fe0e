#include "varcal/colmap_io/rig_config.h"

#include "varcal/testing/test_utils.h"

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace varcal {
namespace {

using Names = std::vector<std::pair<std::string, std::string>>;

TEST(FindRigImagePrefixes, CommonEndingCutAtASeparator) {
  const RigImagePrefixes euroc = FindRigImagePrefixes(
      {{"cam0/data/1403715273262142976.png", "cam1/data/1403715273262142976.png"},
       {"cam0/data/1403715273312143104.png", "cam1/data/1403715273312143104.png"}});
  EXPECT_EQ(euroc.problem, "");
  EXPECT_EQ(euroc.left, "cam0");
  EXPECT_EQ(euroc.right, "cam1");
  // "L/left01.jpg" / "R/right01.jpg": the common ending "t01.jpg" is cut back to ".jpg", which
  // leaves "L/left01" and "R/right01", different for every pair: not one prefix per camera.
  EXPECT_NE(
      FindRigImagePrefixes({{"L/left01.jpg", "R/right01.jpg"}, {"L/left02.jpg", "R/right02.jpg"}})
          .problem,
      "");
  const RigImagePrefixes folders =
      FindRigImagePrefixes({{"L/01.jpg", "R/01.jpg"}, {"L/02.jpg", "R/02.jpg"}});
  EXPECT_EQ(folders.problem, "");
  EXPECT_EQ(folders.left, "L");
  EXPECT_EQ(folders.right, "R");
}

TEST(FindRigImagePrefixes, NamesThatCannotBeGrouped) {
  // Two snapshots with the same name after the prefix.
  EXPECT_NE(FindRigImagePrefixes({{"L/01.jpg", "R/01.jpg"}, {"L/01.jpg", "R/01.jpg"}})
                .problem.find("same name after the prefix"),
            std::string::npos);
  // A prefix inside the other camera's names ("L" in "RL/..."): COLMAP would mix them up.
  EXPECT_NE(FindRigImagePrefixes({{"L/01.jpg", "RL/01.jpg"}}).problem.find("prefix occurs"),
            std::string::npos);
}

TEST(WriteRigConfig, ColmapsFormat) {
  const std::string path = CreateTestDir() + "/rig_config.json";
  const Rigid3d right_from_left(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY())),
      Eigen::Vector3d(-0.11, 0.001, 0.002));
  WriteRigConfig(path, 1, "cam0", 2, "cam1", right_from_left);
  const nlohmann::json rigs = nlohmann::json::parse(std::ifstream(path));
  ASSERT_EQ(rigs.size(), 1u);
  EXPECT_EQ(rigs[0]["ref_camera_id"], 1);
  const auto& cameras = rigs[0]["cameras"];
  ASSERT_EQ(cameras.size(), 2u);
  EXPECT_EQ(cameras[0]["image_prefix"], "cam0");
  EXPECT_EQ(cameras[0]["rel_qvec"], (std::vector<double>{1, 0, 0, 0}));
  EXPECT_EQ(cameras[1]["camera_id"], 2);
  EXPECT_EQ(cameras[1]["rel_tvec"], (std::vector<double>{-0.11, 0.001, 0.002}));  // 17 digits
  EXPECT_DOUBLE_EQ(cameras[1]["rel_qvec"][0].get<double>(), right_from_left.rotation.w());
  EXPECT_DOUBLE_EQ(cameras[1]["rel_qvec"][2].get<double>(), right_from_left.rotation.y());
}

}  // namespace
}  // namespace varcal
