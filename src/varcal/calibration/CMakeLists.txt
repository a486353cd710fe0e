set(FOLDER_NAME "calibration")
# Intrinsic calibration (method.md section 6): from known 3-D points (DLT, decomposition, Gold
# Standard) and from images of a planar target; cameras and points only, never the database.
varcal_add_library(NAME varcal_calibration
  SRCS
    normalization.h normalization.cc
    camera_matrix.h camera_matrix.cc
    gold_standard.h gold_standard.cc
    points_file.h points_file.cc
    corner_refinement.h corner_refinement.cc
    projection_uncertainty.h projection_uncertainty.cc
    chessboard.h chessboard.cc
    planar_calibration.h planar_calibration.cc
  PUBLIC_LINK_LIBS varcal_features varcal_geometry varcal_util Eigen3::Eigen Ceres::ceres
  # OpenCV finds and refines board corners, inside the .cc files only.
  PRIVATE_LINK_LIBS opencv_core opencv_imgproc opencv_calib3d)
varcal_add_test(NAME normalization_test SRCS normalization_test.cc LINK_LIBS varcal_calibration)
varcal_add_test(NAME camera_matrix_test SRCS camera_matrix_test.cc
  LINK_LIBS varcal_calibration varcal_testing)
varcal_add_test(NAME gold_standard_test SRCS gold_standard_test.cc LINK_LIBS varcal_calibration)
varcal_add_test(NAME points_file_test SRCS points_file_test.cc
  LINK_LIBS varcal_calibration varcal_testing)
varcal_add_test(NAME corner_refinement_test SRCS corner_refinement_test.cc
  LINK_LIBS varcal_calibration)
varcal_add_test(NAME projection_uncertainty_test SRCS projection_uncertainty_test.cc
  LINK_LIBS varcal_calibration)
varcal_add_test(NAME chessboard_test SRCS chessboard_test.cc
  LINK_LIBS varcal_calibration varcal_testing opencv_core opencv_imgcodecs opencv_imgproc)
varcal_add_test(NAME planar_calibration_test SRCS planar_calibration_test.cc
  LINK_LIBS varcal_calibration varcal_testing ${OpenCV_LIBS})
# Speed against cv::calibrateCamera on the opencv-doc corners (a program, not a test).
varcal_add_benchmark(NAME planar_calibration_benchmark SRCS planar_calibration_benchmark.cc
  LINK_LIBS varcal_calibration benchmark::benchmark ${OpenCV_LIBS})
