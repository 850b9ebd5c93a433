# estimator: the monitored network as the online loop sees it — the ImageEstimator interface ((image, box) ->
# GraphCMR outputs), headers only. It knows no dataset, so that `monitors` (the online API) links it without
# linking `data`: batched inference over a dataset and the predictions .npz writer are in `data`
# (data/estimate_dataset.h, data/predictions_file.h). No LibTorch: the learned posewatch-hmr implements the
# interface in `learn`.
posewatch_add_module(estimator
  DEPS posewatch::base posewatch::geometry posewatch::body opencv_core)
