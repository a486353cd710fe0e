set(FOLDER_NAME "matching")
# Correlation matching of Harris corners (docs/method.md section 2): the matcher, the epipolar band
# of guided matching, the temporal loop consistency of a stereo rig and least-squares matching. The library itself needs no
# OpenCV; the tests and the benchmark use it to render, warp and read images.
varcal_add_library(NAME varcal_matching
  SRCS
    correlation_matcher.h correlation_matcher.cc
    epipolar_band.h epipolar_band.cc
    temporal_consistency.h temporal_consistency.cc
    least_squares_matching.h least_squares_matching.cc
    pair_frame.h pair_frame.cc
  PUBLIC_LINK_LIBS varcal_features varcal_geometry varcal_util Eigen3::Eigen)
# Synthetic images, real pairs with ground truth and judges of matches, for the tests and the
# benchmark only.
if(VARCAL_TESTS_ENABLED OR VARCAL_BENCHMARKS_ENABLED)
  varcal_add_library(NAME varcal_matching_evaluation
    SRCS matching_evaluation.h matching_evaluation.cc
    PUBLIC_LINK_LIBS varcal_matching
    PRIVATE_LINK_LIBS ${OpenCV_LIBS})
endif()
varcal_add_test(NAME correlation_matcher_test SRCS correlation_matcher_test.cc
  LINK_LIBS varcal_matching_evaluation varcal_testing ${OpenCV_LIBS})
varcal_add_test(NAME epipolar_band_test SRCS epipolar_band_test.cc
  LINK_LIBS varcal_matching_evaluation varcal_testing)
varcal_add_test(NAME temporal_consistency_test SRCS temporal_consistency_test.cc
  LINK_LIBS varcal_matching_evaluation varcal_testing)
varcal_add_test(NAME least_squares_matching_test SRCS least_squares_matching_test.cc
  LINK_LIBS varcal_matching_evaluation varcal_testing)
varcal_add_test(NAME pair_frame_test SRCS pair_frame_test.cc
  LINK_LIBS varcal_matching_evaluation varcal_testing ${OpenCV_LIBS})
varcal_add_test(NAME real_pairs_test SRCS real_pairs_test.cc
  LINK_LIBS varcal_matching_evaluation varcal_testing ${OpenCV_LIBS})
# Speed of the matcher and the measurements behind its defaults (a program, not a test).
varcal_add_benchmark(NAME matching_benchmark SRCS matching_benchmark.cc
  LINK_LIBS varcal_matching_evaluation varcal_testing benchmark::benchmark ${OpenCV_LIBS})
