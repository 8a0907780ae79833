# libFuzzer targets for citymatch's input parsers (issue 12, "Hard inputs").
#
# A separate project, so the main (g++, Release) build never needs clang:
#
#   cmake -S fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++
#   cmake --build build-fuzz -j2
#
# scripts/fuzz.sh does this and runs every target. Only the parsers and
# what they link are compiled (explicit lists below, not the layer globs),
# instrumented with -fsanitize=fuzzer-no-link,address,undefined; the
# targets link with -fsanitize=fuzzer,address,undefined. OpenCV, LibTorch,
# libcitygml, Xerces-C and PROJ are Debian's uninstrumented libraries.
cmake_minimum_required(VERSION 3.16)
project(citymatch_fuzz LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

get_filename_component(CITYMATCH_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)
set(SRC ${CITYMATCH_ROOT}/src/citymatch)

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(citygml REQUIRED)
# As in the main CMakeLists: Debian's citygml config names libgdal.so, which
# only libgdal-dev provides; use the versioned runtime library instead.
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
find_package(XercesC REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PROJ REQUIRED IMPORTED_TARGET proj)
# The image checks run the formats' own decoders; zip CRCs use zlib.
find_package(ZLIB REQUIRED)
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(TIFF REQUIRED)

# UBSan findings stop the run like ASan's (libFuzzer then saves the input).
set(FUZZ_COMPILE_FLAGS -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined
    -fno-sanitize-recover=undefined)
set(FUZZ_LINK_FLAGS -fsanitize=fuzzer,address,undefined)

# Everything but the checkpoint reader: no LibTorch.
add_library(fuzz_parsers STATIC
  ${SRC}/core/error.cc
  ${SRC}/core/file_util.cc
  ${SRC}/core/format.cc
  ${SRC}/core/log.cc
  ${SRC}/core/utf8.cc
  ${SRC}/geometry/camera.cc
  ${SRC}/geometry/polygon.cc
  ${SRC}/geometry/pose_io.cc
  ${SRC}/geometry/rigid3d.cc
  ${SRC}/image/image.cc
  ${SRC}/image/image_check.cc
  ${SRC}/image/image_check_tiff_pnm.cc
  ${SRC}/citygml/city_model.cc
  ${SRC}/citygml/citygml_reader.cc
  ${SRC}/citygml/citygml3_reader.cc
  ${SRC}/citygml/cityjson_reader.cc
  ${SRC}/citygml/crs.cc
  ${SRC}/citygml/json_input.cc
  ${SRC}/citygml/xml_guard.cc
  ${SRC}/citygml/xml_tree.cc
  ${SRC}/citygml/extract.cc
  ${SRC}/core/staged_dir.cc
  ${SRC}/citygml/texture_coords_io.cc
  ${SRC}/citygml/texture_mapping.cc
  ${SRC}/rendering/renderer.cc
  ${SRC}/datasets/calibrated_pairs.cc
  ${SRC}/datasets/facade_index.cc
  ${SRC}/datasets/facade_set.cc
  ${SRC}/datasets/tum_facade.cc)
target_include_directories(fuzz_parsers PUBLIC ${CITYMATCH_ROOT}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fuzz_parsers PUBLIC ${OpenCV_LIBS} Eigen3::Eigen nlohmann_json::nlohmann_json
  Threads::Threads citygml::citygml XercesC::XercesC PkgConfig::PROJ ZLIB::ZLIB JPEG::JPEG PNG::PNG TIFF::TIFF)
target_compile_options(fuzz_parsers PRIVATE ${FUZZ_COMPILE_FLAGS})

# The checkpoint reader (zip and legacy pickle) needs LibTorch's tensors.
find_package(Torch REQUIRED)
add_library(fuzz_checkpoint STATIC
  ${SRC}/nn/checkpoint.cc
  ${SRC}/nn/pickle_vm.cc
  ${SRC}/nn/zip_archive.cc)
target_link_libraries(fuzz_checkpoint PUBLIC fuzz_parsers ${TORCH_LIBRARIES})
target_compile_options(fuzz_checkpoint PRIVATE ${FUZZ_COMPILE_FLAGS})

set(FUZZ_TARGETS seed_pairs calibrated_pairs cameras texture_coords cam_json cityjson citygml
    citygml3 image checkpoint)
foreach(name ${FUZZ_TARGETS})
  add_executable(${name}_fuzzer ${name}_fuzzer.cc fuzz_input.cc)
  target_compile_options(${name}_fuzzer PRIVATE ${FUZZ_COMPILE_FLAGS} -Wall -Wextra)
  target_link_options(${name}_fuzzer PRIVATE ${FUZZ_LINK_FLAGS})
  if(name STREQUAL "checkpoint")
    target_link_libraries(${name}_fuzzer PRIVATE fuzz_checkpoint)
  else()
    target_link_libraries(${name}_fuzzer PRIVATE fuzz_parsers)
  endif()
endforeach()
