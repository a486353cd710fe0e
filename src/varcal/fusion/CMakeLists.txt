set(FOLDER_NAME "fusion")
# Combination of many pairs' estimates of one rig (method.md sections 4 and 5).
varcal_add_library(NAME varcal_fusion
  SRCS pose_fusion.h pose_fusion.cc fusion_math.h fusion_math.cc rig_fusion.h rig_fusion.cc
  PUBLIC_LINK_LIBS varcal_estimation varcal_geometry varcal_util)
if(VARCAL_TESTS_ENABLED)
  # Simulated rig sequences shared by the fusion tests.
  varcal_add_library(NAME varcal_fusion_test_utils
    SRCS fusion_test_utils.h fusion_test_utils.cc
    PUBLIC_LINK_LIBS varcal_fusion varcal_testing)
endif()
varcal_add_test(NAME fusion_math_test SRCS fusion_math_test.cc
  LINK_LIBS varcal_fusion varcal_testing)
varcal_add_test(NAME pose_fusion_test SRCS pose_fusion_test.cc
  LINK_LIBS varcal_fusion_test_utils)
varcal_add_test(NAME vergence_calibration_test SRCS vergence_calibration_test.cc
  LINK_LIBS varcal_fusion_test_utils)
varcal_add_test(NAME rig_fusion_test SRCS rig_fusion_test.cc LINK_LIBS varcal_fusion_test_utils)
