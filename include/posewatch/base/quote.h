// posewatch/base/quote.h — a piece of outside input, made safe to put into an error message.
//
//   return base::DataLossError(path + ": field 3: expected a number, found " + base::QuoteForMessage(field));
//   // -> ... found 'abc\x00def' or, for a long value, 'aaaa...' (1048576 bytes, first 64 shown)
//
// Contract: the result is at most about `max_bytes` + 40 bytes whatever the input (the value's first bytes, each
// control byte, NUL, DEL and the quote itself written as an escape that counts towards `max_bytes`, then the
// length when it was cut), printable ASCII and UTF-8 bytes passed through; a cut never splits an escape. Every
// error that quotes input (a CSV cell, a JSON value, a flag value, a MOT field) goes through here, so that a
// message stays a line a user can read and never grows with the input.
//
// Thread-safety: pure functions.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace posewatch::base {

/// The default number of input bytes a message shows.
inline constexpr size_t kQuotedBytes = 64;

/// `value` in single quotes, escaped and cut as above ("'abc'", "'a\n'", "'aaaa...' (100000 bytes, first 64
/// shown)").
std::string QuoteForMessage(std::string_view value, size_t max_bytes = kQuotedBytes);

/// As QuoteForMessage without the quotes: for text that already is a rendering (a JSON dump).
std::string EscapeForMessage(std::string_view value, size_t max_bytes = kQuotedBytes);

}  // namespace posewatch::base
