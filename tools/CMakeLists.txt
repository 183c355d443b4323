# dem_app: the subcommands (run, verify, bench, study), a library so tests can call them in-process.
add_library(dem_app
  run_command.cpp
  verify_command.cpp
  bench_command.cpp
  study_command.cpp
  breakage_study.cpp
  breakage_kinetics.cpp
  reference_problems.cpp
)
target_include_directories(dem_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(dem_app PUBLIC dem::integrators dem::lib PRIVATE fmt::fmt Threads::Threads dem_compile_options)
target_compile_definitions(dem_app PRIVATE DEM_VERSION="${PROJECT_VERSION}")

add_executable(dem dem_main.cpp)
target_link_libraries(dem PRIVATE dem_app CLI11::CLI11 dem_compile_options)
