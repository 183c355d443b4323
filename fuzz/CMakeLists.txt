# fuzz_scene: libFuzzer on dem::load_scene_text (docs/reliability.md). Configured with
# -DDEM_FUZZ=ON and clang; tools/fuzz.sh does both and runs it. The project is then built
# with -fsanitize=fuzzer-no-link,address,undefined (the top-level CMakeLists.txt), so that
# the loader's coverage guides the fuzzer and its faults are caught.
add_executable(fuzz_scene fuzz_scene.cpp)
target_link_libraries(fuzz_scene PRIVATE dem::lib dem_compile_options)
target_link_options(fuzz_scene PRIVATE -fsanitize=fuzzer)

# The seeds: the scenes of data/scenes and the refused files of tests/data. New inputs go to
# the corpus in the build tree (the first directory given), never into the sources.
set(DEM_FUZZ_CORPUS ${CMAKE_CURRENT_BINARY_DIR}/corpus)
file(MAKE_DIRECTORY ${DEM_FUZZ_CORPUS})
set(DEM_FUZZ_ARGS
    -dict=${CMAKE_CURRENT_SOURCE_DIR}/scene.dict
    -max_len=8192           # the seeds' size; larger inputs only slow the search
    -timeout=10             # an input that takes 10 s is a finding (a hang)
    -rss_limit_mb=2048      # and so is one that needs 2 GB
    -print_final_stats=1
    -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/
    ${DEM_FUZZ_CORPUS}
    ${PROJECT_SOURCE_DIR}/data/scenes
    ${PROJECT_SOURCE_DIR}/tests/data/bad_scenes
    ${PROJECT_SOURCE_DIR}/tests/data/hostile)

# A bounded run as a test (tools/fuzz.sh sets a longer one).
set(DEM_FUZZ_SECONDS 60 CACHE STRING "How long the fuzz_scene_short test fuzzes, in seconds")
if(BUILD_TESTING)
  add_test(NAME fuzz_scene_short COMMAND fuzz_scene -max_total_time=${DEM_FUZZ_SECONDS} ${DEM_FUZZ_ARGS})
  math(EXPR DEM_FUZZ_TIMEOUT "${DEM_FUZZ_SECONDS} + 300")
  set_tests_properties(fuzz_scene_short PROPERTIES TIMEOUT ${DEM_FUZZ_TIMEOUT})
endif()
