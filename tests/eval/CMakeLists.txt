posewatch_add_test(eval SOURCES eval_test.cc conformal_test.cc DEPS posewatch::eval)
