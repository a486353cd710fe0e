set(FOLDER_NAME "estimation")
varcal_add_library(NAME varcal_estimation
  SRCS
    relative_pose_ransac.h relative_pose_ransac.cc
    relative_pose.h relative_pose.cc
  PUBLIC_LINK_LIBS varcal_geometry varcal_util Eigen3::Eigen Ceres::ceres Threads::Threads)
varcal_add_test(NAME relative_pose_ransac_test SRCS relative_pose_ransac_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
varcal_add_test(NAME relative_pose_test SRCS relative_pose_test.cc
  LINK_LIBS varcal_estimation varcal_testing)
