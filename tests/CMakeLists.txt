# Every test is a doctest executable run by ctest. Tests that run the `dem` program get its
# path in the DEM_EXE environment variable and the source tree in DEM_SOURCE_DIR.
function(dem_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE dem::integrators dem::lib dem::graph doctest::doctest dem_compile_options)
  target_compile_definitions(${name} PRIVATE DEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES
    ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>;DEM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

dem_add_test(test_bond_network test_main.cpp test_bond_network.cpp)
dem_add_test(test_contact_laws test_main.cpp test_contact_laws.cpp)
dem_add_test(test_dynamics test_main.cpp test_dynamics.cpp)
dem_add_test(test_step_size_controller test_main.cpp test_step_size_controller.cpp)
dem_add_test(test_scene test_main.cpp test_scene.cpp)
dem_add_test(test_run_writer test_main.cpp test_run_writer.cpp)
dem_add_test(test_breakage_rate test_main.cpp test_breakage_rate.cpp)
dem_add_test(test_breakage_ensemble test_main.cpp test_breakage_ensemble.cpp)
target_link_libraries(test_run_writer PRIVATE HDF5::HDF5)  # reads the files back through the C API
dem_add_test(test_cli test_main.cpp test_cli.cpp)
# Checkpoints in-process, and restart and crash safety through `dem run`; both read the
# files through the HDF5 C API.
dem_add_test(test_checkpoint test_main.cpp test_checkpoint.cpp)
target_link_libraries(test_checkpoint PRIVATE HDF5::HDF5)
dem_add_test(test_restart test_main.cpp test_restart.cpp)
dem_add_test(test_initial_state test_main.cpp test_initial_state.cpp)
dem_add_test(test_protocols test_main.cpp test_protocols.cpp)
dem_add_test(test_run_loop test_main.cpp test_run_loop.cpp)
target_link_libraries(test_restart PRIVATE HDF5::HDF5)
if(DEM_SANITIZE)
  # Runs are 10-20 times slower under the sanitizers: fewer and shorter killed runs there.
  target_compile_definitions(test_restart PRIVATE DEM_TEST_SHORT)
endif()
dem_add_test(test_arkode_reference test_main.cpp test_arkode_reference.cpp)
# Physics checks and hard cases written once over the integrator kinds (integrator_kinds.hpp).
dem_add_test(test_integrators_shared test_main.cpp test_integrators_shared.cpp)
dem_add_test(test_hard_cases test_main.cpp test_hard_cases.cpp)
if(DEM_SANITIZE)
  # The 1000-particle column (3e8 particle-steps) takes 170 s under the sanitizers: run a
  # tenth of its time there (test_hard_cases.cpp, case e).
  target_compile_definitions(test_hard_cases PRIVATE DEM_TEST_SHORT)
endif()
# The scenes of tests/data/trouble/ through `dem run`; reads the files through the C API.
dem_add_test(test_numerical_trouble test_main.cpp test_numerical_trouble.cpp)
target_link_libraries(test_numerical_trouble PRIVATE HDF5::HDF5)

# The paper's scene for 0.05 periods (issue 2, point 2), then checks on the file with h5py
# and h5dump.
# The Debian interpreter carries python3-h5py; prefer it to other python3s on PATH.
find_program(DEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT DEM_PYTHON)
  find_program(DEM_PYTHON python3 REQUIRED)
endif()
execute_process(COMMAND ${DEM_PYTHON} -c "import h5py" RESULT_VARIABLE DEM_PYTHON_H5PY OUTPUT_QUIET ERROR_QUIET)
if(NOT DEM_PYTHON_H5PY EQUAL 0)
  message(FATAL_ERROR "${DEM_PYTHON} cannot import h5py (Debian package python3-h5py)")
endif()
set(DEM_PAPER_SHORT ${CMAKE_CURRENT_BINARY_DIR}/paper_short.h5)
add_test(NAME paper_scene_short_run
         COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml --set run.periods=0.05 --quiet --out ${DEM_PAPER_SHORT})
set_tests_properties(paper_scene_short_run PROPERTIES FIXTURES_SETUP paper_short)
add_test(NAME paper_scene_short_run_h5py
         COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_paper_run.py ${DEM_PAPER_SHORT})
add_test(NAME paper_scene_short_run_h5dump COMMAND h5dump -H ${DEM_PAPER_SHORT})
set_tests_properties(paper_scene_short_run_h5py paper_scene_short_run_h5dump PROPERTIES FIXTURES_REQUIRED paper_short)

# `dem study breakage` end to end, reduced: the 6 x 6 x 6 bed, phi 10 and 30, 2 replicas of
# the perturbed and settled protocols and a fixed-step comparison ensemble, 0.02 periods;
# the settled beds prepared for 8 ms with restitution 0.3 (so that they settle in that
# time). --fit-from 0: the window includes the first shock, so that k_d is not 0 and the
# comparison with numpy has something to compare (tests/check_breakage_study.py).
set(DEM_BREAKAGE_DIR ${CMAKE_CURRENT_BINARY_DIR}/breakage_study)
set(DEM_SMALL_BED --set "particles.lattice.counts=[6,6,6]" --set domain.x_length=6e-4 --set domain.y_length=6e-4)
set(DEM_BREAKAGE_ARGS study breakage --scene ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml
    --settling-scene ${PROJECT_SOURCE_DIR}/data/scenes/settling.toml
    --protocol perturbed,settled --phi 10,30 --replicas 2 --periods 0.02 --sample 0.002 --fit-from 0
    --compare-integrator fixed --compare-protocol perturbed --compare-phi 10 --bootstrap 500
    ${DEM_SMALL_BED} --set "particles.agglomerate.centre_index=[3,3,3]"
    --set-settling "particles.lattice.counts=[6,6,6]" --set-settling domain.x_length=6e-4
    --set-settling domain.y_length=6e-4 --set-settling contact.linear.restitution=0.3 --set-settling run.time=0.008)
# Each ctest run starts from empty folders, so that neither study reuses an earlier run's files.
add_test(NAME study_breakage_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${DEM_BREAKAGE_DIR} ${DEM_BREAKAGE_DIR}_serial)
set_tests_properties(study_breakage_clean PROPERTIES FIXTURES_SETUP breakage_clean)
add_test(NAME study_breakage_reduced
         COMMAND dem ${DEM_BREAKAGE_ARGS} --out-dir ${DEM_BREAKAGE_DIR} --jobs 2
                 --docs ${DEM_BREAKAGE_DIR}/docs --report ${PROJECT_SOURCE_DIR}/tools/report_breakage.py)
# The same, one run at a time: the threads share nothing, so the files are identical. In the
# Release build only: under the sanitizers the threaded run above is the one worth checking,
# and a second study would double the suite's longest test.
if(NOT DEM_SANITIZE)
  add_test(NAME study_breakage_serial
           COMMAND dem ${DEM_BREAKAGE_ARGS} --out-dir ${DEM_BREAKAGE_DIR}_serial --jobs 1 --report "")
  set_tests_properties(study_breakage_serial PROPERTIES PASS_REGULAR_EXPRESSION "10 runs: 0 done before, 10 to run"
                       FIXTURES_SETUP breakage_study FIXTURES_REQUIRED breakage_clean RUN_SERIAL TRUE)
  set(DEM_BREAKAGE_SERIAL_DIR ${DEM_BREAKAGE_DIR}_serial)
endif()
set_tests_properties(study_breakage_reduced PROPERTIES FIXTURES_SETUP breakage_study
                     FIXTURES_REQUIRED breakage_clean RUN_SERIAL TRUE)
# Run again on its own folder, the study finds every run done and computes nothing new.
add_test(NAME study_breakage_resume
         COMMAND dem ${DEM_BREAKAGE_ARGS} --out-dir ${DEM_BREAKAGE_DIR} --jobs 2 --report "")
set_tests_properties(study_breakage_resume PROPERTIES FIXTURES_REQUIRED breakage_study
                     PASS_REGULAR_EXPRESSION "10 runs: 10 done before, 0 to run")
add_test(NAME study_breakage_check
         COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_breakage_study.py ${DEM_BREAKAGE_DIR}
                 ${DEM_BREAKAGE_SERIAL_DIR})
# After the resume, which rewrites the kinetics files in the same folder.
set_tests_properties(study_breakage_check PROPERTIES FIXTURES_REQUIRED breakage_study DEPENDS study_breakage_resume)
# The report stage alone, on a generated study with known answers (Python only: the same in
# both builds, so run in the Release one).
if(NOT DEM_SANITIZE)
  add_test(NAME report_breakage_check COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_report_breakage.py)
endif()

# The validation scenes of data/scenes/ run through `dem run`, their files checked with h5py.
foreach(case binary_collision jkr_head_on wall_bounce)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${case}.h5)
  add_test(NAME scene_${case}_run
           COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/${case}.toml --quiet --out ${out})
  set_tests_properties(scene_${case}_run PROPERTIES FIXTURES_SETUP scene_${case})
  add_test(NAME scene_${case}_check
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_validation_runs.py ${case} ${out})
  set_tests_properties(scene_${case}_check PROPERTIES FIXTURES_REQUIRED scene_${case})
endforeach()
# The bed without cohesion runs (and, in-process, builds no JKR term: test_dynamics).
add_test(NAME scene_paper_no_cohesion_run
         COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/paper_no_cohesion.toml --set run.periods=0.01 --quiet
                 --out ${CMAKE_CURRENT_BINARY_DIR}/paper_no_cohesion.h5)

# Integrators against the ARKODE reference (the problem set lives in tools/, shared with
# `dem study work-precision`).
dem_add_test(test_integrators_vs_arkode test_main.cpp test_integrators_vs_arkode.cpp)
target_link_libraries(test_integrators_vs_arkode PRIVATE dem_app)

# --- issue 9: samples on their time grid ---
# `dem run` (DEM_EXE) on the paper scene: /series/t is k * interval and ends at the end time,
# bit for bit, for every integrator (the in-process checks are in test_run_loop).
add_test(NAME time_grid_check COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_time_grid.py ${PROJECT_SOURCE_DIR})
set_tests_properties(time_grid_check PROPERTIES ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>")
