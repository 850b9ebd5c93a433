// Tests of ReadImageSize on PNG and JPEG headers written byte by byte here (the decoder-backed check, a real
// PNG/JPEG from OpenCV, is in tests/data/dataset_test.cc: MaskOfAnotherSizeThanItsImageIsRefused).
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "posewatch/io/image_header.h"

namespace posewatch::io {
namespace {

using base::StatusCode;
namespace fs = std::filesystem;

class ImageHeaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("posewatch_io_image_header_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& bytes) {
    const std::string p = (dir_ / name).string();
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  }
  fs::path dir_;
};

std::string Be32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}
std::string Be16(uint32_t v) { return {static_cast<char>(v >> 8), static_cast<char>(v)}; }

std::string Png(uint32_t w, uint32_t h) {
  return std::string("\x89PNG\r\n\x1a\n", 8) + Be32(13) + "IHDR" + Be32(w) + Be32(h) + std::string("\x08\x02\0\0\0", 5);
}

// SOI, an APP0 segment of `app_bytes` payload, then SOF`n` with the size, then SOS.
std::string Jpeg(uint32_t w, uint32_t h, unsigned char sof = 0xC0, size_t app_bytes = 14) {
  std::string j("\xFF\xD8", 2);
  j += std::string("\xFF\xE0", 2) + Be16(static_cast<uint32_t>(app_bytes + 2)) + std::string(app_bytes, 'a');
  j += std::string("\xFF", 1) + static_cast<char>(sof) + Be16(17) + '\x08' + Be16(h) + Be16(w) + std::string(12, '\1');
  j += std::string("\xFF\xDA", 2) + Be16(8) + std::string(6, '\0');
  return j;
}

TEST_F(ImageHeaderTest, PngSizeComesFromIhdr) {
  auto s = ReadImageSize(Write("a.png", Png(640, 480)));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->width, 640);
  EXPECT_EQ(s->height, 480);
}

TEST_F(ImageHeaderTest, JpegSizeComesFromTheFirstFrameHeaderBaselineOrProgressive) {
  for (unsigned char sof : {0xC0, 0xC2}) {
    auto s = ReadImageSize(Write("a.jpg", Jpeg(1000, 1002, sof)));
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    EXPECT_EQ(s->width, 1000);
    EXPECT_EQ(s->height, 1002);
  }
}

TEST_F(ImageHeaderTest, JpegFrameHeaderBeyondTheFirstReadIsStillFound) {
  // An APP0 of 65 530 bytes puts the SOF marker at byte 65 536, just past the first 64 KiB read.
  auto s = ReadImageSize(Write("big_exif.jpg", Jpeg(33, 44, 0xC0, 65530) + std::string(100000, 'x')));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->width, 33);
  EXPECT_EQ(s->height, 44);
}

TEST_F(ImageHeaderTest, MissingFileIsNotFound) {
  EXPECT_EQ(ReadImageSize((dir_ / "none.png").string()).status().code(), StatusCode::kNotFound);
}

TEST_F(ImageHeaderTest, OtherFormatsAreUnimplementedSoThatCallersCanDecode) {
  auto s = ReadImageSize(Write("a.bmp", "BM" + std::string(60, '\0')));
  EXPECT_EQ(s.status().code(), StatusCode::kUnimplemented);
  EXPECT_NE(s.status().message().find("a.bmp"), std::string::npos);
}

TEST_F(ImageHeaderTest, TruncatedOrMalformedHeadersAreDataLossNamingTheFile) {
  const std::string png = Png(10, 10);
  for (const auto& [name, bytes] : std::vector<std::pair<std::string, std::string>>{
           {"short.png", png.substr(0, 20)},
           {"not_ihdr.png", png.substr(0, 12) + "IDAT" + png.substr(16)},
           {"zero.png", Png(0, 10)},
           {"absurd.png", Png(10, 1u << 30)},
           {"no_sof.jpg", std::string("\xFF\xD8\xFF\xE0", 4) + Be16(4) + "ab" + std::string("\xFF\xD9", 2)},
           {"bad_length.jpg", std::string("\xFF\xD8\xFF\xE0\x00\x01", 6)}}) {
    auto s = ReadImageSize(Write(name, bytes));
    EXPECT_EQ(s.status().code(), StatusCode::kDataLoss) << name << ": " << s.status().ToString();
    EXPECT_NE(s.status().message().find(name), std::string::npos) << s.status().message();
  }
}

}  // namespace
}  // namespace posewatch::io
