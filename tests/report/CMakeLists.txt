posewatch_add_test(report SOURCES report_test.cc DEPS posewatch::report)
