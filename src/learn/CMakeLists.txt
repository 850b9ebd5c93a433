# learn: ATOM (the learned monitor, paper §IV), its training with mesh augmentation, and the torch-based person
# segmentation sources. The only module that links LibTorch (built when POSEWATCH_WITH_TORCH=ON).
posewatch_add_module(learn
  SOURCES
    torch_runtime.cc
    precision.cc
    stop_reason.cc
    training_loop.cc
    checkpoint.cc
    distributed.cc
    process_group.cc
    sync_batch_norm.cc
    atom_net.cc
    atom_model.cc
    atom_examples.cc
    atom_train_options.cc
    atom_image_augment.cc
    atom_train_summary.cc
    atom_train_loop.cc
    masks.cc
    atom_dataset_source.cc
    atom_train_dataset.cc
    atom_monitor.cc
    segmenter_model.cc
    segmenter_training.cc
    segmentation_sources.cc
    registry.cc
    torch_body.cc
    hmr_estimator.cc
    hmr_data.cc
    hmr_loss.cc
    hmr_training.cc
    probe_model.cc
    probe_monitor.cc
    probe_training.cc
  DEPS posewatch::base posewatch::io posewatch::body posewatch::render posewatch::data posewatch::synth posewatch::metrics posewatch::monitors posewatch::eval posewatch::geometry
       Eigen3::Eigen opencv_core opencv_imgproc nlohmann_json::nlohmann_json ${TORCH_LIBRARIES})
if(TARGET posewatch_learn)
  # LibTorch headers take ~20 s per file to parse on 2 cores; one precompiled header for the module.
  target_precompile_headers(posewatch_learn PRIVATE <torch/torch.h>)
endif()
