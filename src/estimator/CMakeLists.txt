# estimator: the monitored network as the online loop sees it — the ImageEstimator interface ((image, box) ->
# GraphCMR outputs), batched inference over a dataset and the predictions .npz writer. No LibTorch: the learned
# posewatch-hmr implements the interface in `learn`.
posewatch_add_module(estimator
  SOURCES estimate_dataset.cc predictions_file.cc
  DEPS posewatch::base posewatch::io posewatch::geometry posewatch::body posewatch::data opencv_core)
