# The varcal executable: a thin command-line front end over the library.
varcal_add_library(NAME varcal_plugin
  SRCS
    option_manager.h option_manager.cc pairs_file.h pairs_file.cc progress.h parallel.h two_view_results.h two_view_results.cc pose_json.h pose_json.cc commands.h
    commands/commands.cc commands/export.cc commands/match.cc commands/refine.cc
    commands/rig.cc commands/compare.cc commands/import.cc commands/check.cc
  PUBLIC_LINK_LIBS varcal_controllers varcal_colmap_io varcal_pipeline varcal_fusion varcal_plot CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(varcal_plugin PUBLIC ${PROJECT_SOURCE_DIR})
add_executable(varcal main.cc)
target_link_libraries(varcal PRIVATE varcal_plugin)
set_target_properties(varcal PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
