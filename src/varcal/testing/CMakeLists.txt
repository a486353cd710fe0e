set(FOLDER_NAME "testing")
# Synthetic scenes, shared by unit tests, end-to-end tests and benchmarks.
varcal_add_library(NAME varcal_testing
  SRCS synthetic_two_view.h synthetic_two_view.cc pose_error.h pose_error.cc random_draws.h test_utils.h
    test_utils.cc
  PUBLIC_LINK_LIBS varcal_geometry varcal_util GTest::gtest)
# COLMAP databases of synthetic scenes, for the controllers' tests and the end-to-end tests.
varcal_add_library(NAME varcal_testing_database
  SRCS synthetic_database.h synthetic_database.cc
  PUBLIC_LINK_LIBS varcal_testing varcal_colmap_io
  PRIVATE_LINK_LIBS SQLite::SQLite3)
if(VARCAL_TESTS_ENABLED)
  add_library(varcal_testing_main STATIC gtest_main.cc)
  target_link_libraries(varcal_testing_main PUBLIC varcal_testing GTest::gtest GTest::gmock)
endif()
varcal_add_test(NAME synthetic_two_view_test SRCS synthetic_two_view_test.cc LINK_LIBS varcal_testing)
