set(FOLDER_NAME "util")
varcal_add_library(NAME varcal_util
  SRCS types.h logging.h logging.cc
  PUBLIC_LINK_LIBS Eigen3::Eigen glog::glog)
varcal_add_test(NAME types_test SRCS types_test.cc LINK_LIBS varcal_util)
