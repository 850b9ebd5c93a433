// pipeline::WriteLossesCsv / ReadLossesCsv: the losses CSV of `posewatch losses`, written and read back by the
// study, and the reader's errors.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "posewatch/base/file.h"
#include "posewatch/pipeline/losses_table.h"
#include "testing/temp_dir.h"

namespace posewatch::pipeline {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::vector<data::TrueLosses> ThreeSamples() {
  std::vector<data::TrueLosses> v(3);
  v[0] = {0.75, 120.5, 60.25, 140.0};
  v[1] = {kNaN, 210.0, 95.5, 180.125};  // no mask ground truth
  v[2] = {0.5, kNaN, kNaN, kNaN};        // a mask only
  return v;
}

TEST(LossesTable, WrittenLossesReadBackWithMissingGroundTruthAsNaN) {
  posewatch::testing::ScopedTempDir dir("losses_table");
  const std::string path = dir.path() + "/losses.csv";
  const std::vector<data::TrueLosses> in = ThreeSamples();
  ASSERT_TRUE(WriteLossesCsv(path, in).ok());
  auto text = base::ReadFileToString(path);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->substr(0, text->find('\n')), "index,mask_iou,mpjpe_mm,rec_mm,shape_mm");
  auto back = ReadLossesCsv(path, 3);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->size(), 3u);
  for (size_t i = 0; i < in.size(); ++i) {
    for (double data::TrueLosses::*f : {&data::TrueLosses::mask_iou, &data::TrueLosses::mpjpe_mm,
                                        &data::TrueLosses::rec_mm, &data::TrueLosses::shape_mm}) {
      if (std::isnan(in[i].*f)) {
        EXPECT_TRUE(std::isnan((*back)[i].*f)) << i;
      } else {
        EXPECT_EQ((*back)[i].*f, in[i].*f) << i;  // exact: every value has fewer than 9 significant digits
      }
    }
  }
}

TEST(LossesTable, AFileWithAnotherRowCountThanTheDatasetIsRefusedNamingIt) {
  posewatch::testing::ScopedTempDir dir("losses_table");
  const std::string path = dir.path() + "/losses.csv";
  ASSERT_TRUE(WriteLossesCsv(path, ThreeSamples()).ok());
  auto r = ReadLossesCsv(path, 4);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.status().message(), path + ": has 3 rows, the dataset has 4 samples");
}

TEST(LossesTable, AMissingLossColumnIsRefusedNamingTheColumn) {
  posewatch::testing::ScopedTempDir dir("losses_table");
  const std::string path = dir.path() + "/losses.csv";
  std::ofstream(path) << "index,mask_iou,mpjpe_mm,shape_mm\n0,0.5,100,120\n";
  auto r = ReadLossesCsv(path, 1);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("rec_mm"), std::string::npos) << r.status().message();
}

}  // namespace
}  // namespace posewatch::pipeline
