# Every test is a doctest executable run by ctest. Tests that run the `dem` program get its
# path in the DEM_EXE environment variable and the source tree in DEM_SOURCE_DIR.
function(dem_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE dem::integrators dem::lib dem::graph doctest::doctest dem_warnings)
  target_compile_definitions(${name} PRIVATE DEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES
    ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>;DEM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

dem_add_test(test_bond_network test_main.cpp test_bond_network.cpp)
dem_add_test(test_scene test_main.cpp test_scene.cpp)
