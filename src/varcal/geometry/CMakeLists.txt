set(FOLDER_NAME "geometry")
varcal_add_library(NAME varcal_geometry
  SRCS rigid3.h camera_models.h camera_models.cc camera_models_templated.h
  PUBLIC_LINK_LIBS varcal_util Eigen3::Eigen)
varcal_add_test(NAME rigid3_test SRCS rigid3_test.cc LINK_LIBS varcal_geometry varcal_testing)
varcal_add_test(NAME camera_models_test SRCS camera_models_test.cc
  LINK_LIBS varcal_geometry ${OpenCV_LIBS})
varcal_add_test(NAME camera_models_templated_test SRCS camera_models_templated_test.cc
  LINK_LIBS varcal_geometry Ceres::ceres)
