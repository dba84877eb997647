# Benchmarks print their figures; they are never part of ctest's pass/fail.
file(GLOB BENCH_SRC CONFIGURE_DEPENDS bench_*.c)
foreach(src ${BENCH_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE cls)
endforeach()
# bench_camera drives the cls command (simulate, calibrate, resample) and measures each run.
target_compile_definitions(bench_camera PRIVATE CLS_BINARY="$<TARGET_FILE:cls_cli>")
target_link_libraries(bench_camera PRIVATE PkgConfig::JSONC)
add_dependencies(bench_camera cls_cli)
# bench_startup runs the cls command (and cls-all beside it) as processes.
get_filename_component(CLS_BENCH_CORPUS "${CMAKE_SOURCE_DIR}/../shared/corpus" ABSOLUTE)
target_compile_definitions(bench_startup PRIVATE CLS_BINARY="$<TARGET_FILE:cls_cli>" CLS_CORPUS_DEFAULT="${CLS_BENCH_CORPUS}")
add_dependencies(bench_startup cls_cli)
# bench_bigfile writes a large ray file with the cls command and resamples it (wall, RSS).
target_compile_definitions(bench_bigfile PRIVATE CLS_BINARY="$<TARGET_FILE:cls_cli>")
target_link_libraries(bench_bigfile PRIVATE PkgConfig::JSONC)
add_dependencies(bench_bigfile cls_cli)
