# libFuzzer targets for the parsers of bad input (clang, -DVARCAL_FUZZERS_ENABLED=ON; tests/run.sh
# builds them with the sanitizers). Each ctest entry "fuzz/<name>" runs a fixed number of inputs
# from the committed seeds in corpus/<name>/; a crash, a sanitizer finding or an exception other
# than InputError fails it, and the input is left in the build folder as fuzz/<name>-crash-*.
# Coverage for libFuzzer only in the code the targets fuzz (everywhere, it would slow every other
# test of the sanitizer build several times over).
foreach(library varcal_colmap_io varcal_plugin)
  target_compile_options(${library} PRIVATE -fsanitize=fuzzer-no-link)
endforeach()

varcal_add_library(NAME varcal_fuzz_database_template
  SRCS database_template.h database_template.cc
  PUBLIC_LINK_LIBS varcal_colmap_io)
target_include_directories(varcal_fuzz_database_template PUBLIC ${PROJECT_SOURCE_DIR})

# varcal_add_fuzzer(NAME n SRCS ... LINK_LIBS ... RUNS n MAX_LEN bytes)
function(varcal_add_fuzzer)
  cmake_parse_arguments(ARG "" "NAME;RUNS;MAX_LEN" "SRCS;LINK_LIBS" ${ARGN})
  set(target fuzz_${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE VARCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${target} PRIVATE ${ARG_LINK_LIBS})
  # New inputs go to a folder of the build; the committed seeds are only read.
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus_${ARG_NAME})
  file(MAKE_DIRECTORY ${work})
  add_test(NAME fuzz/${ARG_NAME}
    COMMAND ${target} -runs=${ARG_RUNS} -seed=1 -max_len=${ARG_MAX_LEN} -timeout=20
      -rss_limit_mb=4096 -close_fd_mask=2 -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/${ARG_NAME}-
      ${work} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${ARG_NAME})
endfunction()

varcal_add_fuzzer(NAME database_rows SRCS fuzz_database_rows.cc
  LINK_LIBS varcal_fuzz_database_template SQLite::SQLite3 RUNS 10000 MAX_LEN 4096)
varcal_add_fuzzer(NAME database_file SRCS fuzz_database_file.cc
  LINK_LIBS varcal_fuzz_database_template RUNS 10000 MAX_LEN 65536)
varcal_add_fuzzer(NAME sparse_model SRCS fuzz_sparse_model.cc
  LINK_LIBS varcal_colmap_io RUNS 30000 MAX_LEN 8192)
varcal_add_fuzzer(NAME text_files SRCS fuzz_text_files.cc
  LINK_LIBS varcal_colmap_io RUNS 30000 MAX_LEN 4096)
varcal_add_fuzzer(NAME ini_preset SRCS fuzz_ini_preset.cc
  LINK_LIBS varcal_plugin RUNS 4000 MAX_LEN 16384)
