set(FOLDER_NAME "controllers")
# The work of each command: options in, results and report files out, progress through a callback.
# The one layer that joins the algorithms to the database (colmap_io).
varcal_add_library(NAME varcal_controllers
  SRCS
    two_view_results.h two_view_results.cc pose_json.h pose_json.cc
    import_controller.h import_controller.cc
    match_controller.h match_controller.cc
    refine_controller.h refine_controller.cc
    detect_controller.h detect_controller.cc
    shard_controller.h shard_controller.cc
    merge_controller.h merge_controller.cc
    rig_report.h rig_report.cc rig_controller.h rig_controller.cc
    consistency_controller.h consistency_controller.cc
    compare_controller.h compare_controller.cc
    export_controller.h export_controller.cc
    calibrate_controller.h calibrate_controller.cc
    horizon_controller.h horizon_controller.cc
    footprint_controller.h footprint_controller.cc
  PUBLIC_LINK_LIBS varcal_calibration varcal_horizon varcal_footprint varcal_pipeline varcal_fusion varcal_consistency varcal_colmap_io varcal_plot
    varcal_util nlohmann_json::nlohmann_json)
varcal_add_test(NAME refine_controller_test SRCS refine_controller_test.cc
  LINK_LIBS varcal_controllers varcal_testing_database)
varcal_add_test(NAME rig_controller_test SRCS rig_controller_test.cc
  LINK_LIBS varcal_controllers varcal_testing_database varcal_fusion_test_utils)
varcal_add_test(NAME match_controller_test SRCS match_controller_test.cc
  LINK_LIBS varcal_controllers varcal_testing)
varcal_add_test(NAME calibrate_controller_test SRCS calibrate_controller_test.cc
  LINK_LIBS varcal_controllers varcal_testing opencv_core opencv_imgcodecs)
varcal_add_test(NAME consistency_controller_test SRCS consistency_controller_test.cc
  LINK_LIBS varcal_controllers varcal_testing_database)
varcal_add_test(NAME shard_controller_test SRCS shard_controller_test.cc
  LINK_LIBS varcal_controllers varcal_testing)
varcal_add_test(NAME merge_controller_test SRCS merge_controller_test.cc
  LINK_LIBS varcal_controllers varcal_testing_database SQLite::SQLite3)
