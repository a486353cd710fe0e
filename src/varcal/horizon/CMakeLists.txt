set(FOLDER_NAME "horizon")
# Roll, pitch and heading of image sequences from the horizon and the shoreline, fused with an
# optional inertial unit by a Kalman filter (docs/method.md section 8). Knows images and cameras,
# not the database. OpenCV inside the .cc files only (smoothing, FFTs, warping).
varcal_add_library(NAME varcal_horizon
  SRCS
    attitude.h attitude.cc
    camera_sphere.h camera_sphere.cc
    horizon_detector.h horizon_detector.cc
    horizon_filter.h horizon_filter.cc
    heading.h heading.cc
    synthetic_sea.h synthetic_sea.cc
    stabilization.h stabilization.cc
  PUBLIC_LINK_LIBS varcal_features varcal_geometry varcal_util Eigen3::Eigen
  PRIVATE_LINK_LIBS opencv_core opencv_imgproc)
if(VARCAL_TESTS_ENABLED)
  # The sea frames' ground truth and line errors, for the tests of the detector and the command.
  varcal_add_library(NAME varcal_horizon_test_utils
    SRCS horizon_test_utils.h horizon_test_utils.cc
    PUBLIC_LINK_LIBS varcal_testing Eigen3::Eigen PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json)
endif()
varcal_add_test(NAME horizon_detector_test SRCS horizon_detector_test.cc
  LINK_LIBS varcal_horizon varcal_horizon_test_utils)
varcal_add_test(NAME horizon_filter_test SRCS horizon_filter_test.cc LINK_LIBS varcal_horizon)
varcal_add_test(NAME heading_test SRCS heading_test.cc LINK_LIBS varcal_horizon)
# Frames per second of the horizon and the heading (a program, not a test).
varcal_add_benchmark(NAME horizon_benchmark SRCS horizon_benchmark.cc
  LINK_LIBS varcal_horizon varcal_testing benchmark::benchmark)
