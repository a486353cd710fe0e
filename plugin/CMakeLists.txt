# The varcal executable: a thin command-line front end over the library.
varcal_add_library(NAME varcal_plugin
  SRCS
    option_manager.h option_manager.cc progress.h commands.h
    commands/commands.cc commands/export.cc commands/match.cc commands/refine.cc
    commands/rig.cc commands/compare.cc commands/import.cc commands/check.cc commands/calibrate.cc
    commands/horizon.cc
    commands/footprint.cc
    commands/detect.cc commands/shard.cc commands/merge.cc
  PUBLIC_LINK_LIBS varcal_controllers CLI11::CLI11)
target_include_directories(varcal_plugin PUBLIC ${PROJECT_SOURCE_DIR})
add_executable(varcal main.cc)
target_link_libraries(varcal PRIVATE varcal_plugin)
set_target_properties(varcal PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
