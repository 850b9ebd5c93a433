// Links the installed static library and prints what the built-in body model says about itself.
#include <iostream>

#include "posewatch/base/version.h"
#include "posewatch/body/body_model.h"

int main() {
  const posewatch::body::BodyModel& model = posewatch::body::BodyModel::Builtin();
  std::cout << "posewatch " << POSEWATCH_VERSION << " body " << model.name() << " " << model.num_vertices()
            << " vertices\n";
  return model.num_vertices() > 0 ? 0 : 1;
}
