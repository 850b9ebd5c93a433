posewatch_add_module(base
  SOURCES status.cc logging.cc progress.cc file.cc quote.cc json_reader.cc json_fields.cc rng.cc threads.cc range_check.cc
  DEPS Threads::Threads nlohmann_json::nlohmann_json)
