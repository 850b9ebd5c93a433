posewatch_add_test(learn
  SOURCES atom_model_test.cc atom_trainer_test.cc atom_training_test.cc segmenter_test.cc learn_cli_test.cc
          model_files_test.cc
          hmr_estimator_test.cc hmr_training_test.cc
  DEPS posewatch::learn posewatch::synth)
