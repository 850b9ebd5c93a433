posewatch_add_test(base SOURCES base_test.cc DEPS posewatch::base)
