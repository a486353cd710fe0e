set(FOLDER_NAME "calibration")
# Intrinsic calibration (method.md section 6): from known 3-D points (DLT, decomposition, Gold
# Standard) and from images of a planar target; cameras and points only, never the database.
varcal_add_library(NAME varcal_calibration
  SRCS normalization.h normalization.cc
  PUBLIC_LINK_LIBS varcal_geometry varcal_util Eigen3::Eigen Ceres::ceres)
varcal_add_test(NAME normalization_test SRCS normalization_test.cc LINK_LIBS varcal_calibration)
