# body: rotations, the SMPL-layout body model and its forward pass, the built-in posewatch-body model.
# Eigen (+ io for .npz, geometry for its point and face types) only.
posewatch_add_module(body
  SOURCES
    rotation.cc
    body_model.cc
    body_model_io.cc
    mesh_topology.cc
    surface_nets.cc
    builtin_model.cc
    poses.cc
  DEPS posewatch::base posewatch::io posewatch::geometry Eigen3::Eigen)
