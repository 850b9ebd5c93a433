# synth: the synthetic pedestrian benchmark (real opencv-doc backgrounds, procedural motion, shaded people,
# occluders) and the simulated estimator sim-graphcmr. OpenCV for images and the street video; no LibTorch.
# zlib (a libpng dependency, always present) for the fast PNG encoder of the scene images.
find_package(ZLIB REQUIRED)
posewatch_add_module(synth
  SOURCES
    motion.cc
    background.cc
    person_render.cc
    scene.cc
    estimator.cc
    generate.cc
    fast_png.cc
    statistics.cc
    failure_classes.cc
  DEPS posewatch::base posewatch::io posewatch::body posewatch::geometry posewatch::render posewatch::metrics posewatch::estimator
       Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio
  PRIVATE_DEPS nlohmann_json::nlohmann_json ZLIB::ZLIB)
