set(FOLDER_NAME "pipeline")
# Two-view matching of an image pair, end to end (corners, correlation matching, relative pose,
# guided rounds in the epipolar band), temporal loops over a stereo sequence, and a picture of its
# matches. OpenCV is used privately, for drawing and writing that picture only.
varcal_add_library(NAME varcal_pipeline
  SRCS
    two_view_matching.h two_view_matching.cc
    pose_support.h pose_support.cc
    stereo_sequence.h stereo_sequence.cc
    debug_image.h debug_image.cc
  PUBLIC_LINK_LIBS varcal_features varcal_matching varcal_estimation varcal_geometry varcal_util
  PRIVATE_LINK_LIBS opencv_core opencv_imgproc opencv_imgcodecs)
# The tests render scenes and read photographs with the matcher's evaluation helpers.
varcal_add_test(NAME two_view_matching_test SRCS two_view_matching_test.cc
  LINK_LIBS varcal_pipeline varcal_matching_evaluation varcal_testing)
varcal_add_test(NAME stereo_sequence_test SRCS stereo_sequence_test.cc
  LINK_LIBS varcal_pipeline varcal_matching_evaluation varcal_testing)
varcal_add_test(NAME debug_image_test SRCS debug_image_test.cc
  LINK_LIBS varcal_pipeline varcal_matching_evaluation varcal_testing ${OpenCV_LIBS})
