posewatch_add_test(deploy
  SOURCES onnx_export_test.cc
  DEPS posewatch::deploy posewatch::learn posewatch::synth)
