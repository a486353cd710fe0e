set(FOLDER_NAME "util")
varcal_add_library(NAME varcal_util
  SRCS types.h enum_utils.h parallel.h logging.h logging.cc chi_square.h chi_square.cc text_file.h text_file.cc
  PUBLIC_LINK_LIBS Eigen3::Eigen glog::glog)
varcal_add_test(NAME types_test SRCS types_test.cc LINK_LIBS varcal_util)
varcal_add_test(NAME chi_square_test SRCS chi_square_test.cc LINK_LIBS varcal_util)
varcal_add_test(NAME text_file_test SRCS text_file_test.cc LINK_LIBS varcal_util)
