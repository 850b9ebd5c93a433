// Bounded quoting of input in messages (base/quote.h).
#include <gtest/gtest.h>

#include <string>

#include "posewatch/base/quote.h"

namespace posewatch::base {
namespace {

TEST(QuoteForMessage, ShortPrintableValueIsQuotedAsItIs) {
  EXPECT_EQ(QuoteForMessage("canny"), "'canny'");
  EXPECT_EQ(QuoteForMessage(""), "''");
}

TEST(QuoteForMessage, ControlBytesNulAndQuotesAreEscaped) {
  const std::string value("a\0b\n\x01'\\", 7);
  EXPECT_EQ(QuoteForMessage(value), "'a\\x00b\\n\\x01\\'\\\\'");
}

TEST(QuoteForMessage, LongValueIsCutAndItsLengthGiven) {
  const std::string value(1 << 20, 'x');
  const std::string q = QuoteForMessage(value, 10);
  EXPECT_EQ(q, "'xxxxxxxxxx...' (1048576 bytes, first 10 shown)");
}

TEST(QuoteForMessage, ACutNeverSplitsAnEscapeAndTheResultStaysNearTheBound) {
  const std::string value(100000, '\0');
  const std::string q = QuoteForMessage(value, 10);
  // Two whole "\x00" escapes (8 bytes) fit in 10; a third would not.
  EXPECT_EQ(q, "'\\x00\\x00...' (100000 bytes, first 2 shown)");
  EXPECT_LE(QuoteForMessage(std::string(5000000, '\x7f')).size(), kQuotedBytes + 60);
}

TEST(EscapeForMessage, EscapesWithoutQuotes) {
  EXPECT_EQ(EscapeForMessage("a\tb"), "a\\tb");
  EXPECT_EQ(EscapeForMessage(std::string(70, 'y'), 4), "yyyy... (70 bytes, first 4 shown)");
}

}  // namespace
}  // namespace posewatch::base
