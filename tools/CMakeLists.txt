add_executable(dem
  dem_main.cpp
)
target_link_libraries(dem PRIVATE dem::integrators dem::lib CLI11::CLI11 fmt::fmt dem_warnings)
