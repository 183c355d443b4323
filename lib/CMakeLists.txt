add_library(dem_lib
  src/neighbor_search.cpp
  src/neighbor_update.cpp
  src/system.cpp
  src/observables.cpp
  src/contact_terms.cpp
  src/law_catalog.cpp
  src/wall_motion.cpp
  src/pair_models.cpp
  src/scene.cpp
  src/scene/scene_loader.cpp
  src/scene/text_check.cpp
  src/scene/document.cpp
  src/scene/overrides.cpp
  src/scene/resolved_text.cpp
  src/scene/domain.cpp
  src/scene/materials.cpp
  src/scene/contact.cpp
  src/scene/contact_models.cpp
  src/scene/walls.cpp
  src/scene/particles.cpp
  src/scene/lattice.cpp
  src/scene/particle_import.cpp
  src/scene/run_control.cpp
  src/run_writer.cpp
  src/run_file_check.cpp
  src/writer_process.cpp
  src/snapshot_file.cpp
  src/system_snapshot.cpp
  src/xdmf.cpp
  src/least_squares.cpp
  src/breakage_rate.cpp
  src/breakage_ensemble.cpp
  src/initial_state.cpp
  src/particle_file.cpp
  src/threads.cpp
)
add_library(dem::lib ALIAS dem_lib)
target_include_directories(dem_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dem_lib
  PUBLIC dem::graph Eigen3::Eigen fmt::fmt
  PRIVATE dem_compile_options toml11::toml11 HDF5::HDF5)
if(OpenMP_CXX_FOUND)
  target_link_libraries(dem_lib PUBLIC OpenMP::OpenMP_CXX)
endif()
