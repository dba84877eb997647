# The fuzz harnesses (docs/FUZZING.md): one per parser, each a LLVMFuzzerTestOneInput in
# fuzz_NAME.c.
#  - Every build: fuzz_replay_NAME (the harness with replay.c's main) and a ctest of the same
#    name that feeds it the seeds (fuzz/seeds/NAME), the saved crash inputs
#    (fuzz/crashes/NAME) and the real files of ../shared/corpus read in place (when present).
#  - With -DCLS_FUZZ=ON and clang: fuzz_NAME, the libFuzzer binary (target `fuzzers`;
#    fuzz/run.sh builds and runs them).
get_filename_component(FUZZ_CORPUS "${CMAKE_SOURCE_DIR}/../shared/corpus" ABSOLUTE)
set(FUZZ_HARNESSES tm25 ies ldt clsexr manifest calib scene)
# the real files each harness also replays (in place; skipped when the corpus is absent)
set(FUZZ_CORPUS_tm25 tm25)
set(FUZZ_CORPUS_ies ies)
set(FUZZ_CORPUS_ldt ldt)
set(FUZZ_EXTRA_scene ${CMAKE_SOURCE_DIR}/examples)
set(FUZZ_SCENE_LIGHT ${CMAKE_CURRENT_SOURCE_DIR}/seeds/clsexr/disk-2x2x2x2.cls.exr)

if(CLS_FUZZ)
  add_custom_target(fuzzers)
endif()
foreach(h ${FUZZ_HARNESSES})
  add_executable(fuzz_replay_${h} fuzz_${h}.c replay.c)
  target_link_libraries(fuzz_replay_${h} PRIVATE cls)
  set(paths ${CMAKE_CURRENT_SOURCE_DIR}/seeds/${h} --optional ${CMAKE_CURRENT_SOURCE_DIR}/crashes/${h} ${FUZZ_EXTRA_${h}})
  foreach(c ${FUZZ_CORPUS_${h}})
    list(APPEND paths ${FUZZ_CORPUS}/${c})
  endforeach()
  add_test(NAME fuzz_replay_${h} COMMAND fuzz_replay_${h} ${paths})
  set_tests_properties(fuzz_replay_${h} PROPERTIES TIMEOUT 600 ENVIRONMENT "FUZZ_SCENE_LIGHT=${FUZZ_SCENE_LIGHT}")
  if(CLS_FUZZ)
    add_executable(fuzz_${h} fuzz_${h}.c)
    target_link_libraries(fuzz_${h} PRIVATE cls)
    target_link_options(fuzz_${h} PRIVATE -fsanitize=fuzzer)
    add_dependencies(fuzzers fuzz_${h})
  endif()
endforeach()
