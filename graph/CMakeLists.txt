add_library(dem_graph
  src/bond_network.cpp
)
add_library(dem::graph ALIAS dem_graph)
target_include_directories(dem_graph PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dem_graph PUBLIC Boost::graph PRIVATE dem_compile_options)
