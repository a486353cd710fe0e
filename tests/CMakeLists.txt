# End-to-end tests: the varcal executable on simulated and real data, with the real colmap binary.
set(FOLDER_NAME "e2e")
varcal_add_library(NAME varcal_e2e_support
  SRCS e2e_utils.h e2e_utils.cc
  PUBLIC_LINK_LIBS varcal_testing_database)
target_include_directories(varcal_e2e_support PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(varcal_e2e_support PRIVATE
  VARCAL_BINARY="$<TARGET_FILE:varcal>" VARCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

varcal_add_test(NAME cli_test SRCS cli_test.cc LINK_LIBS varcal_e2e_support)
varcal_add_test(NAME bad_input_test SRCS bad_input_test.cc LINK_LIBS varcal_e2e_support SQLite::SQLite3)
varcal_add_test(NAME refine_export_test SRCS refine_export_test.cc
  LINK_LIBS varcal_e2e_support nlohmann_json::nlohmann_json)
varcal_add_test(NAME colmap_real_test SRCS colmap_real_test.cc
  LINK_LIBS varcal_e2e_support nlohmann_json::nlohmann_json SQLite::SQLite3)
varcal_add_test(NAME import_test SRCS import_test.cc
  LINK_LIBS varcal_e2e_support nlohmann_json::nlohmann_json)
varcal_add_test(NAME compare_test SRCS compare_test.cc
  LINK_LIBS varcal_e2e_support nlohmann_json::nlohmann_json)
varcal_add_test(NAME check_test SRCS check_test.cc
  LINK_LIBS varcal_e2e_support nlohmann_json::nlohmann_json)
varcal_add_test(NAME footprint_test SRCS footprint_test.cc
  LINK_LIBS varcal_e2e_support varcal_footprint_test_utils nlohmann_json::nlohmann_json)
foreach(test cli_test bad_input_test refine_export_test colmap_real_test import_test compare_test
        check_test footprint_test)
  if(TARGET e2e_${test})
    add_dependencies(e2e_${test} varcal)
  endif()
endforeach()
varcal_add_test(NAME rig_test SRCS rig_test.cc
  LINK_LIBS varcal_e2e_support nlohmann_json::nlohmann_json)
if(TARGET e2e_rig_test)
  add_dependencies(e2e_rig_test varcal)
endif()
varcal_add_test(NAME match_sequence_test SRCS match_sequence_test.cc
  LINK_LIBS varcal_e2e_support varcal_matching_evaluation varcal_estimation
    nlohmann_json::nlohmann_json)
if(TARGET e2e_match_sequence_test)
  add_dependencies(e2e_match_sequence_test varcal)
endif()
varcal_add_test(NAME split_test SRCS split_test.cc LINK_LIBS varcal_e2e_support)
if(TARGET e2e_split_test)
  add_dependencies(e2e_split_test varcal)
endif()
varcal_add_test(NAME horizon_test SRCS horizon_test.cc
  LINK_LIBS varcal_e2e_support varcal_horizon varcal_horizon_test_utils ${OpenCV_LIBS}
    SQLite::SQLite3)
if(TARGET e2e_horizon_test)
  add_dependencies(e2e_horizon_test varcal)
endif()
set_tests_properties(e2e/colmap_real_test PROPERTIES LABELS colmap RUN_SERIAL TRUE)
set_tests_properties(e2e/compare_test PROPERTIES LABELS colmap RUN_SERIAL TRUE)
set_tests_properties(e2e/rig_test PROPERTIES LABELS colmap RUN_SERIAL TRUE)

varcal_add_benchmark(NAME refine_bench SRCS refine_bench.cc
  LINK_LIBS varcal_e2e_support ${OpenCV_LIBS})
if(TARGET refine_bench)
  add_dependencies(refine_bench varcal)
endif()

# A real one-node Slurm cluster running examples/slurm/ (root, slurm-wlm and munge; skips otherwise).
if(VARCAL_TESTS_ENABLED)
  add_test(NAME e2e/slurm_test
    COMMAND bash ${PROJECT_SOURCE_DIR}/tests/slurm_test.sh $<TARGET_FILE:varcal>)
  set_tests_properties(e2e/slurm_test PROPERTIES SKIP_RETURN_CODE 77 RUN_SERIAL TRUE LABELS slurm
    TIMEOUT 900)
endif()

varcal_add_benchmark(NAME split_bench SRCS split_bench.cc
  LINK_LIBS varcal_e2e_support ${OpenCV_LIBS})
if(TARGET split_bench)
  add_dependencies(split_bench varcal)
endif()
