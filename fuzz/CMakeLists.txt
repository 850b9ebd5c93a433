# libFuzzer harnesses: one executable per parser of outside input, built with clang, ASan and UBSan
# (POSEWATCH_BUILD_FUZZERS=ON; see `make fuzz` and scripts/run-fuzz.sh). Never part of the default build.
# fuzz_<name> is built from fuzz/<name>_fuzzer.cc; its seed corpus is fuzz/corpus/<name>/ (made by
# fuzz/make_seeds.py, committed), its dictionary fuzz/dicts/<name>.dict when there is one.
set(POSEWATCH_FUZZERS npy_header npy npz csv body_model dataset_json predictions score_csv image_header reject_rules
    shard_line mot_boxes)
set(fuzz_deps_npy_header posewatch::io)
set(fuzz_deps_npy posewatch::io)
set(fuzz_deps_npz posewatch::io)
set(fuzz_deps_csv posewatch::io)
set(fuzz_deps_image_header posewatch::io)
set(fuzz_deps_body_model posewatch::body)
set(fuzz_deps_dataset_json posewatch::data)
set(fuzz_deps_predictions posewatch::data)
set(fuzz_deps_score_csv posewatch::pipeline posewatch::data)
set(fuzz_deps_reject_rules posewatch::monitors)
set(fuzz_deps_shard_line posewatch::pipeline)
set(fuzz_deps_mot_boxes posewatch::video)
# The learn module's model and checkpoint loaders, with LibTorch only (POSEWATCH_WITH_TORCH=ON; LibTorch itself is
# Debian's uninstrumented build). Its seeds are written at run time by fuzz_learn_models_seeds (no committed
# corpus: even the smallest networks are hundreds of KiB).
# learn_metadata: the JSON records of those files, stored by the harness in archives with valid checksums.
if(TARGET posewatch_learn)
  list(APPEND POSEWATCH_FUZZERS learn_models learn_metadata)
  foreach(name learn_models learn_metadata)
    set(fuzz_deps_${name} posewatch::learn)
    add_executable(fuzz_${name}_seeds ${name}_seeds.cc)
    target_link_libraries(fuzz_${name}_seeds PRIVATE posewatch::learn)
    target_include_directories(fuzz_${name}_seeds PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/fuzz)
    set_target_properties(fuzz_${name}_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  endforeach()
endif()

foreach(name IN LISTS POSEWATCH_FUZZERS)
  add_executable(fuzz_${name} ${name}_fuzzer.cc)
  target_link_libraries(fuzz_${name} PRIVATE ${fuzz_deps_${name}})
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests
                                                  ${PROJECT_SOURCE_DIR}/fuzz)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
