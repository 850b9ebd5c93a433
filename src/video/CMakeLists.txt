# video: people in a real video — detection (background subtraction, HOG, MOT box files), tracking (optimal
# assignment), background-subtraction masks as a segmentation source and reference, and the whole online loop
# (WatchVideo, behind `posewatch watch`). OpenCV video/objdetect/videoio/highgui; no LibTorch (the estimator and
# ATOM come in through their interfaces).
posewatch_add_module(video
  SOURCES
    box.cc
    assignment.cc
    person_detector.cc
    tracker.cc
    foreground_masks.cc
    video_output.cc
    frame_source.cc
    annotation.cc
    thread_priority.cc
    watch.cc
    watch_report.cc
  DEPS posewatch::base posewatch::io posewatch::geometry posewatch::render posewatch::estimator posewatch::monitors
       posewatch::eval posewatch::report
       opencv_core opencv_imgproc opencv_imgcodecs opencv_video opencv_videoio opencv_objdetect opencv_highgui
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
