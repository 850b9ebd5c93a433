posewatch_add_module(base
  SOURCES status.cc logging.cc progress.cc file.cc rng.cc threads.cc range_check.cc
  DEPS Threads::Threads)
