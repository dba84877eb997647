cmake_minimum_required(VERSION 3.18)
project(cls VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
# the module archives also go whole into libcls.so (below)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)

option(CLS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
add_compile_options(-Wall -Wextra)
add_compile_definitions(_POSIX_C_SOURCE=200809L)
if(CLS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer harnesses (fuzz/, docs/FUZZING.md): everything instrumented for coverage and built
# with AddressSanitizer and UBSan; needs clang (CC=clang CXX=clang++; fuzz/run.sh does it).
option(CLS_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang)" OFF)
if(CLS_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CLS_FUZZ needs clang: configure with CC=clang CXX=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(OPENEXR REQUIRED IMPORTED_TARGET OpenEXR)
# XXH3-64 checksums of a canned source's node values (core/lf_exr.c, clsChecksum)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
pkg_check_modules(JSONC REQUIRED IMPORTED_TARGET json-c)
pkg_check_modules(CRYPTO REQUIRED IMPORTED_TARGET libcrypto)
# Raw camera images: PNG and TIFF decoded directly (acquire/image_png.c, image_tiff.c), not
# through OpenCV's imgcodecs, which links about 140 libraries every command paid for at start-up.
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)
pkg_check_modules(TIFF REQUIRED IMPORTED_TARGET libtiff-4>=4.5)
find_package(OpenMP REQUIRED COMPONENTS C)
find_package(Threads REQUIRED) # the TM-25 reader's read-ahead thread
find_package(ZLIB REQUIRED) # the viewer page's gzip payload (view/)
# FLANN's pkg-config file drags in HDF5 and MPI for its C++ I/O; the C API needs neither.
find_library(FLANN_LIB flann REQUIRED)
find_path(FLANN_INCLUDE flann/flann.h REQUIRED)
find_library(M_LIB m)
# OpenGL through EGL (headless; Mesa's llvmpipe serves without a GPU): glvnd's libOpenGL + libEGL
find_library(EGL_LIB EGL REQUIRED)
find_library(OPENGL_LIB OpenGL REQUIRED)
# OpenCV (chessboard corners, sub-pixel refinement) and Ceres (calibration), reached only from
# the thin C++ adapters in calibrate/. Debian's per-module -dev packages ship no pkg-config or
# CMake file for OpenCV, so the three modules are found one by one.
find_path(OPENCV_INCLUDE opencv2/core.hpp PATHS /usr/include/opencv4 REQUIRED)
foreach(m core imgproc calib3d)
  find_library(OPENCV_${m}_LIB opencv_${m} REQUIRED)
  list(APPEND OPENCV_LIBS ${OPENCV_${m}_LIB})
endforeach()
find_package(Ceres REQUIRED)

# One static library per module folder (docs/ARCHITECTURE.md §2). Each sees its own folder and,
# through cls_core's PUBLIC include directory, core/ — nothing else: a module that includes
# another module's header does not compile. Third-party libraries are PRIVATE to the module
# that uses them. `cls` bundles them all for the command, the tests and the benchmarks.
# (tests/cli_layering.sh checks the same rule by reading the #includes.)
file(GLOB CORE_SRC CONFIGURE_DEPENDS core/*.c)
file(GLOB ACQUIRE_SRC CONFIGURE_DEPENDS acquire/*.c)
file(GLOB CALIBRATE_SRC CONFIGURE_DEPENDS calibrate/*.c calibrate/*.cpp)
file(GLOB RESAMPLE_SRC CONFIGURE_DEPENDS resample/*.c)
file(GLOB EXPORT_SRC CONFIGURE_DEPENDS export/*.c)
file(GLOB PHOTOMETRY_SRC CONFIGURE_DEPENDS photometry/*.c)
file(GLOB RENDER_SRC CONFIGURE_DEPENDS render/*.c)
file(GLOB GENERATORS_SRC CONFIGURE_DEPENDS generators/*.c)
file(GLOB VERIFY_SRC CONFIGURE_DEPENDS verify/*.c)
file(GLOB VIEW_SRC CONFIGURE_DEPENDS view/*.c)

add_library(cls_core STATIC ${CORE_SRC})
target_include_directories(cls_core PUBLIC core)
# OpenEXR's header is part of no public header, but OpenMP's pragmas and libm are used
# everywhere above core, so those two travel with it
target_link_libraries(cls_core PUBLIC OpenMP::OpenMP_C ${M_LIB} PRIVATE PkgConfig::OPENEXR PkgConfig::XXHASH PkgConfig::DEFLATE)

add_library(cls_acquire STATIC ${ACQUIRE_SRC})
target_include_directories(cls_acquire PUBLIC acquire)
target_link_libraries(cls_acquire PUBLIC cls_core PRIVATE PkgConfig::OPENEXR PkgConfig::JSONC PkgConfig::PNG PkgConfig::TIFF
                      PkgConfig::DEFLATE
                      Threads::Threads)

add_library(cls_calibrate STATIC ${CALIBRATE_SRC})
target_include_directories(cls_calibrate PUBLIC calibrate PRIVATE ${OPENCV_INCLUDE})
target_link_libraries(cls_calibrate PUBLIC cls_core PRIVATE PkgConfig::JSONC ${OPENCV_LIBS} Ceres::ceres)

add_library(cls_resample STATIC ${RESAMPLE_SRC})
target_include_directories(cls_resample PUBLIC resample PRIVATE ${FLANN_INCLUDE})
target_link_libraries(cls_resample PUBLIC cls_core PRIVATE ${FLANN_LIB})

add_library(cls_export STATIC ${EXPORT_SRC})
target_include_directories(cls_export PUBLIC export)
target_link_libraries(cls_export PUBLIC cls_core PRIVATE PkgConfig::OPENEXR PkgConfig::CAIRO)

add_library(cls_photometry STATIC ${PHOTOMETRY_SRC})
target_include_directories(cls_photometry PUBLIC photometry)
target_link_libraries(cls_photometry PUBLIC cls_core)

add_library(cls_render STATIC ${RENDER_SRC})
target_include_directories(cls_render PUBLIC render)
target_link_libraries(cls_render PUBLIC cls_core PRIVATE ${EGL_LIB} ${OPENGL_LIB})

# Above the stages: the generators (synthetic lamps, ray synthesis, the camera simulator),
# which write acquire's files, and the verification, which reads every kind of source.
add_library(cls_generators STATIC ${GENERATORS_SRC})
target_include_directories(cls_generators PUBLIC generators)
target_link_libraries(cls_generators PUBLIC cls_acquire cls_core PRIVATE PkgConfig::JSONC)

add_library(cls_verify STATIC ${VERIFY_SRC})
target_include_directories(cls_verify PUBLIC verify)
target_link_libraries(cls_verify PUBLIC cls_generators cls_photometry cls_acquire cls_core)

# The browser viewer (docs/VIEW.md): the page view/page.html goes into the library as a C array.
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/view_page.c
                   COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_SOURCE_DIR}/view/page.html -DOUT=${CMAKE_BINARY_DIR}/view_page.c
                           -P ${CMAKE_SOURCE_DIR}/view/embed.cmake
                   DEPENDS view/page.html view/embed.cmake VERBATIM)
add_library(cls_view STATIC ${VIEW_SRC} ${CMAKE_BINARY_DIR}/view_page.c)
target_include_directories(cls_view PUBLIC view)
target_link_libraries(cls_view PUBLIC cls_core PRIVATE PkgConfig::JSONC PkgConfig::OPENEXR ZLIB::ZLIB)

# The cluster module (docs/SCALE.md): the command's MPI adapter, one of two files. Off by
# default, so that the README's commands need no MPI; -DCLS_MPI=ON builds it on Open MPI.
option(CLS_MPI "run cls resample and cls render SCENE on several processes under mpirun (Open MPI)" OFF)
if(CLS_MPI)
  find_package(MPI REQUIRED COMPONENTS C)
  add_library(cls_cluster STATIC cluster/cluster_mpi.c)
  target_link_libraries(cls_cluster PUBLIC cls_core PRIVATE MPI::MPI_C)
else()
  add_library(cls_cluster STATIC cluster/cluster_one.c)
  target_link_libraries(cls_cluster PUBLIC cls_core)
endif()
target_include_directories(cls_cluster PUBLIC cluster)

add_library(cls INTERFACE)
target_link_libraries(cls INTERFACE cls_view cls_verify cls_generators cls_acquire cls_calibrate cls_resample cls_photometry
                      cls_export cls_render cls_core)
# the tests and benchmarks read OpenEXR and JSON themselves
target_link_libraries(cls INTERFACE PkgConfig::OPENEXR PkgConfig::JSONC)

# The command, built twice (cli/main.c): cls-all runs every subcommand; cls runs --help, lamps,
# info and validate itself and hands the others to cls-all, linking only the libraries its own
# commands use (--as-needed drops the rest), so that it starts in a few milliseconds.
file(GLOB CLI_SRC CONFIGURE_DEPENDS cli/*.c)
add_executable(cls_all ${CLI_SRC})
set_target_properties(cls_all PROPERTIES OUTPUT_NAME cls-all)
target_link_libraries(cls_all PRIVATE cls cls_cluster PkgConfig::JSONC PkgConfig::CRYPTO)
target_compile_definitions(cls_all PRIVATE CLS_GIT_VERSION="${PROJECT_VERSION}")
set(CLI_LIGHT_SRC cli/main.c cli/args.c cli/common.c cli/inputs.c cli/cmd_info.c cli/cmd_validate.c cli/cmd_lamps.c)
add_executable(cls_cli ${CLI_LIGHT_SRC})
set_target_properties(cls_cli PROPERTIES OUTPUT_NAME cls)
target_link_options(cls_cli PRIVATE -Wl,--as-needed)
target_link_libraries(cls_cli PRIVATE cls PkgConfig::JSONC)
target_compile_definitions(cls_cli PRIVATE CLS_GIT_VERSION="${PROJECT_VERSION}" CLS_LIGHT=1)
add_dependencies(cls_cli cls_all) # every use of cls needs cls-all beside it
if(CLS_MPI)
  target_compile_definitions(cls_all PRIVATE CLS_WITH_MPI=1)
  target_compile_definitions(cls_cli PRIVATE CLS_WITH_MPI=1)
endif()

# ---------------------------------------------------------------- install (docs/INSTALL.md)
# libcls.so: every module archive whole, one shared library for other programs. Its third-party
# libraries are its own (private): a consumer links -lcls and nothing else. Only the cls_*
# symbols are exported (the version script); SONAME libcls.so.MAJOR.MINOR while the API is 0.x.
set(CLS_MODULES cls_view cls_verify cls_generators cls_acquire cls_calibrate cls_resample cls_photometry cls_export cls_render
    cls_core)
# (Not in the fuzz build: clang keeps the sanitizer runtime out of shared libraries.)
if(NOT CLS_FUZZ)
  file(WRITE ${CMAKE_BINARY_DIR}/libcls.c "/* libcls.so: the module archives, whole (CMakeLists.txt) */\n")
  file(WRITE ${CMAKE_BINARY_DIR}/libcls.map "{ global: cls_*; local: *; };\n")
  add_library(cls_shared SHARED ${CMAKE_BINARY_DIR}/libcls.c)
  set_target_properties(cls_shared PROPERTIES OUTPUT_NAME cls EXPORT_NAME cls VERSION ${PROJECT_VERSION}
                        SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
  set(CLS_WHOLE "")
  foreach(m ${CLS_MODULES})
    list(APPEND CLS_WHOLE $<TARGET_FILE:${m}>)
  endforeach()
  target_link_options(cls_shared PRIVATE -Wl,--whole-archive ${CLS_WHOLE} -Wl,--no-whole-archive
                      -Wl,--version-script=${CMAKE_BINARY_DIR}/libcls.map)
  if(NOT CLS_SANITIZE)
    target_link_options(cls_shared PRIVATE -Wl,--no-undefined) # every symbol resolved inside or by its libraries
  endif()
  target_link_libraries(cls_shared PRIVATE ${CLS_MODULES})
  target_include_directories(cls_shared INTERFACE $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cls>)
  # the public headers: one per module (internal_*.h stay in the tree), flat under include/cls/
  file(GLOB CLS_PUBLIC_HEADERS core/cls_*.h acquire/cls_*.h calibrate/cls_*.h resample/cls_*.h export/cls_*.h
       photometry/cls_*.h render/cls_*.h generators/cls_*.h verify/cls_*.h view/cls_*.h)
  install(TARGETS cls_shared EXPORT clsTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(FILES ${CLS_PUBLIC_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/cls)
  install(EXPORT clsTargets NAMESPACE cls:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cls)
endif()
install(TARGETS cls_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS cls_all RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/cls) # cls finds it there (cli/main.c)
include(CMakePackageConfigHelpers)
configure_package_config_file(packaging/clsConfig.cmake.in ${CMAKE_BINARY_DIR}/clsConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cls)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/clsConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/clsConfig.cmake ${CMAKE_BINARY_DIR}/clsConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cls)
# pkg-config: the prefix is found from the .pc file's own place, so a staged or relocated tree works
string(REGEX REPLACE "[^/]+" ".." CLS_PC_UP "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
configure_file(packaging/cls.pc.in ${CMAKE_BINARY_DIR}/cls.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/cls.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(FILES packaging/cls.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES packaging/cls.bash-completion DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions RENAME cls)
# the Python module (docs/PYTHON.md), where Debian's python3 looks for modules under /usr
install(DIRECTORY python/cls DESTINATION ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages PATTERN __pycache__ EXCLUDE)
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs)
# cpack -G DEB (from the build folder): a Debian package of all of it, its dependencies from
# dpkg-shlibdeps
set(CPACK_PACKAGE_NAME cls)
set(CPACK_PACKAGE_VENDOR "cls developers")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "canned light sources: measured lamps as 4D light fields")
set(CPACK_PACKAGE_CONTACT "cls developers <cls@localhost>")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_GENERATOR DEB)
include(CPack)

enable_testing()
add_subdirectory(tests)
add_subdirectory(bench)
add_subdirectory(fuzz)
