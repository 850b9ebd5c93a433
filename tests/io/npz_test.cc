// Tests of .npz reading (numpy.savez / savez_compressed fixtures) and writing (NpzWriter).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "io/fixture_values.h"
#include "io/raw_files.h"
#include "io/reference_arrays.h"
#include "testing/temp_dir.h"
#include "posewatch/base/file.h"
#include "posewatch/io/npy.h"

namespace posewatch::io {
namespace {

using base::StatusCode;
using testing::DataPath;
using testing::FixtureFloat;
using testing::FixtureSigned;
namespace fs = std::filesystem;

// One folder per test program, removed when its tests end (tests/testing/temp_dir.h).
std::string TempDir() {
  static const std::string dir = posewatch::testing::FreshTempDir("io_npz");
  std::filesystem::create_directories(dir);  // a test may have removed it
  return dir;
}

const std::vector<std::string> kSavezKeys = {"positions", "counts", "names", "scalar", "empty", "flags"};

void ExpectSavezMembers(const NpzReader& npz) {
  auto positions = npz.GetFloat32("positions", {-1, 3, 4});
  ASSERT_TRUE(positions.ok()) << positions.status().ToString();
  EXPECT_EQ(positions->shape, (std::vector<int64_t>{2, 3, 4}));
  EXPECT_EQ(positions->dim(0), 2);
  for (int64_t i = 0; i < 24; ++i) {
    EXPECT_EQ(positions->data[static_cast<size_t>(i)], static_cast<float>(FixtureFloat(DType::kFloat32, i)));
  }
  auto counts = npz.GetInt64("counts", {2, 3, 4});
  ASSERT_TRUE(counts.ok()) << counts.status().ToString();
  for (int64_t i = 0; i < 24; ++i) EXPECT_EQ(counts->data[static_cast<size_t>(i)], FixtureSigned(DType::kInt64, i));
  auto names = npz.GetStrings("names", {2, 3});
  ASSERT_TRUE(names.ok()) << names.status().ToString();
  EXPECT_EQ(*names, testing::kUnicodeWords);
  auto scalar = npz.GetFloat64("scalar", {});
  ASSERT_TRUE(scalar.ok()) << scalar.status().ToString();
  EXPECT_EQ(scalar->data, std::vector<double>{3.5});
  auto empty = npz.GetFloat32("empty", {-1, 3});
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_EQ(empty->shape, (std::vector<int64_t>{0, 3}));
  auto flags = npz.GetInt64("flags", {2, 3, 4});
  ASSERT_TRUE(flags.ok()) << flags.status().ToString();
  for (int64_t i = 0; i < 24; ++i) EXPECT_EQ(flags->data[static_cast<size_t>(i)], i % 3 == 0 ? 1 : 0);
}

TEST(NpzReader, ReadsEveryMemberOfAStoredSavez) {
  auto npz = NpzReader::Open(DataPath("savez_stored.npz"));
  ASSERT_TRUE(npz.ok()) << npz.status().ToString();
  EXPECT_EQ(npz->keys(), kSavezKeys);
  EXPECT_TRUE(npz->Has("positions"));
  EXPECT_FALSE(npz->Has("positions.npy"));
  ExpectSavezMembers(*npz);
}

TEST(NpzReader, ReadsEveryMemberOfACompressedSavez) {
  auto npz = NpzReader::Open(DataPath("savez_compressed.npz"));
  ASSERT_TRUE(npz.ok()) << npz.status().ToString();
  std::vector<std::string> keys = {"noise"};
  keys.insert(keys.end(), kSavezKeys.begin(), kSavezKeys.end());
  EXPECT_EQ(npz->keys(), keys);
  ExpectSavezMembers(*npz);
  // Seeded standard-normal noise; numpy printed each value with repr, which round-trips exactly.
  auto noise = npz->GetFloat64("noise", {64});
  ASSERT_TRUE(noise.ok()) << noise.status().ToString();
  std::ifstream expected(DataPath("noise_expected.txt"));
  std::string line;
  size_t i = 0;
  while (std::getline(expected, line)) {
    ASSERT_LT(i, noise->data.size());
    EXPECT_EQ(noise->data[i], std::strtod(line.c_str(), nullptr)) << "noise[" << i << "]";
    ++i;
  }
  EXPECT_EQ(i, 64u);
}

TEST(NpzReader, TypedAccessorNamesFileKeyExpectedAndFoundOnShapeMismatch) {
  const std::string path = DataPath("savez_stored.npz");
  auto npz = NpzReader::Open(path);
  ASSERT_TRUE(npz.ok());
  auto s = npz->GetFloat32("counts", {-1, 24, 4});
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.status().message(),
            path + ": key 'counts': expected float array of shape [N,24,4], found int64 [2,3,4]");
  EXPECT_EQ(npz->GetInt64("counts", {2, 3}).status().code(), StatusCode::kInvalidArgument);  // rank
  EXPECT_EQ(npz->GetStrings("names", {6}).status().code(), StatusCode::kInvalidArgument);
}

TEST(NpzReader, TypedAccessorRejectsTheWrongDtypeKind) {
  auto npz = NpzReader::Open(DataPath("savez_stored.npz"));
  ASSERT_TRUE(npz.ok());
  auto f = npz->GetFloat32("names", {2, 3});
  EXPECT_EQ(f.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(f.status().message().find("expected float array of shape [2,3], found unicode [2,3]"), std::string::npos)
      << f.status().message();
  EXPECT_EQ(npz->GetInt64("names", {2, 3}).status().code(), StatusCode::kInvalidArgument);
  auto s = npz->GetStrings("positions", {2, 3, 4});
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("expected string array"), std::string::npos);
  // float32 positions hold fractions: not an integer array.
  auto i = npz->GetInt64("positions", {2, 3, 4});
  EXPECT_EQ(i.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(i.status().message().find("key 'positions'"), std::string::npos) << i.status().message();
}

TEST(NpzReader, MissingKeyIsNotFoundAndListsTheKeysPresent) {
  auto npz = NpzReader::Open(DataPath("savez_stored.npz"));
  ASSERT_TRUE(npz.ok());
  auto a = npz->Read("S");
  EXPECT_EQ(a.status().code(), StatusCode::kNotFound);
  EXPECT_NE(a.status().message().find("key 'S' not found; keys present: positions, counts, names, scalar, empty, flags"),
            std::string::npos)
      << a.status().message();
  EXPECT_EQ(npz->GetFloat32("S", {-1}).status().code(), StatusCode::kNotFound);
}

TEST(NpzReader, MalformedArchivesGiveSpecificCodes) {
  EXPECT_EQ(NpzReader::Open(DataPath("no_such.npz")).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(NpzReader::Open(TempDir()).status().code(), StatusCode::kInvalidArgument);
  for (const char* name : {"bad_empty.npz", "bad_not_zip.npz", "bad_truncated.npz"}) {
    auto npz = NpzReader::Open(DataPath(name));
    EXPECT_EQ(npz.status().code(), StatusCode::kDataLoss) << name << ": " << npz.status().ToString();
    EXPECT_EQ(npz.status().message().rfind(DataPath(name), 0), 0u) << npz.status().message();
  }
}

TEST(NpzReader, ReadsOneMemberWithoutTouchingBrokenSiblings) {
  // good.npy is intact; its siblings are a text file, a payload with a flipped byte and a lying header.
  auto npz = NpzReader::Open(DataPath("bad_members.npz"));
  ASSERT_TRUE(npz.ok()) << npz.status().ToString();
  EXPECT_EQ(npz->keys(), (std::vector<std::string>{"good", "notes.txt", "corrupt", "lies"}));
  auto good = npz->GetFloat32("good", {2, 3, 4});
  ASSERT_TRUE(good.ok()) << good.status().ToString();
  EXPECT_EQ(good->data[23], static_cast<float>(FixtureFloat(DType::kFloat32, 23)));
  struct Case {
    const char* key;
    const char* message_part;
  };
  for (const Case& c : {Case{"notes.txt", "bad magic"}, Case{"corrupt", "checksum"}, Case{"lies", "(truncated)"}}) {
    auto a = npz->Read(c.key);
    EXPECT_EQ(a.status().code(), StatusCode::kDataLoss) << c.key << ": " << a.status().ToString();
    EXPECT_NE(a.status().message().find("key '" + std::string(c.key) + "'"), std::string::npos);
    EXPECT_NE(a.status().message().find(c.message_part), std::string::npos) << a.status().message();
  }
}

TEST(NpzReader, OverflowingShapeWithAZeroExtentIsOutOfRange) {
  // Regression: used to throw std::invalid_argument out of Read (C order) and overflow int64 in the
  // Fortran transpose. Its sibling stays readable.
  const std::string path = TempDir() + "/evil_shape.npz";
  const float one = 1.0f;
  for (bool fortran : {false, true}) {
    const std::string archive = testing::RawStoredZip(
        {{"S.npy", testing::RawNpy(testing::OverflowingEmptyShapeHeader("<f4", fortran))},
         {"ok.npy", SerializeNpy(NpyArray::FromFloat32({1}, &one))}});
    ASSERT_TRUE(base::WriteFileAtomically(path, archive).ok());
    auto npz = NpzReader::Open(path);
    ASSERT_TRUE(npz.ok()) << npz.status().ToString();
    const base::Status status = npz->Read("S").status();
    EXPECT_EQ(status.code(), StatusCode::kOutOfRange) << status.ToString();
    EXPECT_NE(status.message().find("key 'S'"), std::string::npos) << status.ToString();
    EXPECT_EQ(npz->GetFloat32("S", {-1, -1, -1}).status().code(), StatusCode::kOutOfRange);
    EXPECT_TRUE(npz->Read("ok").ok());
  }
  fs::remove_all(TempDir());
}

TEST(NpzReader, LimitsApplyToMembers) {
  NpyLimits limits;
  limits.max_bytes = 100;  // positions holds 96 bytes, counts 192
  auto npz = NpzReader::Open(DataPath("savez_compressed.npz"), limits);
  ASSERT_TRUE(npz.ok());
  EXPECT_TRUE(npz->Read("positions").ok());
  EXPECT_EQ(npz->Read("counts").status().code(), StatusCode::kOutOfRange);
}

TEST(NpzReader, ConcurrentReadsFromOneReaderAllSucceed) {
  auto npz = NpzReader::Open(DataPath("savez_compressed.npz"));
  ASSERT_TRUE(npz.ok());
  std::vector<int> ok(8, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      for (int k = 0; k < 10; ++k) {
        auto a = npz->GetFloat64("noise", {64});
        auto b = npz->GetStrings("names", {2, 3});
        if (a.ok() && b.ok() && (*b)[3] == testing::kUnicodeWords[3]) ++ok[static_cast<size_t>(t)];
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 8; ++t) EXPECT_EQ(ok[static_cast<size_t>(t)], 10) << "thread " << t;
}

NpzWriter ReferenceWriter() {
  NpzWriter writer;
  for (auto& [key, array] : testing::ReferenceArrays()) writer.Add(key, std::move(array));
  return writer;
}

TEST(NpzWriter, BytesMatchTheNumpyVerifiedReference) {
  // make_fixtures.py --cpp-tool checked these archives with numpy (values, member bytes, zip metadata, CRCs).
  const NpzWriter writer = ReferenceWriter();
  for (const auto& [name, compressed] : {std::pair<const char*, bool>{"cpp_reference_stored.npz", false},
                                        {"cpp_reference_compressed.npz", true}}) {
    auto expected = base::ReadFileToString(DataPath(name));
    ASSERT_TRUE(expected.ok()) << expected.status().ToString();
    auto bytes = writer.Serialize(compressed);
    ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
    EXPECT_TRUE(*bytes == *expected) << name << ": the writer's bytes changed; if intended, rerun "
                                     << "make_fixtures.py --cpp-tool so that numpy re-verifies them";
  }
}

TEST(NpzWriter, OutputIsDeterministic) {
  const std::string dir = TempDir();
  for (bool compressed : {false, true}) {
    ASSERT_TRUE(ReferenceWriter().Write(dir + "/a.npz", compressed).ok());
    ASSERT_TRUE(ReferenceWriter().Write(dir + "/b.npz", compressed).ok());
    EXPECT_EQ(base::ReadFileToString(dir + "/a.npz").value(), base::ReadFileToString(dir + "/b.npz").value());
  }
}

TEST(NpzWriter, RoundTripsEveryFixtureDtypeStoredAndCompressed) {
  // Arrays read from big-endian / Fortran fixtures go back out C-ordered little-endian and read back equal.
  std::vector<std::pair<std::string, NpyArray>> originals;
  for (const char* name : {"num_uint64_be.npy", "num_float16_f.npy", "num_int8_le.npy", "num_float64_be_f.npy",
                           "bytes_2x3.npy", "unicode_be.npy", "zero_d.npy", "empty_0x3.npy", "num_bool_f.npy"}) {
    auto a = ReadNpy(DataPath(name));
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    originals.emplace_back(std::string(name).substr(0, std::string(name).size() - 4), std::move(a).value());
  }
  NpzWriter writer;
  for (const auto& [key, a] : originals) writer.Add(key, a);
  const std::string path = TempDir() + "/round_trip.npz";
  for (bool compressed : {false, true}) {
    ASSERT_TRUE(writer.Write(path, compressed).ok());
    auto npz = NpzReader::Open(path);
    ASSERT_TRUE(npz.ok()) << npz.status().ToString();
    ASSERT_EQ(npz->keys().size(), originals.size());
    for (const auto& [key, a] : originals) {
      auto b = npz->Read(key);
      ASSERT_TRUE(b.ok()) << b.status().ToString();
      EXPECT_EQ(b->dtype(), a.dtype()) << key;
      EXPECT_EQ(b->shape(), a.shape()) << key;
      EXPECT_EQ(b->item_size(), a.item_size()) << key;
      EXPECT_EQ(std::vector<uint8_t>(b->data(), b->data() + b->num_bytes()),
                std::vector<uint8_t>(a.data(), a.data() + a.num_bytes()))
          << key;
      EXPECT_FALSE(b->was_fortran_order()) << key;
    }
  }
}

TEST(NpzWriter, CompressedArchiveIsSmallerForCompressibleData) {
  NpzWriter writer;
  writer.Add("zeros", NpyArray(DType::kFloat64, {1000}));
  auto stored = writer.Serialize(false);
  auto compressed = writer.Serialize(true);
  ASSERT_TRUE(stored.ok() && compressed.ok());
  EXPECT_GT(stored->size(), 8000u);
  EXPECT_LT(compressed->size(), 1000u);
}

TEST(NpzWriter, AddReplacesAnExistingKeyInPlace) {
  NpzWriter writer;
  const float one = 1.f;
  const float two = 2.f;
  writer.Add("a", NpyArray::FromFloat32({1}, &one));
  writer.Add("b", NpyArray::FromFloat32({1}, &one));
  writer.Add("a", NpyArray::FromFloat32({1}, &two));
  EXPECT_TRUE(writer.Has("a"));
  EXPECT_FALSE(writer.Has("c"));
  const std::string path = TempDir() + "/replace.npz";
  ASSERT_TRUE(writer.Write(path).ok());
  auto npz = NpzReader::Open(path);
  ASSERT_TRUE(npz.ok());
  EXPECT_EQ(npz->keys(), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(npz->GetFloat32("a", {1}).value().data, std::vector<float>{2.f});
}

TEST(NpzWriter, RejectsBadKeysAndLeavesTheOldFileUntouched) {
  const std::string path = TempDir() + "/keep.npz";
  ASSERT_TRUE(base::WriteFileAtomically(path, "previous").ok());
  for (const std::string& key : {std::string(""), std::string("a/b"), std::string("a\0b", 3)}) {
    NpzWriter writer;
    writer.Add(key, NpyArray(DType::kInt32, {2}));
    EXPECT_EQ(writer.Write(path).code(), StatusCode::kInvalidArgument) << key;
  }
  EXPECT_EQ(base::ReadFileToString(path).value(), "previous");
}

TEST(NpzWriter, MissingDirectoryIsNotFound) {
  EXPECT_EQ(ReferenceWriter().Write(TempDir() + "/missing/dir/x.npz").code(), StatusCode::kNotFound);
}

TEST(NpzWriter, EmptyWriterProducesAnEmptyArchive) {
  const std::string path = TempDir() + "/empty.npz";
  ASSERT_TRUE(NpzWriter().Write(path).ok());
  EXPECT_EQ(fs::file_size(path), 22u);  // the bare end-of-central-directory record, as numpy.savez() writes
  auto npz = NpzReader::Open(path);
  ASSERT_TRUE(npz.ok()) << npz.status().ToString();
  EXPECT_TRUE(npz->keys().empty());
}

// VerifyZipArchive: the check the learn module runs before LibTorch reads an archive, since LibTorch
// does not check the records' CRC-32s and its TorchScript parser crashed on a corrupt code record.
TEST(VerifyZipArchive, AcceptsAWholeArchiveAndRefusesAFlippedDataByteNamingTheMember) {
  fs::create_directories(TempDir());
  std::vector<float> values(4096);
  for (size_t i = 0; i < values.size(); ++i) values[i] = static_cast<float>(i);
  NpzWriter w;
  w.Add("first", NpyArray::FromFloat32({16}, values.data()));
  w.Add("big", NpyArray::FromFloat32({4096}, values.data()));
  const base::StatusOr<std::string> bytes = w.Serialize(/*compressed=*/false);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  const std::string path = TempDir() + "/verify.npz";
  ASSERT_TRUE(base::WriteFileAtomically(path, *bytes).ok());
  EXPECT_TRUE(VerifyZipArchive(path).ok()) << VerifyZipArchive(path).ToString();
  // A byte in the middle of member "big"'s float data: the zip structure is intact, only the checksum differs.
  const size_t at = bytes->find("big.npy") + 2000;
  ASSERT_LT(at, bytes->size() - 200);
  std::string flipped = *bytes;
  flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
  ASSERT_TRUE(base::WriteFileAtomically(path, flipped).ok());
  const base::Status s = VerifyZipArchive(path);
  EXPECT_EQ(s.code(), StatusCode::kDataLoss) << s.ToString();
  EXPECT_NE(s.message().find(path + ": member 'big.npy'"), std::string::npos) << s.ToString();
  EXPECT_NE(s.message().find("checksum"), std::string::npos) << s.ToString();
}

TEST(VerifyZipArchive, TruncatedArchiveIsDataLossAndAMissingFileNotFound) {
  fs::create_directories(TempDir());
  NpzWriter w;
  const float v[3] = {1, 2, 3};
  w.Add("a", NpyArray::FromFloat32({3}, v));
  const base::StatusOr<std::string> bytes = w.Serialize(/*compressed=*/false);
  ASSERT_TRUE(bytes.ok());
  const std::string path = TempDir() + "/verify_cut.npz";
  for (size_t cut : {size_t{0}, size_t{10}, bytes->size() / 2, bytes->size() - 1}) {
    ASSERT_TRUE(base::WriteFileAtomically(path, bytes->substr(0, cut)).ok());
    const base::Status s = VerifyZipArchive(path);
    EXPECT_EQ(s.code(), StatusCode::kDataLoss) << "cut at " << cut << ": " << s.ToString();
    EXPECT_NE(s.message().find(path), std::string::npos) << s.ToString();
  }
  EXPECT_EQ(VerifyZipArchive(TempDir() + "/no_such.npz").code(), StatusCode::kNotFound);
}


}  // namespace
}  // namespace posewatch::io
