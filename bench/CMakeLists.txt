# io: npy/npz throughput on a GraphCMR-sized vertex array.
if(TARGET posewatch_io)
  posewatch_add_benchmark(io SOURCES io_bench.cc DEPS posewatch::io)
endif()
