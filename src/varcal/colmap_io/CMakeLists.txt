set(FOLDER_NAME "colmap_io")
varcal_add_library(NAME varcal_colmap_io
  SRCS database.h database.cc
  PUBLIC_LINK_LIBS varcal_geometry varcal_util
  PRIVATE_LINK_LIBS SQLite::SQLite3)
varcal_add_test(NAME database_test SRCS database_test.cc LINK_LIBS varcal_colmap_io SQLite::SQLite3)
# Runs the real `colmap` binary (skips when it is not on PATH or the opencv-doc images are absent).
varcal_add_test(NAME colmap_compat_test SRCS colmap_compat_test.cc
  LINK_LIBS varcal_colmap_io SQLite::SQLite3)
