cmake_minimum_required(VERSION 3.16)
project(citymatch VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(CITYMATCH_BUILD_TESTS "Build the unit tests" ON)

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d flann calib3d)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 QUIET)
find_package(Threads REQUIRED)
# Boost.Geometry's R-tree (header-only; Debian libboost-dev) indexes facades.
find_package(Boost 1.74 REQUIRED)
# LibTorch (Debian libtorch-dev) for the learned extractors and matchers.
find_package(Torch REQUIRED)
# CityGML reading (libcitygml) and coordinate transformations (PROJ).
find_package(citygml REQUIRED)
# Debian's citygml config links /usr/lib/.../libgdal.so, which only
# libgdal-dev provides; fall back to the versioned runtime library.
get_target_property(_citygml_libs citygml::citygml INTERFACE_LINK_LIBRARIES)
set(_citygml_fixed)
foreach(lib ${_citygml_libs})
  if(lib MATCHES "\\.so$" AND NOT EXISTS "${lib}")
    file(GLOB _versioned "${lib}.[0-9]*")
    if(_versioned)
      list(GET _versioned 0 lib)
    endif()
  endif()
  list(APPEND _citygml_fixed "${lib}")
endforeach()
set_target_properties(citygml::citygml PROPERTIES INTERFACE_LINK_LIBRARIES "${_citygml_fixed}")
# Xerces-C, which libcitygml parses with, read directly for CityGML 3.0
# (libcitygml reads 1.0/2.0 only).
find_package(XercesC REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PROJ REQUIRED IMPORTED_TARGET proj)
# CRC-32 of checkpoint zip entries.
find_package(ZLIB REQUIRED)
# The decoders OpenCV itself uses, called directly to check image files.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(TIFF 4.5 REQUIRED)

# Layers are globbed so a new source file needs no CMake edit; tests are the
# *_test.cc files beside the code.
set(CITYMATCH_LAYERS core geometry image citygml rendering nn features matching cache estimation datasets eval viz localization)
set(CITYMATCH_SOURCES)
set(CITYMATCH_TEST_SOURCES)
foreach(layer ${CITYMATCH_LAYERS})
  file(GLOB layer_sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/citymatch/${layer}/*.cc)
  foreach(f ${layer_sources})
    if(f MATCHES "_test\\.cc$")
      list(APPEND CITYMATCH_TEST_SOURCES ${f})
    else()
      list(APPEND CITYMATCH_SOURCES ${f})
    endif()
  endforeach()
endforeach()

configure_file(${CMAKE_SOURCE_DIR}/src/citymatch/core/version.h.in
               ${CMAKE_BINARY_DIR}/generated/citymatch/core/version.h)

# BuildId(): the commit (and uncommitted changes) the program is built from,
# rewritten at every build when it changes.
set(CITYMATCH_BUILD_ID_SOURCE ${CMAKE_BINARY_DIR}/generated/citymatch/core/build_id.cc)
set(_build_id_command ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CITYMATCH_BUILD_ID_SOURCE}
    -P ${CMAKE_SOURCE_DIR}/scripts/cmake/build_id.cmake)
execute_process(COMMAND ${_build_id_command})
add_custom_target(citymatch_build_id ALL COMMAND ${_build_id_command}
                  BYPRODUCTS ${CITYMATCH_BUILD_ID_SOURCE} VERBATIM)

add_library(citymatch_lib STATIC ${CITYMATCH_SOURCES} ${CITYMATCH_BUILD_ID_SOURCE})
add_dependencies(citymatch_lib citymatch_build_id)
set_target_properties(citymatch_lib PROPERTIES OUTPUT_NAME citymatch)
target_include_directories(citymatch_lib PUBLIC ${CMAKE_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(citymatch_lib PUBLIC ${OpenCV_LIBS} Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads ${TORCH_LIBRARIES} Boost::headers
  citygml::citygml XercesC::XercesC PkgConfig::PROJ ZLIB::ZLIB JPEG::JPEG PNG::PNG TIFF::TIFF)
target_compile_options(citymatch_lib PRIVATE -Wall -Wextra)

file(GLOB APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/citymatch/apps/*.cc)
list(FILTER APP_SOURCES EXCLUDE REGEX "_test\\.cc$")
add_executable(citymatch ${APP_SOURCES})
target_link_libraries(citymatch PRIVATE citymatch_lib)
if(TARGET CLI11::CLI11)
  target_link_libraries(citymatch PRIVATE CLI11::CLI11)
endif()
target_compile_options(citymatch PRIVATE -Wall -Wextra)
# MPI (Debian's OpenMPI): `mpirun -np N citymatch eval ...` spreads the pairs
# over the ranks. On when MPI is found, unless -DCITYMATCH_MPI=OFF.
option(CITYMATCH_MPI "Spread eval pairs over MPI ranks" ON)
if(CITYMATCH_MPI)
  find_package(MPI COMPONENTS CXX)
  if(MPI_CXX_FOUND)
    target_link_libraries(citymatch PRIVATE MPI::MPI_CXX)
    target_compile_definitions(citymatch PRIVATE CITYMATCH_WITH_MPI)
    message(STATUS "citymatch: MPI on (${MPIEXEC_EXECUTABLE})")
  else()
    message(STATUS "citymatch: MPI not found, built without it")
  endif()
endif()

if(CITYMATCH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB APP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/citymatch/apps/*_test.cc)
  set(TEST_PATHS_SOURCE ${CMAKE_SOURCE_DIR}/src/citymatch/testing/test_paths.cc)
  add_executable(citymatch_tests ${CITYMATCH_TEST_SOURCES} ${APP_TEST_SOURCES} ${TEST_PATHS_SOURCE})
  target_link_libraries(citymatch_tests PRIVATE citymatch_lib GTest::gtest GTest::gtest_main)
  # Only one test file names the checkout's paths, so neither the library nor
  # the other test objects depend on where the checkout lies.
  set_source_files_properties(${TEST_PATHS_SOURCE} PROPERTIES COMPILE_DEFINITIONS
    "CITYMATCH_BINARY_PATH=\"$<TARGET_FILE:citymatch>\";CITYMATCH_SHARED_PATH=\"${CMAKE_SOURCE_DIR}/../shared\";CITYMATCH_SOURCE_PATH=\"${CMAKE_SOURCE_DIR}\"")
  add_dependencies(citymatch_tests citymatch)
  if(MPI_CXX_FOUND)
    # Only the MPI test knows mpirun; the other test objects stay the same.
    set_source_files_properties(${CMAKE_SOURCE_DIR}/src/citymatch/apps/mpi_eval_test.cc
      PROPERTIES COMPILE_DEFINITIONS "CITYMATCH_TEST_MPIEXEC=\"${MPIEXEC_EXECUTABLE}\"")
  endif()
  include(GoogleTest)
  gtest_discover_tests(citymatch_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()
