cmake_minimum_required(VERSION 3.25)
project(dem VERSION 0.1.0 LANGUAGES C CXX)

# dem: discrete element simulation of a cohesive agglomerate breaking up in a
# vertically vibrated granular bed. One target per folder:
#   dem::graph        graph/        persistent JKR bond network (Boost.Graph)
#   dem::lib          lib/          scene, particle state, contact laws, neighbours, output
#   dem::integrators  integrators/  time integrators behind one interface
#   dem               tools/        the command-line program
include(CTest)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DEM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DEM_WERROR "Treat compiler warnings as errors" OFF)
option(DEM_FUZZ "Build the libFuzzer target fuzz/fuzz_scene (clang; tools/fuzz.sh)" OFF)
# dem is built from source where it runs, so tuning for the build machine's CPU (FMA, AVX)
# is safe and worth about 1.6x in the pair loop (docs/performance.md).
option(DEM_NATIVE "Optimise for the build machine's CPU (-march=native)" ON)

# Compile options every dem target shares: warnings, CPU tuning, sanitizers.
add_library(dem_compile_options INTERFACE)
target_compile_options(dem_compile_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion-null)
if(DEM_WERROR)
  target_compile_options(dem_compile_options INTERFACE -Werror)
endif()
if(DEM_NATIVE)
  target_compile_options(dem_compile_options INTERFACE -march=native)
endif()
# No contraction of a * b + c into one fused multiply-add: the compiler would choose it per
# use of a product, differently in the one-thread and the threaded pair loop (a product
# stored to a buffer is not fused), and so the bits would depend on the thread count
# (docs/performance.md, "Threads"). Every operation is then rounded as written, the same
# with or without FMA hardware.
target_compile_options(dem_compile_options INTERFACE -ffp-contract=off)
# Math functions need not set errno (dem reads errno only after system calls): a square root
# is then one instruction that a loop can vectorise (the JKR sub-stepper's stages;
# docs/performance.md, "Multirate at the finest fixed accuracy, seventh round"). It changes
# no result: a square root is correctly rounded either way, and a NaN from a negative
# argument is caught as before (System::check_finite).
target_compile_options(dem_compile_options INTERFACE -fno-math-errno)
if(DEM_SANITIZE)
  # -O1, as the AddressSanitizer documentation advises for usable speed (the -O0 sanitizer
  # run was the largest part of the suite's time, README.md). Assertions stay on (a Debug
  # build defines no NDEBUG); the sanitizers instrument the loads, stores and operations
  # that remain after -O1.
  target_compile_options(dem_compile_options INTERFACE -O1 -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(dem_compile_options INTERFACE -fsanitize=address,undefined)
endif()

if(DEM_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(WARNING "DEM_FUZZ needs clang (libFuzzer); fuzz_scene is not built. Use tools/fuzz.sh.")
  set(DEM_FUZZ OFF)
endif()
if(DEM_FUZZ)
  # Coverage for the fuzzer and its sanitizers in every target, so in the scene loader.
  target_compile_options(dem_compile_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(dem_compile_options INTERFACE -fsanitize=address,undefined)
endif()

find_package(Boost 1.74 REQUIRED COMPONENTS graph)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(toml11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
# Threads within one run (docs/performance.md, "Threads"). Optional: without OpenMP (say clang
# without libomp for the fuzz build) every loop runs on one thread and gives the same results.
find_package(OpenMP COMPONENTS CXX)
# A study's runs spread over ranks and hosts, `mpirun -n K dem study breakage` (docs/breakage.md,
# "Under MPI"). Optional: without MPI dem builds as before and a study runs in one process.
find_package(MPI COMPONENTS C)

add_subdirectory(graph)
add_subdirectory(lib)
add_subdirectory(integrators)
add_subdirectory(tools)
if(DEM_FUZZ)
  add_subdirectory(fuzz)
endif()

if(BUILD_TESTING)
  find_package(doctest REQUIRED)
  add_subdirectory(tests)
endif()
