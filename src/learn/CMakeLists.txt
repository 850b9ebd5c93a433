# learn: ATOM (the learned monitor, paper §IV), its training with mesh augmentation, and the torch-based person
# segmentation sources. The only module that links LibTorch (built when POSEWATCH_WITH_TORCH=ON).
posewatch_add_module(learn
  SOURCES
    torch_runtime.cc
    atom_net.cc
    atom_model.cc
    atom_trainer.cc
    masks.cc
    atom_training.cc
    atom_monitor.cc
    segmenter.cc
    registry.cc
    torch_body.cc
    hmr_estimator.cc
    hmr_data.cc
    hmr_loss.cc
    hmr_training.cc
  DEPS posewatch::base posewatch::body posewatch::render posewatch::data posewatch::synth posewatch::metrics posewatch::monitors
       Eigen3::Eigen opencv_core opencv_imgproc nlohmann_json::nlohmann_json ${TORCH_LIBRARIES})
if(TARGET posewatch_learn)
  # LibTorch headers take ~20 s per file to parse on 2 cores; one precompiled header for the module.
  target_precompile_headers(posewatch_learn PRIVATE <torch/torch.h>)
endif()
