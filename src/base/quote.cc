// src/base/quote.cc — bounded, escaped quoting of input in messages (base/quote.h).
#include "posewatch/base/quote.h"

#include <algorithm>
#include <cstdio>

namespace posewatch::base {
namespace {

// One byte as it appears in a message.
std::string Escape(unsigned char c) {
  switch (c) {
    case '\n': return "\\n";
    case '\r': return "\\r";
    case '\t': return "\\t";
    case '\\': return "\\\\";
    case '\'': return "\\'";
    default: break;
  }
  if (c < 0x20 || c == 0x7f) {
    char buf[8];
    std::snprintf(buf, sizeof(buf), "\\x%02x", c);
    return buf;
  }
  return std::string(1, static_cast<char>(c));
}

// The escaped head of `value` within `max_bytes`, and how many input bytes it shows.
std::string EscapedHead(std::string_view value, size_t max_bytes, size_t* shown) {
  std::string out;
  out.reserve(std::min(value.size(), max_bytes) + 4);
  size_t i = 0;
  for (; i < value.size(); ++i) {
    const std::string e = Escape(static_cast<unsigned char>(value[i]));
    if (out.size() + e.size() > max_bytes) break;
    out += e;
  }
  *shown = i;
  return out;
}

std::string LengthNote(size_t size, size_t shown) {
  return " (" + std::to_string(size) + " bytes, first " + std::to_string(shown) + " shown)";
}

}  // namespace

std::string EscapeForMessage(std::string_view value, size_t max_bytes) {
  size_t shown = 0;
  std::string out = EscapedHead(value, max_bytes, &shown);
  if (shown < value.size()) out += "..." + LengthNote(value.size(), shown);
  return out;
}

std::string QuoteForMessage(std::string_view value, size_t max_bytes) {
  size_t shown = 0;
  const std::string head = EscapedHead(value, max_bytes, &shown);
  if (shown < value.size()) return "'" + head + "...'" + LengthNote(value.size(), shown);
  return "'" + head + "'";
}

}  // namespace posewatch::base
