set(FOLDER_NAME "colmap_io")
varcal_add_library(NAME varcal_colmap_io
  SRCS database.h database.cc dataset_import.h dataset_import.cc sparse_model.h sparse_model.cc
    pairs_file.h pairs_file.cc rig_config.h rig_config.cc shard_database.h shard_database.cc
  PUBLIC_LINK_LIBS varcal_geometry varcal_util
  # OpenCV reads the datasets' YAML (cv::FileStorage) and image sizes, inside the .cc only.
  PRIVATE_LINK_LIBS SQLite::SQLite3 opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
varcal_add_test(NAME database_test SRCS database_test.cc
  LINK_LIBS varcal_colmap_io varcal_testing_database SQLite::SQLite3)
varcal_add_test(NAME sparse_model_test SRCS sparse_model_test.cc
  LINK_LIBS varcal_colmap_io varcal_testing)
# Runs the real `colmap` binary (skips when it is not on PATH or the opencv-doc images are absent).
varcal_add_test(NAME colmap_compat_test SRCS colmap_compat_test.cc
  LINK_LIBS varcal_colmap_io SQLite::SQLite3)
varcal_add_test(NAME pairs_file_test SRCS pairs_file_test.cc LINK_LIBS varcal_colmap_io varcal_testing)
varcal_add_test(NAME rig_config_test SRCS rig_config_test.cc
  LINK_LIBS varcal_colmap_io varcal_testing nlohmann_json::nlohmann_json)
