// io/text_codec.h (private) — UTF-8 <-> UTF-32 for numpy's `<U<n>` arrays and v3.0 headers.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace posewatch::io::internal {

/// True when `text` is well-formed UTF-8 (no overlongs, no surrogates, at most U+10FFFF).
bool IsValidUtf8(std::string_view text);

/// Decodes UTF-8; each ill-formed sequence becomes U+FFFD (so any byte string has a defined encoding).
std::u32string DecodeUtf8Lossy(std::string_view text);

/// Appends the UTF-8 encoding of `code_point`. Returns false (appending nothing) for surrogates and values
/// above U+10FFFF.
bool AppendUtf8(char32_t code_point, std::string* out);

}  // namespace posewatch::io::internal
