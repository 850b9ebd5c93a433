# io: .npy / .npz reading and writing (libzip for the zip container) and CSV tables.
posewatch_add_module(io
  SOURCES npy.cc npy_header.cc npy_reader.cc npz.cc csv.cc text_codec.cc
  DEPS posewatch::base
  PRIVATE_DEPS PkgConfig::LIBZIP)
