# learn: the networks (ATOM, the learned monitor of paper §IV; posewatch-hmr, the estimator; the segmenter; the
# probe), their training, and the torch-based person segmentation sources. The only module that links LibTorch
# (built when POSEWATCH_WITH_TORCH=ON). One target, its sources in one folder per product:
#   nn/           LibTorch plumbing every network shares: the ResNet encoders, the fast inference encoder and its
#                 cache, autocast, channels-last training, the torch body model, model-file archives and their
#                 JSON fields, precision
#   training/     the trainers' shared loop pieces: schedules, checkpoints, stop reasons, the optimizer
#   distributed/  several processes training one network: process group, gradient averaging, sync batch norm
#   atom/ hmr/ segmenter/ probe/   one product each: its network, model file, training and monitor
#   registry.cc   plugs the learned monitors and segmenter into monitors' factory registry
# The public headers stay flat in include/posewatch/learn/, so that an installed user's include paths do not
# depend on this layout; private headers are included by their path below src/ ("learn/nn/atom_net.h").
posewatch_add_module(learn
  SOURCES
    nn/torch_runtime.cc
    nn/precision.cc
    nn/atom_net.cc
    nn/fast_encoder.cc
    nn/torch_body.cc
    training/stop_reason.cc
    training/training_loop.cc
    training/checkpoint.cc
    training/fused_adamw.cc
    distributed/distributed.cc
    distributed/process_group.cc
    distributed/sync_batch_norm.cc
    atom/atom_model.cc
    atom/atom_examples.cc
    atom/atom_train_options.cc
    atom/atom_image_augment.cc
    atom/atom_train_summary.cc
    atom/atom_train_loop.cc
    atom/masks.cc
    atom/atom_dataset_source.cc
    atom/atom_train_dataset.cc
    atom/atom_monitor.cc
    segmenter/segmenter_model.cc
    segmenter/segmenter_training.cc
    segmenter/segmentation_sources.cc
    hmr/hmr_estimator.cc
    hmr/hmr_data.cc
    hmr/hmr_loss.cc
    hmr/hmr_training.cc
    probe/probe_model.cc
    probe/probe_monitor.cc
    probe/probe_training.cc
    registry.cc
  DEPS posewatch::base posewatch::io posewatch::body posewatch::render posewatch::data posewatch::synth posewatch::metrics posewatch::monitors posewatch::eval posewatch::geometry
       Eigen3::Eigen opencv_core opencv_imgproc nlohmann_json::nlohmann_json ${TORCH_LIBRARIES})
if(TARGET posewatch_learn)
  # LibTorch headers take ~20 s per file to parse on 2 cores; one precompiled header for the module.
  target_precompile_headers(posewatch_learn PRIVATE <torch/torch.h>)
  # The optimizer's single pass vectorises its square root only without errno (its argument is never negative);
  # the flag changes predefined macros, so this file does without the precompiled header (it includes little).
  set_source_files_properties(training/fused_adamw.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno
                              SKIP_PRECOMPILE_HEADERS ON)
endif()
