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
# The Chung & Ooi (2011) impact benchmarks against analytic solutions.
dem_add_test(test_impact_benchmarks test_main.cpp test_impact_benchmarks.cpp)
# A sphere rolling on the wall against the sds rolling resistance.
dem_add_test(test_rolling test_main.cpp test_rolling.cpp)
dem_add_test(test_dynamics test_main.cpp test_dynamics.cpp)
# Polydisperse particles (issue 10, point 3) and the paper's scene with friction (point 6).
dem_add_test(test_polydisperse test_main.cpp test_polydisperse.cpp)
if(DEM_SANITIZE)
  # Runs are 10-20 times slower under the sanitizers: no settling bed.
  target_compile_definitions(test_polydisperse PRIVATE DEM_TEST_SHORT)
else()
  # Release only (76 s under the sanitizers, which would take the suite past 10 minutes):
  # the friction and rotation code it runs is run under the sanitizers by test_checkpoint's
  # friction cases (the 8^3 paper bed with friction, every integrator), test_contact_history,
  # test_impact_benchmarks, test_rolling and test_polydisperse.
  dem_add_test(test_paper_friction test_main.cpp test_paper_friction.cpp)
endif()
dem_add_test(test_step_size_controller test_main.cpp test_step_size_controller.cpp)
# The time-reversible JKR sub-step (issue 11, point 5): 1000 oscillations of a bonded pair.
dem_add_test(test_reversible_substep test_main.cpp test_reversible_substep.cpp)
# The neighbour build: the same lists for 1-4 threads, the brute force's pairs (issue 11).
dem_add_test(test_neighbor_threads test_main.cpp test_neighbor_threads.cpp)
# Neighbour lists re-centred with the bed's common motion, against a brute-force search.
dem_add_test(test_neighbor_recentre test_main.cpp test_neighbor_recentre.cpp)
# Incremental neighbour updates against a brute-force search.
dem_add_test(test_neighbor_update test_main.cpp test_neighbor_update.cpp)
# Threads (issue 11, point 1): the same state, bit for bit, at 1, 2 and 4 threads.
dem_add_test(test_threads test_main.cpp test_threads.cpp)
if(DEM_SANITIZE)
  target_compile_definitions(test_threads PRIVATE DEM_TEST_SHORT)  # shorter runs under the sanitizers
endif()
# Particle ordering at rebuilds (issue 11): the physics and the files unchanged, in id order.
dem_add_test(test_particle_order test_main.cpp test_particle_order.cpp)
target_link_libraries(test_particle_order PRIVATE HDF5::HDF5)  # reads the files back (run_file_content.hpp)
if(DEM_SANITIZE)
  target_compile_definitions(test_particle_order PRIVATE DEM_TEST_SHORT)  # shorter runs under the sanitizers
endif()
dem_add_test(test_scene test_main.cpp test_scene.cpp)
dem_add_test(test_run_writer test_main.cpp test_run_writer.cpp)
dem_add_test(test_breakage_rate test_main.cpp test_breakage_rate.cpp)
dem_add_test(test_least_squares test_main.cpp test_least_squares.cpp)
dem_add_test(test_breakage_ensemble test_main.cpp test_breakage_ensemble.cpp)
target_link_libraries(test_run_writer PRIVATE HDF5::HDF5)  # reads the files back through the C API
dem_add_test(test_cli test_main.cpp test_cli.cpp)
# Checkpoints in-process, and restart and crash safety through `dem run`; both read the
# files through the HDF5 C API.
dem_add_test(test_checkpoint test_main.cpp test_checkpoint.cpp)
target_link_libraries(test_checkpoint PRIVATE HDF5::HDF5)
dem_add_test(test_contact_history test_main.cpp test_contact_history.cpp)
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
         COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml --set run.periods=0.05 --quiet --force --out ${DEM_PAPER_SHORT})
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
# Each run's threads in one process: OMP_NUM_THREADS, else the cores shared over --jobs runs.
add_test(NAME study_breakage_threads
         COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_study_threads.py $<TARGET_FILE:dem>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/study_threads)
# Under MPI (docs/breakage.md, "Under MPI"; tests/check_study_mpi.py): the same reduced study,
# with its report, in one process and under `mpirun --oversubscribe -n 2` gives the same files
# (byte for byte but the wall-clock fields); and a run that fails on rank 1 (phi = 1e6: the wall
# overlaps a particle by more than the bound in the first steps) is named with its parameters,
# rank and host, exit status 1, the other run kept. Only with MPI, and in the Release build
# only: the comparison takes about 60 s (two studies and two reports), and Open MPI under the
# sanitizers has not been tried.
if(MPI_C_FOUND AND MPIEXEC_EXECUTABLE AND NOT DEM_SANITIZE)
  add_test(NAME study_breakage_mpi
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_study_mpi.py same $<TARGET_FILE:dem>
                   ${MPIEXEC_EXECUTABLE} ${CMAKE_CURRENT_BINARY_DIR}/breakage_mpi ${DEM_BREAKAGE_ARGS}
                   --report ${PROJECT_SOURCE_DIR}/tools/report_breakage.py)
  set_tests_properties(study_breakage_mpi PROPERTIES RUN_SERIAL TRUE TIMEOUT 900)
  add_test(NAME study_breakage_mpi_failure
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_study_mpi.py failure $<TARGET_FILE:dem>
                   ${MPIEXEC_EXECUTABLE} ${CMAKE_CURRENT_BINARY_DIR}/breakage_mpi_failure
                   perturbed-multirate-phi1000000-r0 perturbed-multirate-phi10-r0
                   study breakage --scene ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml --protocol perturbed
                   --phi 10,1e6 --replicas 1 --periods 0.02 --sample 0.002 --compare-integrator "" --report ""
                   ${DEM_SMALL_BED} --set "particles.agglomerate.centre_index=[3,3,3]")
endif()
# The study on the paper's scene with friction 0.3 and rolling friction 0.01 (issue 10: it
# runs; no claim about the numbers), two replicas of the perturbed protocol at phi = 17 over
# 0.02 periods. Release only (6 s there).
if(NOT DEM_SANITIZE)
  set(DEM_FRICTION_STUDY_DIR ${CMAKE_CURRENT_BINARY_DIR}/breakage_friction)
  add_test(NAME study_breakage_friction_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${DEM_FRICTION_STUDY_DIR})
  set_tests_properties(study_breakage_friction_clean PROPERTIES FIXTURES_SETUP breakage_friction_clean)
  add_test(NAME study_breakage_friction
           COMMAND dem study breakage --scene ${PROJECT_SOURCE_DIR}/data/scenes/paper_friction.toml
                   --protocol perturbed --phi 17 --replicas 2 --periods 0.02 --sample 0.002 --fit-from 0
                   --compare-integrator "" --bootstrap 200 --jobs 2 --report "" --out-dir ${DEM_FRICTION_STUDY_DIR})
  set_tests_properties(study_breakage_friction PROPERTIES PASS_REGULAR_EXPRESSION "study: 2 runs \\(2 this time\\)"
                       FIXTURES_REQUIRED breakage_friction_clean RUN_SERIAL TRUE)
endif()
# The report stage alone, on a generated study with known answers (Python only: the same in
# both builds, so run in the Release one).
if(NOT DEM_SANITIZE)
  add_test(NAME report_breakage_check COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_report_breakage.py)
endif()

# The validation scenes of data/scenes/ run through `dem run`, their files checked with h5py.
foreach(case binary_collision jkr_head_on wall_bounce)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${case}.h5)
  add_test(NAME scene_${case}_run
           COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/${case}.toml --quiet --force --out ${out})
  set_tests_properties(scene_${case}_run PROPERTIES FIXTURES_SETUP scene_${case})
  add_test(NAME scene_${case}_check
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_validation_runs.py ${case} ${out})
  set_tests_properties(scene_${case}_check PROPERTIES FIXTURES_REQUIRED scene_${case})
endforeach()
# The bed without cohesion runs (and, in-process, builds no JKR term: test_dynamics).
add_test(NAME scene_paper_no_cohesion_run
         COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/paper_no_cohesion.toml --set run.periods=0.01 --quiet
                 --force --out ${CMAKE_CURRENT_BINARY_DIR}/paper_no_cohesion.h5)

# Integrators against the ARKODE reference (the problem set lives in tools/, shared with
# `dem study work-precision`).
dem_add_test(test_integrators_vs_arkode test_main.cpp test_integrators_vs_arkode.cpp)
target_link_libraries(test_integrators_vs_arkode PRIVATE dem_app)
# The multirate scheme's order across damped linear-contact onsets, against ARKODE (under a second).
dem_add_test(test_multirate_onsets test_main.cpp test_multirate_onsets.cpp)
target_link_libraries(test_multirate_onsets PRIVATE dem_app)
# The wall's motion kinds (analytic, finite differences, the interval bound) and a particle
# on a wall driven by a sum of sinusoids, every integrator against the ARKODE reference.
dem_add_test(test_wall_motion test_main.cpp test_wall_motion.cpp)
# The hybrid's free-flight certificates against a brute-force contact search.
dem_add_test(test_hybrid_certificates test_main.cpp test_hybrid_certificates.cpp)
if(DEM_SANITIZE)
  target_compile_definitions(test_hybrid_certificates PRIVATE DEM_TEST_SHORT)  # 6 s in Release, ~15x under the sanitizers
endif()

# In restricted mode the forces read the stepped particles' velocities only (the multirate
# step swaps whole velocity arrays on it).
dem_add_test(test_restricted_forces test_main.cpp test_restricted_forces.cpp)

# --- issue 9: python reader (python/dem_h5) and examples/ ---
execute_process(COMMAND ${DEM_PYTHON} -c "import pandas, networkx" RESULT_VARIABLE DEM_PYTHON_PANDAS OUTPUT_QUIET ERROR_QUIET)
if(NOT DEM_PYTHON_PANDAS EQUAL 0)
  message(FATAL_ERROR "${DEM_PYTHON} cannot import pandas and networkx (Debian packages python3-pandas, python3-networkx)")
endif()
# Release only: the reader and the examples are Python, the same in both builds, and the
# writer that makes their files runs under the sanitizers in paper_scene_short_run, viz_*
# and checksums_* (keeps the sanitizer suite within its time).
if(NOT DEM_SANITIZE)
  # Two short runs of the paper's scene with snapshots and 51 samples: at phi = 17 (the first
  # shock breaks bonds: 62 ruptures) and at phi = 0.01 (27 ruptures), so that bonds_at() is
  # checked on ruptures as well as formations.
  set(DEM_PYTHON_RUN_ARGS run ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml --set run.periods=0.05
      --set output.snapshot_interval=1e-4 --set output.series_interval=1e-5 --quiet --force)
  set(DEM_PYTHON_RUN ${CMAKE_CURRENT_BINARY_DIR}/python_reader.h5)
  set(DEM_PYTHON_RUN_PHI ${CMAKE_CURRENT_BINARY_DIR}/python_reader_phi0.01.h5)
  add_test(NAME python_reader_run COMMAND dem ${DEM_PYTHON_RUN_ARGS} --out ${DEM_PYTHON_RUN})
  add_test(NAME python_reader_run_phi COMMAND dem ${DEM_PYTHON_RUN_ARGS} --set vibration.phi=0.01 --out ${DEM_PYTHON_RUN_PHI})
  set_tests_properties(python_reader_run python_reader_run_phi PROPERTIES FIXTURES_SETUP python_reader)
  # Every dataset and attribute through dem_h5 against h5py, the nearest snapshot, bonds_at()
  # against a replay of the events and /series/bond_count. No __pycache__ in the source tree.
  # The two runs are frictionless (no angular_velocity anywhere, /series as before rotation);
  # --rotating: test_snapshot_extras' rotating run (below, fixture viz_rotating).
  add_test(NAME python_reader_check
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_python_reader.py
                   --rotating ${CMAKE_CURRENT_BINARY_DIR}/visualisation/rotating.h5 ${DEM_PYTHON_RUN} ${DEM_PYTHON_RUN_PHI})
  # Every script of examples/ on the run, its output checked (PNG size read back).
  add_test(NAME python_examples_check
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_examples.py ${DEM_PYTHON_RUN}
                   ${CMAKE_CURRENT_BINARY_DIR}/python_examples)
  set_tests_properties(python_reader_check python_examples_check PROPERTIES FIXTURES_REQUIRED python_reader
                       ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
  set_tests_properties(python_reader_check PROPERTIES FIXTURES_REQUIRED "python_reader;viz_rotating")
endif()

# --- issue 9: the command line (dem run / bench / study), batch log, --version, install ---
# test_cli reads run files back (the batch log against /series) and knows the version.
target_link_libraries(test_cli PRIVATE HDF5::HDF5)
target_compile_definitions(test_cli PRIVATE DEM_PROJECT_VERSION="${PROJECT_VERSION}")
# The installed dem: `cmake --install` into a prefix under the build tree, then the cases that
# run dem from an empty folder again with that binary (it must find share/dem by itself).
set(DEM_INSTALL_PREFIX ${CMAKE_CURRENT_BINARY_DIR}/install_prefix)
add_test(NAME cli_install COMMAND ${CMAKE_COMMAND} -E rm -rf ${DEM_INSTALL_PREFIX})
add_test(NAME cli_install_run COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${DEM_INSTALL_PREFIX})
set_tests_properties(cli_install PROPERTIES FIXTURES_SETUP dem_install_clean)
set_tests_properties(cli_install_run PROPERTIES FIXTURES_SETUP dem_installed FIXTURES_REQUIRED dem_install_clean)
add_test(NAME cli_installed COMMAND test_cli "--test-case=*work from an empty folder*,*--version*")
set_tests_properties(cli_installed PROPERTIES FIXTURES_REQUIRED dem_installed
                     ENVIRONMENT "DEM_EXE=${DEM_INSTALL_PREFIX}/bin/dem;DEM_SOURCE_DIR=${PROJECT_SOURCE_DIR};DEM_EXPECT_DATA=${DEM_INSTALL_PREFIX}/share/dem")

# --- issue 9: scene input (overrides, messages) and particle imports ---
# A bed poured and settled by LAMMPS itself (tests/data/lammps/settle_bed.in, units si, atom
# style sphere, write_data), imported by `dem run` through particles.from_file; with a CSV
# file and malformed files of each kind (tests/check_particle_import.py, h5py).
find_program(DEM_LMP lmp REQUIRED)  # Debian package lammps (tools/setup.sh)
set(DEM_IMPORT_DIR ${CMAKE_CURRENT_BINARY_DIR}/particle_import)
file(MAKE_DIRECTORY ${DEM_IMPORT_DIR})
add_test(NAME particle_import_lammps_bed
         COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=1
                 ${DEM_LMP} -in ${CMAKE_CURRENT_SOURCE_DIR}/data/lammps/settle_bed.in
                 -var out ${DEM_IMPORT_DIR}/bed.data -log none -screen none)
set_tests_properties(particle_import_lammps_bed PROPERTIES FIXTURES_SETUP lammps_bed
                     WORKING_DIRECTORY ${DEM_IMPORT_DIR})
add_test(NAME particle_import_check
         COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_particle_import.py $<TARGET_FILE:dem>
                 ${CMAKE_CURRENT_SOURCE_DIR}/data/lammps/bed_import.toml ${DEM_IMPORT_DIR}/bed.data
                 ${DEM_IMPORT_DIR}/work)
set_tests_properties(particle_import_check PROPERTIES FIXTURES_REQUIRED lammps_bed)
# The phi attribute of a run file is vibration.phi as given (17.0, not 16.999999999999996).
add_test(NAME phi_attribute_as_given
         COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_phi_attribute.py $<TARGET_FILE:dem>
                 ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml ${CMAKE_CURRENT_BINARY_DIR}/phi_attribute)

# --- issue 9: visualisation (XDMF sidecar for ParaView, dem export for OVITO/VMD/ase/LAMMPS) ---
# ParaView's pvpython (Debian python3-paraview), LAMMPS (lammps) and ase (python3-ase) read
# what dem writes: real readers, no imitation of them.
find_program(DEM_PVPYTHON pvpython)
find_program(DEM_LMP lmp)
execute_process(COMMAND ${DEM_PYTHON} -c "import ase.io" RESULT_VARIABLE DEM_PYTHON_ASE OUTPUT_QUIET ERROR_QUIET)
if(NOT DEM_PVPYTHON OR NOT DEM_LMP OR NOT DEM_PYTHON_ASE EQUAL 0)
  message(FATAL_ERROR "the visualisation tests need pvpython (Debian python3-paraview), lmp (lammps) and "
                      "ase for ${DEM_PYTHON} (python3-ase): tools/setup.sh installs them")
endif()
# The snapshot extras, the XDMF text and the sidecar's files, in-process.
dem_add_test(test_snapshot_extras test_main.cpp test_snapshot_extras.cpp)
target_link_libraries(test_snapshot_extras PRIVATE HDF5::HDF5)  # checks the datasets' attributes and filters
set(DEM_VIZ_DIR ${CMAKE_CURRENT_BINARY_DIR}/visualisation)
set(DEM_VIZ_ENV "DEM_EXE=$<TARGET_FILE:dem>;DEM_PVPYTHON=${DEM_PVPYTHON};DEM_LMP=${DEM_LMP}")
# Each ctest run starts from an empty folder: no run file of an earlier run is written over.
add_test(NAME viz_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${DEM_VIZ_DIR})
add_test(NAME viz_folder COMMAND ${CMAKE_COMMAND} -E make_directory ${DEM_VIZ_DIR})
set_tests_properties(viz_clean PROPERTIES FIXTURES_SETUP viz_clean)
set_tests_properties(viz_folder PROPERTIES FIXTURES_SETUP viz_folder FIXTURES_REQUIRED viz_clean)
# The paper's scene for 0.02 periods with a snapshot at each of its 5 samples (the first
# shock breaks bonds: 60 at t = 0, 24 at the end), and the bed without cohesion (no bonds:
# every step's bond grid is empty).
add_test(NAME viz_paper_run
         COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml --set run.periods=0.02
                 --set output.series_interval=5e-5 --set output.snapshot_interval=5e-5 --quiet
                 --out ${DEM_VIZ_DIR}/paper.h5)
add_test(NAME viz_no_bonds_run
         COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/paper_no_cohesion.toml --set run.periods=0.01
                 --set output.series_interval=5e-5 --set output.snapshot_interval=5e-5 --quiet
                 --out ${DEM_VIZ_DIR}/no_bonds.h5)
set_tests_properties(viz_paper_run PROPERTIES FIXTURES_SETUP viz_paper FIXTURES_REQUIRED viz_folder)
set_tests_properties(viz_no_bonds_run PROPERTIES FIXTURES_SETUP viz_no_bonds FIXTURES_REQUIRED viz_folder)
add_test(NAME viz_xdmf_paraview
         COMMAND ${DEM_PVPYTHON} --force-offscreen-rendering ${CMAKE_CURRENT_SOURCE_DIR}/pv_check_xdmf.py
                 ${DEM_VIZ_DIR}/paper.xdmf --snapshots 5)
add_test(NAME viz_xdmf_paraview_no_bonds
         COMMAND ${DEM_PVPYTHON} --force-offscreen-rendering ${CMAKE_CURRENT_SOURCE_DIR}/pv_check_xdmf.py
                 ${DEM_VIZ_DIR}/no_bonds.xdmf --snapshots 3)
set_tests_properties(viz_xdmf_paraview_no_bonds PROPERTIES FIXTURES_REQUIRED viz_no_bonds)
foreach(check extxyz lammps xdmf bad-input)
  add_test(NAME viz_export_${check}
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_visualisation.py ${check} ${DEM_VIZ_DIR}/paper.h5
                   ${DEM_VIZ_DIR}/export_${check})
  set_tests_properties(viz_export_${check} PROPERTIES ENVIRONMENT "${DEM_VIZ_ENV}")
  list(APPEND DEM_VIZ_PAPER_TESTS viz_export_${check})
endforeach()
set_tests_properties(viz_xdmf_paraview ${DEM_VIZ_PAPER_TESTS} PROPERTIES FIXTURES_REQUIRED viz_paper)
# A rotating run (jkr_head_on.toml with friction added in code: the scene file cannot ask for
# friction yet), written by test_snapshot_extras through the writer process and left in the
# folder: ase reads its angular_velocity column, the LAMMPS dump's omegax omegay omegaz equal
# the file's, and the Python reader exposes angular_velocity and rotational_kinetic_energy.
set_tests_properties(test_snapshot_extras PROPERTIES
                     ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>;DEM_SOURCE_DIR=${PROJECT_SOURCE_DIR};DEM_ROTATING_RUN=${DEM_VIZ_DIR}/rotating.h5"
                     FIXTURES_SETUP viz_rotating FIXTURES_REQUIRED viz_folder)
foreach(check extxyz lammps)
  add_test(NAME viz_export_rotating_${check}
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_visualisation.py ${check} ${DEM_VIZ_DIR}/rotating.h5
                   ${DEM_VIZ_DIR}/export_rotating_${check})
  set_tests_properties(viz_export_rotating_${check} PROPERTIES ENVIRONMENT "${DEM_VIZ_ENV}" FIXTURES_REQUIRED viz_rotating)
endforeach()
# A run killed with kill -9 after 8 snapshots: its sidecar opens with the snapshots flushed;
# resumed, with all 41. Release only (31 s under the sanitizers, which keep their time for
# the writer's resume path in test_restart; the sidecar's text is in test_snapshot_extras).
if(NOT DEM_SANITIZE)
  add_test(NAME viz_killed_and_resumed
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_visualisation.py killed
                   ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml ${DEM_VIZ_DIR}/killed)
  set_tests_properties(viz_killed_and_resumed PROPERTIES ENVIRONMENT "${DEM_VIZ_ENV}" FIXTURES_REQUIRED viz_folder)
endif()

# --- issue 9: every item of its "Why" list, and the tutorial ---
# One check per surprise a new user met (tests/check_user_surprises.py: each fails with the dem
# of before the issue, passes after); docs/tutorial.md's commands, in order (tools/run_tutorial.py).
# Release only: both time real runs of the paper's scene (a kill -9 after 5 s of wall time, a
# 0.3-period run), 10-20 times slower under the sanitizers, and check no memory behaviour the
# other tests do not.
if(NOT DEM_SANITIZE)
  add_test(NAME user_surprises
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_user_surprises.py $<TARGET_FILE:dem>
                   ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/user_surprises)
  add_test(NAME tutorial
           COMMAND ${DEM_PYTHON} ${PROJECT_SOURCE_DIR}/tools/run_tutorial.py --dem $<TARGET_FILE:dem>
                   --work ${CMAKE_CURRENT_BINARY_DIR}/tutorial)
  set_tests_properties(user_surprises tutorial PROPERTIES ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
  # pvpython under xvfb-run aborted once in OpenGL set-up while the suite ran in parallel (not
  # when the test ran alone): the rendering step runs with nothing else beside it.
  set_tests_properties(tutorial PROPERTIES RUN_SERIAL TRUE)
endif()
# --- issue 9: checksums on the raw data, dem verify, --resume refusing damaged files ---
dem_add_test(test_run_file_check test_main.cpp test_run_file_check.cpp)
target_link_libraries(test_run_file_check PRIVATE HDF5::HDF5)  # writes a foreign HDF5 file
# A short paper run with snapshots; copies of it are damaged one byte at a time
# (tests/check_checksums.py: the byte is found from the dataset's own storage address).
set(DEM_CHECKSUMS_RUN ${CMAKE_CURRENT_BINARY_DIR}/checksums_paper.h5)
set(DEM_CHECKSUMS_WORK ${CMAKE_CURRENT_BINARY_DIR}/checksums_work)
add_test(NAME checksums_paper_run
         COMMAND dem run ${PROJECT_SOURCE_DIR}/data/scenes/paper.toml --set run.periods=0.02
                 --set output.snapshot_interval=1e-4 --quiet --force --out ${DEM_CHECKSUMS_RUN})
set_tests_properties(checksums_paper_run PROPERTIES FIXTURES_SETUP checksums_run)
set(DEM_CHECKSUMS_CASES intact layout input older)
foreach(dataset /series/t /events/t /snapshots/000001/position)
  string(REPLACE "/" "_" id ${dataset})
  add_test(NAME checksums_damage${id}
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_checksums.py damage ${DEM_CHECKSUMS_RUN}
                   ${DEM_CHECKSUMS_WORK}${id} ${dataset})
  set_tests_properties(checksums_damage${id} PROPERTIES FIXTURES_REQUIRED checksums_run
                       ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>")
endforeach()
# The chunk index has no checksum; dem verify checks it against the dataset's extent.
add_test(NAME checksums_chunk_index
         COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_checksums.py index ${DEM_CHECKSUMS_RUN}
                 ${DEM_CHECKSUMS_WORK}_index /series/bond_count)
set_tests_properties(checksums_chunk_index PROPERTIES FIXTURES_REQUIRED checksums_run
                     ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>")
foreach(mode ${DEM_CHECKSUMS_CASES})
  add_test(NAME checksums_${mode}
           COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_checksums.py ${mode} ${DEM_CHECKSUMS_RUN}
                   ${DEM_CHECKSUMS_WORK}_${mode})
  set_tests_properties(checksums_${mode} PROPERTIES FIXTURES_REQUIRED checksums_run
                       ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>")
endforeach()
# --- issue 9: samples on their time grid ---
# `dem run` (DEM_EXE) on the paper scene: /series/t is k * interval and ends at the end time,
# bit for bit, for every integrator (the in-process checks are in test_run_loop).
# Release only: four runs of the paper's bed (87 s under the sanitizers); the same stepping
# code runs under the sanitizers in test_run_loop's time-grid cases.
if(NOT DEM_SANITIZE)
  add_test(NAME time_grid_check COMMAND ${DEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_time_grid.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(time_grid_check PROPERTIES ENVIRONMENT "DEM_EXE=$<TARGET_FILE:dem>")
endif()
