# synth tests: motion, background pools, scene rendering and ground truth, the sim-graphcmr error model, split
# generation (contract, determinism, cancellation, the data module reading it), error statistics and the CLI.
# Every split is generated in a temporary directory with procedural backgrounds; tests of the real opencv-doc
# sources skip when the package is not installed.
posewatch_add_test(synth
  SOURCES
    motion_test.cc
    background_test.cc
    scene_test.cc
    estimator_test.cc
    generate_test.cc
    statistics_test.cc
    statistics_api_test.cc
    fast_png_test.cc
    synth_cli_test.cc
    failure_classes_test.cc
    learned_split_test.cc
  DEPS posewatch::synth posewatch::data posewatch::render posewatch::metrics posewatch::io posewatch::body posewatch::estimator
       nlohmann_json::nlohmann_json opencv_imgcodecs)
if(TARGET synth_test AND TARGET posewatch_cli)
  add_dependencies(synth_test posewatch_cli)
endif()
