posewatch_add_test(eval
  SOURCES loss_kind_test.cc correlation_test.cc failure_detection_test.cc selective_test.cc thresholds_test.cc
          evaluate_test.cc results_test.cc table_test.cc conformal_test.cc
  DEPS posewatch::eval)
