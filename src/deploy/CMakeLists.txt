# deploy: posewatch's networks as ONNX files (Debian's libonnx protobuf classes, the ONNX checker and shape
# inference) and their check against LibTorch through OpenCV's ONNX importer (cv::dnn). Built with learn.
posewatch_add_module(deploy
  SOURCES
    onnx_graph.cc
    onnx_export.cc
    onnx_verify.cc
  DEPS posewatch::base posewatch::io posewatch::data posewatch::render posewatch::learn
       onnx onnx_proto opencv_core opencv_imgproc opencv_imgcodecs opencv_dnn nlohmann_json::nlohmann_json
       ${TORCH_LIBRARIES})
if(TARGET posewatch_deploy)
  target_precompile_headers(posewatch_deploy PRIVATE <torch/torch.h>)
endif()
