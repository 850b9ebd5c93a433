# io: npy/npz throughput on a GraphCMR-sized vertex array.
if(TARGET posewatch_io)
  posewatch_add_benchmark(io SOURCES io_bench.cc DEPS posewatch::io)
  target_include_directories(bench_io PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endif()
# render: rasterizer (silhouette, face ids, fillConvexPoly comparison), crop/uncrop; metrics: per-sample losses.
if(TARGET posewatch_render)
  posewatch_add_benchmark(render SOURCES render_bench.cc DEPS posewatch::render opencv_imgproc)
endif()
if(TARGET posewatch_metrics)
  posewatch_add_benchmark(metrics SOURCES metrics_bench.cc DEPS posewatch::metrics)
endif()

# eval: correlations, AURC and a whole EvaluateMonitor with the default 1000 bootstrap replicates.
if(TARGET posewatch_eval)
  posewatch_add_benchmark(eval SOURCES eval_bench.cc DEPS posewatch::eval)
endif()

# body: forward pass (built-in and random SMPL-sized models, with and without pose blend shapes), regression,
# generating the built-in model.
if(TARGET posewatch_body)
  posewatch_add_benchmark(body SOURCES body_bench.cc DEPS posewatch::body)
endif()

# monitors: frame preparation, CannyM, FeatureM, TimeM, SegIoU and the whole classical suite at 224 x 224.
if(TARGET posewatch_monitors)
  posewatch_add_benchmark(monitors SOURCES monitors_bench.cc DEPS posewatch::monitors opencv_imgproc)
endif()

# data: opening a 110 000-sample dataset file, reading per-batch prediction folders, one sample's true losses.
if(TARGET posewatch_data)
  posewatch_add_benchmark(data SOURCES data_bench.cc DEPS posewatch::data posewatch::body posewatch::io)
endif()

# learn: ATOM inference latency (batch 1, packing included), training-step throughput, one augmented example, and
# the built-in segmenter (LibTorch builds).
if(TARGET posewatch_learn AND TARGET posewatch_synth)
  posewatch_add_benchmark(learn SOURCES learn_bench.cc learn_estimator_bench.cc DEPS posewatch::learn posewatch::synth opencv_imgproc)
endif()

# synth: whole split generation (samples/s at the default resolutions, 1 and 2 threads), one rendered frame, one
# sim-graphcmr prediction, and the scene-image PNG encoder against OpenCV's.
if(TARGET posewatch_synth)
  posewatch_add_benchmark(synth SOURCES synth_bench.cc DEPS posewatch::synth opencv_imgcodecs)
endif()

# soak: RSS over 100 000 online frames with 2 000 appearing / disappearing person ids, and over a long
# ScoreDataset on a folder of prediction batches; a plain program (not Google Benchmark) that prints the slopes
# and draws docs/soak_rss.png: build/bin/bench_soak --csv soak.csv --png docs/soak_rss.png
if(TARGET posewatch_pipeline)
  add_executable(bench_soak soak.cc)
  target_link_libraries(bench_soak PRIVATE posewatch::pipeline posewatch::monitors posewatch::data posewatch::io
                        opencv_imgcodecs)
  target_include_directories(bench_soak PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
endif()

# video: the watch loop on vtest.avi without the networks (decode, detect, track, classical monitors, reference).
if(TARGET posewatch_video)
  posewatch_add_benchmark(video SOURCES video_bench.cc DEPS posewatch::video posewatch::body)
endif()
