set(FOLDER_NAME "consistency")
# Checks of two-view covariances that need no ground truth: rotation loops of image triplets (with
# the correlation of pairs that share corners) and split halves of each pair's inliers.
varcal_add_library(NAME varcal_consistency
  SRCS consistency_check.h consistency_check.cc
  PUBLIC_LINK_LIBS varcal_estimation varcal_geometry varcal_util)
varcal_add_test(NAME consistency_check_test SRCS consistency_check_test.cc
  LINK_LIBS varcal_consistency varcal_testing)
