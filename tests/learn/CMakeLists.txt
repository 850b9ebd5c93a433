posewatch_add_test(learn
  SOURCES atom_model_test.cc training_loop_test.cc atom_train_loop_test.cc atom_train_dataset_test.cc segmenter_test.cc learn_cli_test.cc
          model_files_test.cc distributed_test.cc
          hmr_estimator_test.cc hmr_training_test.cc probe_test.cc precision_test.cc fused_adamw_test.cc
  DEPS posewatch::learn posewatch::synth)
