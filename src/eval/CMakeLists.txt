posewatch_add_module(eval
  SOURCES loss_kind.cc correlation.cc failure_detection.cc selective.cc thresholds.cc evaluate.cc table.cc
          results.cc weighted_correlations.cc conformal.cc guarantee.cc
  DEPS posewatch::base nlohmann_json::nlohmann_json)
