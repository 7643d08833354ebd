cmake_minimum_required(VERSION 3.20)
project(grainflow LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GRAINFLOW_NATIVE "Tune for this machine's CPU (-march=native)" ON)
option(GRAINFLOW_WERROR "Treat warnings as errors" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(fmt REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

add_library(grainflow_warnings INTERFACE)
target_compile_options(grainflow_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  $<$<BOOL:${GRAINFLOW_WERROR}>:-Werror>)

# The engine: core/ (the state and its types), broadphase/, contact/, engine/ (no JSON, no
# files).
file(GLOB GRAINFLOW_ENGINE_SOURCES CONFIGURE_DEPENDS
  core/*.cpp engine/*.cpp broadphase/*.cpp contact/*.cpp)
add_library(grainflow_engine STATIC ${GRAINFLOW_ENGINE_SOURCES})
target_include_directories(grainflow_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grainflow_engine PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX fmt::fmt
  PRIVATE grainflow_warnings)
if(GRAINFLOW_NATIVE AND CMAKE_BUILD_TYPE MATCHES "Release|RelWithDebInfo")
  target_compile_options(grainflow_engine PUBLIC -march=native)
endif()
# The contact kernels: no contraction of a * b + c into fused multiply-adds, so that the vector
# lanes and the scalar remainders of the disk and pebble kernels (contact/vector_kernels.h) round
# alike (a pair's bits do not depend on where the threads' ranges split), and so that the scalar
# kernels' bits follow the source, not the compiler's inlining (with contraction, moving a loop
# into a function of its own can change a scene's results). sqrt without errno and no trap
# semantics, so that the apart pairs are masked, not branched around.
set(GRAINFLOW_KERNEL_OPTIONS "-ffp-contract=off;-fno-math-errno;-fno-trapping-math")
# g++ with -march=native on this project's AMD EPYC (family 26) loads a vector's lanes from
# scattered pebbles with the hardware gather, which there is slower than the lanes loaded one by
# one (bench/RESULTS.md, section 3; the same bits either way). The pebble kernel's vector width:
# contact/vector_kernels.cpp.
# g++ 13 and later spell it -mno-gather; g++ 12 has only the tuning switch. Each is checked first,
# so a compiler without either builds the kernels with its own choice.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND GRAINFLOW_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag("-mno-gather" GRAINFLOW_HAS_NO_GATHER)
  if(GRAINFLOW_HAS_NO_GATHER)
    list(APPEND GRAINFLOW_KERNEL_OPTIONS "-mno-gather")
  else()
    check_cxx_compiler_flag("-mtune-ctrl=^use_gather" GRAINFLOW_HAS_TUNE_NO_GATHER)
    if(GRAINFLOW_HAS_TUNE_NO_GATHER)
      list(APPEND GRAINFLOW_KERNEL_OPTIONS "-mtune-ctrl=^use_gather")
    endif()
  endif()
endif()
set_source_files_properties(contact/vector_kernels.cpp contact/forces.cpp
  PROPERTIES COMPILE_OPTIONS "${GRAINFLOW_KERNEL_OPTIONS}")
# The integrator's loop over all bodies of a disk scene vectorizes too (its sqrt without errno),
# and so does the coarse sub-steps' move of their compact copy (move_coarse_slots): its selects
# between a fast body's and a partner's force need the arithmetic of both sides, which GCC
# computes unconditionally only without trap semantics (with them the loop runs scalar, branch
# by branch).
set_source_files_properties(engine/integrate.cpp PROPERTIES COMPILE_OPTIONS
  "-ffp-contract=off;-fno-math-errno;-fno-trapping-math")
# Eigen's fixed-size vectors in registers only; no denormal or fast-math tricks (bitwise
# reproducibility and IEEE results are part of the contract).

# Input/output: case files, the run driver, CSV/JSON/VTK writers, pictures, checkpoints.
file(GLOB GRAINFLOW_IO_SOURCES CONFIGURE_DEPENDS io/*.cpp)

add_library(grainflow_io STATIC ${GRAINFLOW_IO_SOURCES})
target_link_libraries(grainflow_io PUBLIC grainflow_engine nlohmann_json::nlohmann_json
  PkgConfig::CAIRO PRIVATE grainflow_warnings)

# The program: the command line (app/) over io/ and the benchmark (bench/).
file(GLOB GRAINFLOW_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp)
add_executable(grainflow app/main.cpp ${GRAINFLOW_BENCH_SOURCES})
target_link_libraries(grainflow PRIVATE grainflow_io grainflow_warnings)
target_compile_definitions(grainflow_io PRIVATE GRAINFLOW_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

include(CTest)
if(BUILD_TESTING)
  find_package(Catch2 2 REQUIRED)
  file(GLOB GRAINFLOW_TEST_SOURCES CONFIGURE_DEPENDS tests/test_*.cpp)
  add_executable(grainflow_tests ${GRAINFLOW_TEST_SOURCES})
  target_link_libraries(grainflow_tests PRIVATE grainflow_io Catch2::Catch2WithMain
    grainflow_warnings)
  target_compile_definitions(grainflow_tests PRIVATE
    GRAINFLOW_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    GRAINFLOW_BINARY="$<TARGET_FILE:grainflow>")
  add_dependencies(grainflow_tests grainflow)  # the end-to-end tests run the binary
  # One CTest test per tag (a group of Catch2 test cases): Catch2 v2's test-name discovery breaks
  # on names with brackets and commas, and groups keep ctest's output readable. Passive waiting:
  # ctest runs groups side by side, and spinning OpenMP threads that outnumber the cores slow
  # each other down by orders of magnitude.
  foreach(tag broadphase case checkpoint contact_law determinism e2e kinematics messages multirate physics
              pictures stability templates verification vtk)
    add_test(NAME ${tag} COMMAND grainflow_tests "[${tag}]" --durations yes
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(${tag} PROPERTIES TIMEOUT 900 ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
  endforeach()
  # The engine's omp simd loops vectorize (GCC's report, tests/check_vector_loops.py): in an
  # optimized, unsanitized GCC build, where the report means what the Release binary runs.
  find_program(GRAINFLOW_PYTHON3 python3)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_BUILD_TYPE STREQUAL "Release"
     AND NOT CMAKE_CXX_FLAGS MATCHES "sanitize" AND GRAINFLOW_PYTHON3)
    add_test(NAME vector_loops COMMAND ${GRAINFLOW_PYTHON3}
      ${CMAKE_CURRENT_SOURCE_DIR}/tests/check_vector_loops.py ${CMAKE_BINARY_DIR}
      ${CMAKE_CURRENT_SOURCE_DIR})
    set_tests_properties(vector_loops PROPERTIES TIMEOUT 600)
  endif()
  # The plots' axes, peaks and legends (io/plot.py on made-up data; needs python3-matplotlib).
  add_test(NAME plots COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/check_plots.py)
  # Every test case must carry one of the tags above, or it would run nowhere.
  add_test(NAME untagged COMMAND grainflow_tests
    "~[broadphase]~[case]~[checkpoint]~[contact_law]~[determinism]~[e2e]~[kinematics]~[messages]~[multirate]~[physics]~[pictures]~[stability]~[templates]~[verification]~[vtk]")
endif()
