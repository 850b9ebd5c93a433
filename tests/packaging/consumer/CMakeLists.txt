# A project outside posewatch that uses the installed libposewatch-dev: find_package, link, run.
cmake_minimum_required(VERSION 3.25)
project(posewatch_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(posewatch REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE posewatch::body)
