set(FOLDER_NAME "fusion")
# Combination of many pairs' estimates of one rig (method.md sections 4 and 5).
varcal_add_library(NAME varcal_fusion
  SRCS pose_fusion.h pose_fusion.cc
  PUBLIC_LINK_LIBS varcal_estimation varcal_geometry varcal_util)
