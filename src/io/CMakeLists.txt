# io: .npy / .npz reading and writing (libzip for the zip container), CSV tables and image-header sizes.
posewatch_add_module(io
  SOURCES npy.cc npy_header.cc npy_reader.cc npz.cc csv.cc text_codec.cc image_header.cc
  DEPS posewatch::base
  PRIVATE_DEPS PkgConfig::LIBZIP)
