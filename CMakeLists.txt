cmake_minimum_required(VERSION 3.18)
project(prtfarm VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(PRT_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(PRT_WERROR "Treat warnings as errors" OFF)

add_compile_options(-Wall -Wextra)
# Stored results are bit-exact across processors: no multiply-add contraction anywhere.
add_compile_options(-ffp-contract=off)
add_compile_definitions(_POSIX_C_SOURCE=200809L _DEFAULT_SOURCE)
if(PRT_WERROR)
  add_compile_options(-Werror)
endif()
if(PRT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
pkg_check_modules(OPENEXR REQUIRED IMPORTED_TARGET OpenEXR)
pkg_check_modules(LAPACKE REQUIRED IMPORTED_TARGET lapacke)
pkg_check_modules(BLAS REQUIRED IMPORTED_TARGET blas)
pkg_check_modules(OPENMESH REQUIRED IMPORTED_TARGET openmesh)
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
pkg_check_modules(FONTCONFIG REQUIRED IMPORTED_TARGET fontconfig)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
pkg_check_modules(SQLITE REQUIRED IMPORTED_TARGET sqlite3)
pkg_check_modules(ZMQ REQUIRED IMPORTED_TARGET libzmq)
pkg_check_modules(CZMQ REQUIRED IMPORTED_TARGET libczmq)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd)
find_package(embree 3 QUIET)

# common/: the libraries, one concept a folder and a target, each linking only what it needs
# (docs/architecture.md draws the graph). A target sees the headers of the targets it links
# and no others: a kernel that includes a farm header (proto.h, cache.h) does not build.
function(prt_library name)
  file(GLOB _src CONFIGURE_DEPENDS common/${name}/*.c common/${name}/*.cpp)
  add_library(prt_${name} STATIC ${_src})
  target_include_directories(prt_${name} PUBLIC ${CMAKE_SOURCE_DIR}/common/${name})
  target_link_libraries(prt_${name} PUBLIC ${ARGN})
endfunction()

# base: errors, random numbers, hashing (libsodium), checksums, SIMD paths
prt_library(base PkgConfig::SODIUM Threads::Threads m)
target_compile_definitions(prt_base PUBLIC PRT_VERSION="${PROJECT_VERSION}")
# sh: basis, rotation, sampling patterns, projection (LAPACK for the study's QR), zonal, Gaunt
prt_library(sh prt_base PkgConfig::LAPACKE PkgConfig::BLAS)
# io: images (OpenEXR through a C++ shim, PNG, HDR, PFM)
prt_library(io prt_base PkgConfig::OPENEXR PkgConfig::PNG)
# geom: meshes (OpenMesh shim), ray casting backends, camera, trace, occlusion
prt_library(geom prt_base PkgConfig::OPENMESH)
if(embree_FOUND)
  target_compile_definitions(prt_geom PUBLIC HAVE_EMBREE=1)
  target_link_libraries(prt_geom PUBLIC embree)
endif()
# light: environment maps and their sampling, occlusion coefficients, transfer, shade, reference
prt_library(light prt_sh prt_io prt_geom)
# The AVX2 kernel is the one file built for AVX2; it runs only when the processor has it.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set_source_files_properties(common/light/coeffs_avx2.c PROPERTIES COMPILE_OPTIONS -mavx2)
endif()
# figure: plots and the method's figures as PNG (Cairo); the worker does not link it
prt_library(figure prt_light PkgConfig::CAIRO PkgConfig::FONTCONFIG)
# wire: the protocol and the ZeroMQ helpers (the only target that links ZeroMQ)
prt_library(wire prt_geom PkgConfig::ZMQ PkgConfig::CZMQ)
# cache: the SQLite store (the only target that links SQLite)
prt_library(cache prt_base PkgConfig::SQLITE)
# Everything, for the coordinator, the tests and the benchmarks.
add_library(prtcommon INTERFACE)
target_link_libraries(prtcommon INTERFACE prt_light prt_figure prt_wire prt_cache)

file(GLOB PRT_COORDINATOR_SOURCES CONFIGURE_DEPENDS coordinator/*.c)
add_executable(prt-coordinator ${PRT_COORDINATOR_SOURCES})
target_link_libraries(prt-coordinator PRIVATE prtcommon PkgConfig::CZMQ PkgConfig::MHD)
# `view` serves the page's files from the source tree unless --web names another folder.
target_compile_definitions(prt-coordinator PRIVATE PRT_WEB_DIR="${CMAKE_SOURCE_DIR}/web/viewer")

file(GLOB PRT_WORKER_SOURCES CONFIGURE_DEPENDS worker/*.c)
# The worker checks its --connect endpoint with the coordinator's command-line parsing.
add_executable(prt-worker ${PRT_WORKER_SOURCES} coordinator/cli.c)
target_include_directories(prt-worker PRIVATE coordinator)
target_link_libraries(prt-worker PRIVATE prt_light prt_wire PkgConfig::CZMQ)

# bench/: each bench_NAME.c is the program bench-NAME.
file(GLOB PRT_BENCH_SOURCES CONFIGURE_DEPENDS bench/bench_*.c)
foreach(src ${PRT_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "bench_" "bench-" exe ${name})
  add_executable(${exe} ${src})
  target_link_libraries(${exe} PRIVATE prtcommon)
endforeach()
# bench-mesh also loads meshes through the cache as the commands do.
target_sources(bench-mesh PRIVATE coordinator/mesh_store.c)
target_include_directories(bench-mesh PRIVATE coordinator)

enable_testing()
add_subdirectory(tests)
