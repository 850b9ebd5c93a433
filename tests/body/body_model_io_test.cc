// Loading and saving SMPL-layout .npz models; every loader error is asserted by code and by what it names.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <functional>
#include <set>

#include "body/tiny_model.h"
#include "io/raw_files.h"
#include "posewatch/base/file.h"
#include "posewatch/body/body_model.h"
#include "posewatch/io/npy.h"

namespace posewatch::body {
namespace {

using testing::TempPath;
using testing::TinyModel;
using testing::TinyModelData;

io::NpyArray Float64(const std::vector<int64_t>& shape, const float* values) {
  int64_t n = 1;
  for (int64_t s : shape) n *= s;
  std::vector<double> d(values, values + n);
  return io::NpyArray::FromFloat64(shape, d.data());
}

io::NpyArray UInt32(const std::vector<int64_t>& shape, const std::vector<int64_t>& values) {
  io::NpyArray a(io::DType::kUInt32, shape);
  for (size_t i = 0; i < values.size(); ++i) {
    const uint32_t v = static_cast<uint32_t>(values[i]);
    std::memcpy(a.mutable_data() + 4 * i, &v, 4);
  }
  return a;
}

// Writes `d` the way users convert SMPL's pickle: float64 arrays, uint32 kintree with the 4294967295 root
// sentinel, uint32 faces. `edit` may add, replace or drop members before writing.
std::string WriteSmplStyleNpz(const std::string& path, const BodyModelData& d,
                              const std::function<void(std::map<std::string, io::NpyArray>&)>& edit = nullptr) {
  const int64_t V = d.v_template.rows();
  std::map<std::string, io::NpyArray> m;
  m["v_template"] = Float64({V, 3}, d.v_template.data());
  m["shapedirs"] = Float64({V, 3, d.shapedirs.cols()}, d.shapedirs.data());
  const std::vector<float> zeros(static_cast<size_t>(V * 3 * kNumPoseFeatures), 0.f);
  m["posedirs"] = Float64({V, 3, kNumPoseFeatures}, zeros.data());
  m["J_regressor"] = Float64({24, V}, d.j_regressor.data());
  m["weights"] = Float64({V, 24}, d.weights.data());
  std::vector<int64_t> kintree(48);
  for (int k = 0; k < 24; ++k) {
    kintree[static_cast<size_t>(k)] = k == 0 ? 4294967295LL : d.parents[static_cast<size_t>(k)];
    kintree[static_cast<size_t>(24 + k)] = k;
  }
  m["kintree_table"] = UInt32({2, 24}, kintree);
  std::vector<int64_t> f(d.faces.data(), d.faces.data() + d.faces.size());
  m["f"] = UInt32({d.faces.rows(), 3}, f);
  for (const auto& [name, r] : d.regressors) m["J_regressor_" + name] = Float64({r.rows(), r.cols()}, r.data());
  if (edit) edit(m);
  io::NpzWriter w;
  for (auto& [key, a] : m) w.Add(key, a);
  base::Status s = w.Write(path);
  if (!s.ok()) throw std::runtime_error(s.ToString());
  return path;
}

void ExpectSameData(const BodyModelData& a, const BodyModelData& b) {
  EXPECT_EQ(a.v_template, b.v_template);
  EXPECT_EQ(a.shapedirs, b.shapedirs);
  EXPECT_EQ(a.j_regressor, b.j_regressor);
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_EQ(a.parents, b.parents);
  EXPECT_EQ(a.faces, b.faces);
  ASSERT_EQ(a.regressors.size(), b.regressors.size());
  for (const auto& [name, r] : a.regressors) EXPECT_EQ(r, b.regressors.at(name)) << name;
}

TEST(BodyModelNpz, LoadsAnSmplStyleFileWithFloat64AndTheUint32RootSentinel) {
  const std::string path = WriteSmplStyleNpz(TempPath("smpl_style.npz"), TinyModelData());
  base::StatusOr<BodyModel> m = BodyModel::LoadNpz(path);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ExpectSameData(m->data(), TinyModelData());
  EXPECT_EQ(m->data().parents[0], -1);
  EXPECT_TRUE(m->posedirs_are_zero());
  EXPECT_TRUE(m->HasRegressor("pair"));
  EXPECT_EQ(m->name(), "posewatch_body_BodyModelNpz_LoadsAnSmplStyleFileWithFloat64AndTheUint32RootSentinel_smpl_style.npz");
}

TEST(BodyModelNpz, LoadsAFileWithoutPosedirsAndWithManyShapeComponents) {
  BodyModelData d = TinyModelData();
  d.shapedirs = geometry::MatrixXfR::Constant(150, 300, 0.001f);
  const std::string path = WriteSmplStyleNpz(TempPath("no_posedirs.npz"), d,
                                             [](auto& m) { m.erase("posedirs"); });
  base::StatusOr<BodyModel> m = BodyModel::LoadNpz(path);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->num_betas(), 300);
  EXPECT_TRUE(m->posedirs_are_zero());
}

TEST(BodyModelNpz, SaveThenLoadRoundTripsEveryArrayAndTheMetadata) {
  BodyModelData d = TinyModelData();
  d.face_parts.assign(48, static_cast<uint8_t>(BodyPart::kLeftLeg));
  d.shape_component_names = {"up", "noise"};
  d.name = "tiny-model";
  const BodyModel m = BodyModel::FromData(d).value();
  const std::string path = TempPath("roundtrip.npz");
  ASSERT_TRUE(m.SaveNpz(path).ok());
  base::StatusOr<BodyModel> back = BodyModel::LoadNpz(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameData(back->data(), d);
  EXPECT_EQ(back->data().face_parts, d.face_parts);
  EXPECT_EQ(back->data().shape_component_names, d.shape_component_names);
  EXPECT_EQ(back->name(), "tiny-model");
  // The written layout is SMPL's: shapedirs (V,3,B), posedirs (V,3,207), kintree_table (2,24) with -1.
  io::NpzReader npz = io::NpzReader::Open(path).value();
  EXPECT_EQ(npz.Read("shapedirs")->shape(), (std::vector<int64_t>{50, 3, 2}));
  EXPECT_EQ(npz.Read("posedirs")->shape(), (std::vector<int64_t>{50, 3, 207}));
  EXPECT_EQ(npz.GetInt64("kintree_table", {2, 24})->data[0], -1);
  EXPECT_TRUE(npz.Has("J_regressor_pair"));
}

TEST(BodyModelNpz, SaveWritesTheSameBytesTwice) {
  const BodyModel m = TinyModel();
  const std::string a = TempPath("a.npz"), b = TempPath("b.npz");
  ASSERT_TRUE(m.SaveNpz(a).ok());
  ASSERT_TRUE(m.SaveNpz(b).ok());
  EXPECT_EQ(base::ReadFileToString(a).value(), base::ReadFileToString(b).value());
}

TEST(BodyModelNpz, LoadReturnsNotFoundForAMissingFileAndDataLossForGarbage) {
  EXPECT_EQ(BodyModel::LoadNpz(TempPath("missing.npz")).status().code(), base::StatusCode::kNotFound);
  const std::string garbage = TempPath("garbage.npz");
  ASSERT_TRUE(base::WriteFileAtomically(garbage, std::string(300, 'x')).ok());
  EXPECT_EQ(BodyModel::LoadNpz(garbage).status().code(), base::StatusCode::kDataLoss);
  EXPECT_EQ(BodyModel::Load(TempPath("nothing.npz")).status().code(), base::StatusCode::kNotFound);
}

TEST(BodyModelNpz, OverflowingShapeWithAZeroExtentIsOutOfRangeNotAnException) {
  // Regression: a member whose shape is (2^40, 2^40, 0) threw std::invalid_argument out of LoadNpz
  // (C order) or overflowed int64 in the Fortran transpose. The message names the file and the key.
  const std::string good = WriteSmplStyleNpz(TempPath("good.npz"), TinyModelData());
  auto reader = io::NpzReader::Open(good);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  for (bool fortran : {false, true}) {
    std::vector<std::pair<std::string, std::string>> members;
    for (const std::string& key : reader->keys()) {
      const std::string bytes =
          key == "shapedirs"
              ? posewatch::io::testing::RawNpy(posewatch::io::testing::OverflowingEmptyShapeHeader("<f8", fortran))
              : io::SerializeNpy(reader->Read(key).value());
      members.emplace_back(key + ".npy", bytes);
    }
    const std::string evil = TempPath(fortran ? "evil_f.npz" : "evil_c.npz");
    ASSERT_TRUE(base::WriteFileAtomically(evil, posewatch::io::testing::RawStoredZip(members)).ok());
    base::StatusOr<BodyModel> m = BodyModel::LoadNpz(evil);
    ASSERT_FALSE(m.ok());
    EXPECT_EQ(m.status().code(), base::StatusCode::kOutOfRange) << m.status().ToString();
    EXPECT_NE(m.status().message().find("shapedirs"), std::string::npos) << m.status().ToString();
    EXPECT_NE(m.status().message().find(evil), std::string::npos) << m.status().ToString();
    std::remove(evil.c_str());
  }
  std::remove(good.c_str());
}

struct BadFile {
  const char* name;
  std::function<void(std::map<std::string, io::NpyArray>&)> edit;
  base::StatusCode code;
  const char* must_mention;
};

class BodyModelNpzErrors : public ::testing::TestWithParam<BadFile> {};

TEST_P(BodyModelNpzErrors, ReportsTheSpecificCodeAndNamesFileAndKey) {
  const std::string path = WriteSmplStyleNpz(TempPath(std::string(GetParam().name) + ".npz"), TinyModelData(),
                                             GetParam().edit);
  base::StatusOr<BodyModel> m = BodyModel::LoadNpz(path);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), GetParam().code) << m.status().ToString();
  EXPECT_NE(m.status().message().find(path), std::string::npos) << m.status().message();
  EXPECT_NE(m.status().message().find(GetParam().must_mention), std::string::npos) << m.status().message();
}

const float kSome[4000] = {};

INSTANTIATE_TEST_SUITE_P(
    EachViolation, BodyModelNpzErrors,
    ::testing::Values(
        BadFile{"MissingWeights", [](auto& m) { m.erase("weights"); }, base::StatusCode::kNotFound, "weights"},
        BadFile{"MissingFaces", [](auto& m) { m.erase("f"); }, base::StatusCode::kNotFound, "'f'"},
        BadFile{"ShapedirsFlat", [](auto& m) { m["shapedirs"] = Float64({150, 2}, kSome); },
                base::StatusCode::kInvalidArgument, "shapedirs"},
        BadFile{"ShapedirsWrongV", [](auto& m) { m["shapedirs"] = Float64({49, 3, 2}, kSome); },
                base::StatusCode::kInvalidArgument, "shapedirs"},
        BadFile{"PosedirsWrongWidth", [](auto& m) { m["posedirs"] = Float64({50, 3, 10}, kSome); },
                base::StatusCode::kInvalidArgument, "posedirs"},
        BadFile{"RegressorWrongWidth", [](auto& m) { m["J_regressor"] = Float64({24, 49}, kSome); },
                base::StatusCode::kInvalidArgument, "J_regressor"},
        BadFile{"ExtraRegressorWrongWidth", [](auto& m) { m["J_regressor_h36m"] = Float64({17, 51}, kSome); },
                base::StatusCode::kInvalidArgument, "J_regressor_h36m"},
        BadFile{"WeightsDoNotSumToOne", [](auto& m) { m["weights"] = Float64({50, 24}, kSome); },
                base::StatusCode::kInvalidArgument, "weights"},
        BadFile{"TemplateIsStrings", [](auto& m) { m["v_template"] = io::NpyArray::FromStrings({"a", "b"}); },
                base::StatusCode::kInvalidArgument, "v_template"},
        BadFile{"KintreeChildBeforeParent",
                [](auto& m) {
                  std::vector<int64_t> k(48);
                  for (int i = 0; i < 24; ++i) {
                    k[static_cast<size_t>(i)] = i == 0 ? -1 : (i == 5 ? 9 : 0);
                    k[static_cast<size_t>(24 + i)] = i;
                  }
                  m["kintree_table"] = io::NpyArray::FromInt64({2, 24}, k.data());
                },
                base::StatusCode::kInvalidArgument, "kintree_table"},
        BadFile{"KintreeOutOfRange",
                [](auto& m) {
                  std::vector<int64_t> k(48, 0);
                  k[0] = -1;
                  k[3] = 40;
                  for (int i = 0; i < 24; ++i) k[static_cast<size_t>(24 + i)] = i;
                  m["kintree_table"] = io::NpyArray::FromInt64({2, 24}, k.data());
                },
                base::StatusCode::kInvalidArgument, "kintree_table"},
        BadFile{"FaceIndexOutOfRange",
                [](auto& m) {
                  std::vector<int64_t> f(9, 1);
                  f[4] = 50;
                  m["f"] = UInt32({3, 3}, f);
                },
                base::StatusCode::kInvalidArgument, "'f'"},
        BadFile{"FacesAreFloat", [](auto& m) { m["f"] = Float64({3, 3}, kSome); },
                base::StatusCode::kInvalidArgument, "'f'"},
        BadFile{"FacePartsTooShort",
                [](auto& m) {
                  const uint8_t parts[3] = {0, 1, 2};
                  m["face_parts"] = io::NpyArray::FromUInt8({3}, parts);
                },
                base::StatusCode::kInvalidArgument, "face_parts"}),
    [](const ::testing::TestParamInfo<BadFile>& info) { return std::string(info.param.name); });

// A Fortran-ordered .npy (as SMPL's J_regressor_h36m.npy is shipped), written byte by byte.
std::string FortranNpy(int rows, int cols, const std::vector<float>& row_major) {
  std::string header = "{'descr': '<f4', 'fortran_order': True, 'shape': (" + std::to_string(rows) + ", " +
                       std::to_string(cols) + "), }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string bytes = "\x93NUMPY";
  bytes += static_cast<char>(1);
  bytes += static_cast<char>(0);
  const uint16_t len = static_cast<uint16_t>(header.size());
  bytes += static_cast<char>(len & 0xff);
  bytes += static_cast<char>(len >> 8);
  bytes += header;
  for (int c = 0; c < cols; ++c) {
    for (int r = 0; r < rows; ++r) {
      const float v = row_major[static_cast<size_t>(r * cols + c)];
      bytes.append(reinterpret_cast<const char*>(&v), 4);
    }
  }
  return bytes;
}

TEST(BodyModelNpy, LoadRegressorNpyHonoursFortranOrder) {
  BodyModel m = TinyModel();
  std::vector<float> r(2 * 50, 0.f);
  r[0 * 50 + 7] = 1.f;               // row 0 = vertex 7
  r[1 * 50 + 30] = 0.25f;            // row 1 = 0.25 v30 + 0.75 v31
  r[1 * 50 + 31] = 0.75f;
  const std::string path = TempPath("fortran.npy");
  ASSERT_TRUE(base::WriteFileAtomically(path, FortranNpy(2, 50, r)).ok());
  ASSERT_TRUE(m.LoadRegressorNpy("two", path).ok());
  const geometry::Points3f j = m.Regress("two", m.data().v_template).value();
  const auto& vt = m.data().v_template;
  EXPECT_EQ(j.row(0), vt.row(7));
  EXPECT_LT((j.row(1) - (0.25f * vt.row(30) + 0.75f * vt.row(31))).norm(), 1e-7f);
}

TEST(BodyModelNpy, LoadRegressorNpyRejectsAWrongWidthAndAMissingFile) {
  BodyModel m = TinyModel();
  const std::string path = TempPath("narrow.npy");
  const std::vector<float> r(17 * 49, 0.f);
  ASSERT_TRUE(io::WriteNpy(path, io::NpyArray::FromFloat32({17, 49}, r.data())).ok());
  const base::Status s = m.LoadRegressorNpy("h36m", path);
  EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
  EXPECT_EQ(m.LoadRegressorNpy("h36m", TempPath("none.npy")).code(), base::StatusCode::kNotFound);
  EXPECT_FALSE(m.HasRegressor("h36m"));
}

}  // namespace
}  // namespace posewatch::body
