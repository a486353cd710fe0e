# Helpers in the manner of COLMAP's CMakeHelper.cmake: one library target per module, one gtest
# binary per test file (ctest name "<module>/<test>"), and the plugin executable.

# varcal_add_library(NAME n SRCS ... [PUBLIC_LINK_LIBS ...] [PRIVATE_LINK_LIBS ...])
function(varcal_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_LINK_LIBS;PRIVATE_LINK_LIBS" ${ARGN})
  add_library(${ARG_NAME} STATIC ${ARG_SRCS})
  target_include_directories(${ARG_NAME} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${ARG_NAME} PUBLIC ${ARG_PUBLIC_LINK_LIBS} PRIVATE ${ARG_PRIVATE_LINK_LIBS})
endfunction()

# varcal_add_test(NAME n SRCS ... [LINK_LIBS ...]); FOLDER_NAME must be set by the caller.
function(varcal_add_test)
  if(NOT VARCAL_TESTS_ENABLED)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS" ${ARGN})
  set(target ${FOLDER_NAME}_${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_LINK_LIBS} varcal_testing_main)
  add_test(NAME ${FOLDER_NAME}/${ARG_NAME} COMMAND ${target})
  set_tests_properties(${FOLDER_NAME}/${ARG_NAME} PROPERTIES
    ENVIRONMENT "VARCAL_SHARED_DATA=${PROJECT_SOURCE_DIR}/../shared/data")
endfunction()

# varcal_add_benchmark(NAME n SRCS ... [LINK_LIBS ...]): a bench program, never run by ctest.
function(varcal_add_benchmark)
  if(NOT VARCAL_BENCHMARKS_ENABLED)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LINK_LIBS})
  set_target_properties(${ARG_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()
