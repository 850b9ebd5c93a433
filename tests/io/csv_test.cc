// Tests of CsvTable, its writer and its RFC 4180 reader.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>

#include "testing/temp_dir.h"
#include "posewatch/base/file.h"
#include "posewatch/io/csv.h"

namespace posewatch::io {
namespace {

using base::StatusCode;
namespace fs = std::filesystem;

// One folder per test program, removed when its tests end (tests/testing/temp_dir.h).
std::string TempDir() {
  static const std::string dir = posewatch::testing::FreshTempDir("io_csv");
  std::filesystem::create_directories(dir);  // a test may have removed it
  return dir;
}

TEST(FormatCsvDouble, FormatsLikePrintfG9InTheCLocale) {
  EXPECT_EQ(FormatCsvDouble(0.25), "0.25");
  EXPECT_EQ(FormatCsvDouble(-3.0), "-3");
  EXPECT_EQ(FormatCsvDouble(1e-7), "1e-07");
  EXPECT_EQ(FormatCsvDouble(123456789012.0), "1.23456789e+11");
  EXPECT_EQ(FormatCsvDouble(static_cast<double>(0.1f)), "0.100000001");
  EXPECT_EQ(FormatCsvDouble(0.1, 17), "0.10000000000000001");
  EXPECT_EQ(FormatCsvDouble(std::numeric_limits<double>::infinity()), "inf");
  EXPECT_EQ(FormatCsvDouble(-std::numeric_limits<double>::infinity()), "-inf");
  EXPECT_EQ(FormatCsvDouble(std::nan("")), "");
  EXPECT_THROW(FormatCsvDouble(1.0, 0), std::invalid_argument);
  EXPECT_THROW(FormatCsvDouble(1.0, 18), std::invalid_argument);
}

TEST(FormatCsvDouble, NineDigitsRoundTripEveryFloat32AndSeventeenEveryDouble) {
  std::mt19937_64 rng(20200920);
  std::uniform_int_distribution<uint32_t> bits32;
  std::uniform_int_distribution<uint64_t> bits64;
  for (int k = 0; k < 20000; ++k) {
    const uint32_t b32 = bits32(rng);
    float f;
    std::memcpy(&f, &b32, 4);
    if (std::isfinite(f)) {
      double back = 0;
      ASSERT_TRUE(ParseCsvDouble(FormatCsvDouble(f), &back));
      EXPECT_EQ(static_cast<float>(back), f) << FormatCsvDouble(f);
    }
    const uint64_t b64 = bits64(rng);
    double d;
    std::memcpy(&d, &b64, 8);
    if (std::isfinite(d)) {
      double back = 0;
      ASSERT_TRUE(ParseCsvDouble(FormatCsvDouble(d, 17), &back));
      EXPECT_EQ(back, d) << FormatCsvDouble(d, 17);
    }
  }
}

TEST(ParseCsvDouble, AcceptsNumbersAndRejectsEverythingElse) {
  double v = 0;
  EXPECT_TRUE(ParseCsvDouble(" 2.5 ", &v));
  EXPECT_EQ(v, 2.5);
  EXPECT_TRUE(ParseCsvDouble("+3", &v));
  EXPECT_EQ(v, 3.0);
  EXPECT_TRUE(ParseCsvDouble("-1e-3", &v));
  EXPECT_EQ(v, -1e-3);
  EXPECT_TRUE(ParseCsvDouble("inf", &v));
  EXPECT_TRUE(std::isinf(v));
  EXPECT_TRUE(ParseCsvDouble("", &v));
  EXPECT_TRUE(std::isnan(v));
  EXPECT_TRUE(ParseCsvDouble("nan", &v));
  EXPECT_TRUE(std::isnan(v));
  for (const char* bad : {"1.5mm", "n/a", "--1", "+-1", "1,5", "0x10", "1e999", "."}) {
    EXPECT_FALSE(ParseCsvDouble(bad, &v)) << bad;
  }
}

TEST(SerializeCsv, QuotesOnlyCellsThatNeedIt) {
  CsvTable t({"id", "note", "score"});
  ASSERT_TRUE(t.AddRow({"a", "plain", "1"}).ok());
  ASSERT_TRUE(t.AddRow({"b", "has, comma", "2"}).ok());
  ASSERT_TRUE(t.AddRow({"c", "say \"hi\"", ""}).ok());
  ASSERT_TRUE(t.AddRow({"d", "two\nlines", "3"}).ok());
  ASSERT_TRUE(t.AddRow({"e", "cr\r\nlf", "4"}).ok());
  EXPECT_EQ(SerializeCsv(t),
            "id,note,score\n"
            "a,plain,1\n"
            "b,\"has, comma\",2\n"
            "c,\"say \"\"hi\"\"\",\n"
            "d,\"two\nlines\",3\n"
            "e,\"cr\r\nlf\",4\n");
  auto back = ParseCsv(SerializeCsv(t), "t.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->columns(), t.columns());
  EXPECT_EQ(back->rows(), t.rows());
}

TEST(SerializeCsv, FirstCellStartingWithAByteOrderMarkRoundTrips) {
  // Found by the csv fuzz harness's write -> read property: the reader skips a BOM at the start of
  // the text, so an unquoted first cell that begins with one lost it. Such a cell is now quoted.
  const std::string bom = "\xEF\xBB\xBF";
  CsvTable t({bom + "index", "x"});
  ASSERT_TRUE(t.AddRow({bom, bom + "y"}).ok());
  const std::string text = SerializeCsv(t);
  EXPECT_EQ(text.rfind("\"" + bom + "index\",", 0), 0u) << text;
  auto back = ParseCsv(text, "bom.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->columns(), t.columns());
  EXPECT_EQ(back->rows(), t.rows());
  // A file that really starts with a BOM before an unquoted header still reads without it.
  auto with_bom = ParseCsv(bom + "index,x\n1,2\n", "excel.csv");
  ASSERT_TRUE(with_bom.ok());
  EXPECT_EQ(with_bom->columns(), (std::vector<std::string>{"index", "x"}));
}

TEST(CsvTable, NumericColumnsRoundTripWithNanAsEmptyCells) {
  CsvTable t({"frame", "error_mm"});
  const std::vector<double> errors = {12.5, std::nan(""), -0.001, 1e-30};
  for (size_t i = 0; i < errors.size(); ++i) ASSERT_TRUE(t.AddRowDoubles({static_cast<double>(i), errors[i]}).ok());
  const std::string path = TempDir() + "/errors.csv";
  ASSERT_TRUE(WriteCsv(path, t).ok());
  EXPECT_EQ(base::ReadFileToString(path).value(), "frame,error_mm\n0,12.5\n1,\n2,-0.001\n3,1e-30\n");
  auto back = ReadCsv(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->source(), path);
  auto col = back->GetColumnDouble("error_mm");
  ASSERT_TRUE(col.ok()) << col.status().ToString();
  ASSERT_EQ(col->size(), 4u);
  EXPECT_EQ((*col)[0], 12.5);
  EXPECT_TRUE(std::isnan((*col)[1]));
  EXPECT_EQ((*col)[2], -0.001);
  EXPECT_EQ((*col)[3], 1e-30);
}

TEST(CsvTable, OneColumnTableKeepsEmptyCellsAsEmptyLines) {
  CsvTable t({"score"});
  ASSERT_TRUE(t.AddRowDoubles({1.0}).ok());
  ASSERT_TRUE(t.AddRowDoubles({std::nan("")}).ok());
  ASSERT_TRUE(t.AddRowDoubles({std::nan("")}).ok());
  EXPECT_EQ(SerializeCsv(t), "score\n1\n\n\n");
  auto back = ParseCsv(SerializeCsv(t), "one.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->num_rows(), 3);
  auto col = back->GetColumnDouble("score").value();
  EXPECT_EQ(col[0], 1.0);
  EXPECT_TRUE(std::isnan(col[1]) && std::isnan(col[2]));
}

TEST(ParseCsv, AcceptsCrlfBomAndAMissingFinalNewline) {
  auto t = ParseCsv("\xEF\xBB\xBF" "a,b\r\n1,\"x\r\ny\"\r\n3,4", "w.csv");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(t->columns(), (std::vector<std::string>{"a", "b"}));
  ASSERT_EQ(t->num_rows(), 2);
  EXPECT_EQ(t->row(0), (std::vector<std::string>{"1", "x\r\ny"}));
  EXPECT_EQ(t->row(1), (std::vector<std::string>{"3", "4"}));
}

TEST(ParseCsv, TrailingCommaMeansAnEmptyLastCell) {
  auto t = ParseCsv("a,b\n1,", "t.csv");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(t->row(0), (std::vector<std::string>{"1", ""}));
}

TEST(ParseCsv, MalformedTextIsDataLossNamingFileAndLine) {
  struct Case {
    const char* text;
    const char* message;
  };
  const Case cases[] = {
      {"", "t.csv: empty file, expected a CSV header line"},
      {"a,b\n1,\"open\n2,3\n", "t.csv: line 2: unterminated quoted cell"},
      {"a,b\n1,x\"y\n", "t.csv: line 2: double quote inside an unquoted cell"},
      {"a,b\n1,\"x\"y\n", "t.csv: line 2: unexpected text after a closing quote"},
      {"a,b\n1,2\n\"multi\nline\",2,3\n", "t.csv: line 3: expected 2 cells (the header's width), found 3"},
      {"a,b\n1,2\n\n", "t.csv: line 3: expected 2 cells (the header's width), found 1"},
  };
  for (const Case& c : cases) {
    auto t = ParseCsv(c.text, "t.csv");
    EXPECT_EQ(t.status().code(), StatusCode::kDataLoss) << c.text;
    EXPECT_EQ(t.status().message().rfind(c.message, 0), 0u) << t.status().message();
  }
}

TEST(CsvTable, NonNumericCellIsInvalidArgumentNamingFileRowColumnAndText) {
  auto t = ParseCsv("frame,score\n0,0.5\n1,n/a\n", "scores.csv");
  ASSERT_TRUE(t.ok());
  auto col = t->GetColumnDouble("score");
  EXPECT_EQ(col.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(col.status().message(), "scores.csv: row 2, column 'score': expected a number, found 'n/a'");
}

TEST(CsvTable, MissingColumnIsNotFoundListingTheColumnsPresent) {
  auto t = ParseCsv("frame,score\n0,0.5\n", "scores.csv");
  ASSERT_TRUE(t.ok());
  auto col = t->GetColumnDouble("error_mm");
  EXPECT_EQ(col.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(col.status().message(), "scores.csv: no column 'error_mm'; columns present: frame, score");
  EXPECT_EQ(t->GetColumn("x").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(t->GetColumn("frame").value(), std::vector<std::string>{"0"});
  EXPECT_EQ(t->ColumnIndex("score").value(), 1);
}

TEST(CsvTable, AddRowOfTheWrongWidthIsInvalidArgument) {
  CsvTable t({"a", "b"}, "out.csv");
  const base::Status s = t.AddRow({"1"});
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "out.csv: row has 1 cells, the header has 2 columns");
  EXPECT_EQ(t.AddRowDoubles({1, 2, 3}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(t.num_rows(), 0);
}

TEST(WriteCsv, ErrorsHaveSpecificCodes) {
  CsvTable t({"a"});
  EXPECT_EQ(WriteCsv(TempDir() + "/missing/dir/t.csv", t).code(), StatusCode::kNotFound);
  EXPECT_EQ(WriteCsv(TempDir() + "/none.csv", CsvTable()).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadCsv(TempDir() + "/no_such.csv").status().code(), StatusCode::kNotFound);
}

TEST(WriteCsv, ReplacesTheTargetAtomically) {
  const std::string path = TempDir() + "/atomic.csv";
  CsvTable first({"v"});
  ASSERT_TRUE(first.AddRowDoubles({1}).ok());
  ASSERT_TRUE(WriteCsv(path, first).ok());
  CsvTable second({"v"});
  ASSERT_TRUE(second.AddRowDoubles({2}).ok());
  ASSERT_TRUE(WriteCsv(path, second).ok());
  EXPECT_EQ(ReadCsv(path).value().GetColumnDouble("v").value(), std::vector<double>{2});
  for (const auto& entry : fs::directory_iterator(TempDir())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
  }
}

}  // namespace
}  // namespace posewatch::io
