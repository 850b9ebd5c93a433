posewatch_add_module(report
  SOURCES svg.cc html.cc evaluation_report.cc
  DEPS posewatch::base posewatch::eval)
