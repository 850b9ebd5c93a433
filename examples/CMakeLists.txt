# Example programs, built with the project. online_loop needs the learned estimator (LibTorch build).
if(TARGET posewatch::learn AND TARGET posewatch::monitors)
  add_executable(online_loop online_loop.cc)
  target_link_libraries(online_loop PRIVATE posewatch::learn posewatch::monitors posewatch::data posewatch::estimator
                        CLI11::CLI11)
  target_compile_options(online_loop PRIVATE -Wall -Wextra -Wno-unused-parameter)
endif()
