set(FOLDER_NAME "controllers")
# The work of each command: options in, results and report files out, progress through a callback.
# The one layer that joins the algorithms to the database (colmap_io).
varcal_add_library(NAME varcal_controllers
  SRCS consistency_controller.h consistency_controller.cc compare_controller.h compare_controller.cc
  PUBLIC_LINK_LIBS varcal_consistency varcal_colmap_io varcal_plot varcal_util
  PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json)
