# estimator tests: batched inference over a dataset (with an ImageEstimator test double and, in a LibTorch build,
# a tiny untrained posewatch-hmr), the predictions file contract. Splits are generated with synth in temporary
# directories.
posewatch_add_test(estimator
  SOURCES estimate_dataset_test.cc predictions_file_test.cc
  DEPS posewatch::estimator posewatch::synth posewatch::data posewatch::io posewatch::body posewatch::render
       opencv_imgcodecs)
