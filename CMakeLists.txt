cmake_minimum_required(VERSION 3.18)
project(thinkhead_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(THINKHEAD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

# The kernels: plain C++17, no Python. Public headers in cpp/, the generator's shared
# pipeline (used by the one-call job and the stream alike) in cpp/detail/, internal.
add_library(thinkhead_kernels STATIC
  cpp/generator.cpp
  cpp/generator_options.cpp
  cpp/retarget.cpp
  cpp/segment_index.cpp
  cpp/selection.cpp
  cpp/sliding_window.cpp
  cpp/spline_resample.cpp
  cpp/stream.cpp
  cpp/warp_blend.cpp
  cpp/detail/pipeline.cpp)
target_include_directories(thinkhead_kernels PUBLIC cpp)
target_compile_options(thinkhead_kernels PRIVATE -Wall -Wextra)

if(THINKHEAD_SANITIZE)
  set(_san -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_compile_options(thinkhead_kernels PUBLIC ${_san})
  target_link_options(thinkhead_kernels PUBLIC ${_san})
endif()

pybind11_add_module(_core MODULE WITH_SOABI cpp/bindings.cpp)
target_link_libraries(_core PRIVATE thinkhead_kernels)
install(TARGETS _core DESTINATION thinkhead_native)

# The renderer (cpp/renderer/): a module of its own, so that the kernels never link GL.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/renderer/CMakeLists.txt)
  add_subdirectory(cpp/renderer)
endif()
