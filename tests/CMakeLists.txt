# Every tests/test_*.c is one ctest test linked against libcls and tests/testutil.h.
# Tests that read ../shared/corpus find it through CLS_CORPUS_DIR (environment variable
# first, then the compile-time default) and skip (ctest exit code 77) when it is absent.
get_filename_component(CLS_DEFAULT_CORPUS "${CMAKE_SOURCE_DIR}/../shared/corpus" ABSOLUTE)
file(GLOB TEST_SRC CONFIGURE_DEPENDS test_*.c)
foreach(src ${TEST_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE cls PkgConfig::JSONC)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    CLS_CORPUS_DEFAULT="${CLS_DEFAULT_CORPUS}"
    CLS_BINARY="$<TARGET_FILE:cls_cli>"
    CLS_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    CLS_EXAMPLES="${CMAKE_SOURCE_DIR}/examples")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1500)
endforeach()
# White-box tests include a module's internal header, and with it that module's private
# libraries (export's cairo).
target_link_libraries(test_export PRIVATE PkgConfig::CAIRO)
# The plot orientation test reads its PNGs back with cairo.
target_link_libraries(test_plot_orientation PRIVATE PkgConfig::CAIRO)
# The ZIP guard's test crafts its edge-case chunk with zlib (OpenEXR's own compressor).
find_package(ZLIB REQUIRED)
target_link_libraries(test_exr_zip_guard PRIVATE ZLIB::ZLIB)
# Command-line tests (shell): each tests/cli_*.sh runs with the cls binary and corpus dir.
file(GLOB CLI_TESTS CONFIGURE_DEPENDS cli_*.sh)
foreach(sh ${CLI_TESTS})
  get_filename_component(name ${sh} NAME_WE)
  add_test(NAME ${name} COMMAND bash ${sh} $<TARGET_FILE:cls_cli> ${CLS_DEFAULT_CORPUS} ${CMAKE_CURRENT_BINARY_DIR}/tmp/${name})
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
endforeach()
# The install (docs/INSTALL.md): staged with cmake --install, a consumer built against it with
# pkg-config and with find_package(cls), run.
add_test(NAME install_consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer.sh ${CMAKE_BINARY_DIR}
         ${CMAKE_CURRENT_BINARY_DIR}/tmp/install_consumer ${CLS_SANITIZE})
set_tests_properties(install_consumer PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
# The MPI build (-DCLS_MPI=ON, docs/SCALE.md): N processes against one, with mpirun.
add_executable(lf_diff lf_diff.c)
target_link_libraries(lf_diff PRIVATE cls)
if(CLS_MPI)
  find_program(MPIEXEC_PROG NAMES mpirun mpiexec REQUIRED)
  add_test(NAME mpi_run COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mpi_run.sh ${MPIEXEC_PROG} $<TARGET_FILE:cls_cli>
           $<TARGET_FILE:lf_diff> ${CLS_DEFAULT_CORPUS} ${CMAKE_CURRENT_BINARY_DIR}/tmp/mpi_run)
  set_tests_properties(mpi_run PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1500)
endif()
