set(FOLDER_NAME "footprint")
# Where images lie on a ground plane (method.md section 7): the tilted pinhole's trapezoid in closed
# form, footprints by casting the border's rays through any camera model, the ground plane,
# georeferencing by control points, GSD, overlaps and coverage (Boost.Geometry, header-only, in
# coverage.cc only).
varcal_add_library(NAME varcal_footprint
  SRCS closed_form.h closed_form.cc ground_plane.h ground_plane.cc ray_casting.h ray_casting.cc
    georeference.h georeference.cc coverage.h coverage.cc
  PUBLIC_LINK_LIBS varcal_colmap_io varcal_geometry varcal_util Eigen3::Eigen
  PRIVATE_LINK_LIBS Boost::headers)
if(VARCAL_TESTS_ENABLED)
  # A simulated aerial survey shared by the footprint tests.
  varcal_add_library(NAME varcal_footprint_test_utils
    SRCS synthetic_survey.h synthetic_survey.cc
    PUBLIC_LINK_LIBS varcal_footprint PRIVATE_LINK_LIBS varcal_testing)
endif()
varcal_add_test(NAME closed_form_test SRCS closed_form_test.cc LINK_LIBS varcal_footprint)
varcal_add_test(NAME ray_casting_test SRCS ray_casting_test.cc LINK_LIBS varcal_footprint)
varcal_add_test(NAME ground_plane_test SRCS ground_plane_test.cc LINK_LIBS varcal_footprint)
varcal_add_test(NAME georeference_test SRCS georeference_test.cc
  LINK_LIBS varcal_footprint_test_utils varcal_testing)
varcal_add_test(NAME coverage_test SRCS coverage_test.cc LINK_LIBS varcal_footprint)
