// tests/io/raw_files.h — byte-level builders for hostile .npy / .npz inputs that the library's writers refuse to
// produce: a .npy prefix with any header text, and a stored zip archive with any member bytes.
//
//   std::string npy = testing::RawNpy("{'descr': '<f4', 'fortran_order': False, 'shape': (1099511627776, "
//                                     "1099511627776, 0), }");
//   std::string npz = testing::RawStoredZip({{"S.npy", npy}});
//
// Used by the io, body and CLI tests and by the fuzz seed-corpus generator. Header-only, no dependencies.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace posewatch::io::testing {

/// A .npy file: magic, version 1.0 (2.0 when the header does not fit 16 bits), the header text padded with
/// spaces to a 64-byte boundary and ended with '\n', then `payload`.
inline std::string RawNpy(const std::string& header_dict, const std::string& payload = "") {
  std::string dict = header_dict;
  const bool v2 = dict.size() + 12 + 64 > 65535;
  const size_t fixed = v2 ? 12 : 10;
  while ((fixed + dict.size() + 1) % 64 != 0) dict.push_back(' ');
  dict.push_back('\n');
  std::string out("\x93NUMPY", 6);
  out.push_back(static_cast<char>(v2 ? 2 : 1));
  out.push_back('\0');
  const uint32_t len = static_cast<uint32_t>(dict.size());
  for (size_t i = 0; i < (v2 ? 4u : 2u); ++i) out.push_back(static_cast<char>((len >> (8 * i)) & 0xFF));
  return out + dict + payload;
}

/// CRC-32 (IEEE 802.3, as zip uses it).
inline uint32_t Crc32(const std::string& bytes) {
  uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

namespace internal {
inline void Put16(std::string* s, uint32_t v) {
  s->push_back(static_cast<char>(v & 0xFF));
  s->push_back(static_cast<char>((v >> 8) & 0xFF));
}
inline void Put32(std::string* s, uint32_t v) {
  Put16(s, v & 0xFFFF);
  Put16(s, v >> 16);
}
}  // namespace internal

/// A zip archive whose members are stored (no compression) with correct CRCs and sizes, as numpy.savez
/// writes them: local headers, data, central directory, end record. Members in the given order.
inline std::string RawStoredZip(const std::vector<std::pair<std::string, std::string>>& members) {
  using internal::Put16;
  using internal::Put32;
  std::string out;
  std::string central;
  for (const auto& [name, data] : members) {
    const uint32_t offset = static_cast<uint32_t>(out.size());
    const uint32_t crc = Crc32(data);
    const uint32_t size = static_cast<uint32_t>(data.size());
    Put32(&out, 0x04034b50);  // local file header
    Put16(&out, 20);          // version needed
    Put16(&out, 0);           // flags
    Put16(&out, 0);           // method: stored
    Put16(&out, 0);           // time
    Put16(&out, 0x21);        // date 1980-01-01
    Put32(&out, crc);
    Put32(&out, size);
    Put32(&out, size);
    Put16(&out, static_cast<uint32_t>(name.size()));
    Put16(&out, 0);
    out += name;
    out += data;
    Put32(&central, 0x02014b50);  // central directory header
    Put16(&central, 20);
    Put16(&central, 20);
    Put16(&central, 0);
    Put16(&central, 0);
    Put16(&central, 0);
    Put16(&central, 0x21);
    Put32(&central, crc);
    Put32(&central, size);
    Put32(&central, size);
    Put16(&central, static_cast<uint32_t>(name.size()));
    Put16(&central, 0);  // extra
    Put16(&central, 0);  // comment
    Put16(&central, 0);  // disk
    Put16(&central, 0);  // internal attributes
    Put32(&central, 0);  // external attributes
    Put32(&central, offset);
    central += name;
  }
  const uint32_t cd_offset = static_cast<uint32_t>(out.size());
  out += central;
  Put32(&out, 0x06054b50);  // end of central directory
  Put16(&out, 0);
  Put16(&out, 0);
  Put16(&out, static_cast<uint32_t>(members.size()));
  Put16(&out, static_cast<uint32_t>(members.size()));
  Put32(&out, static_cast<uint32_t>(central.size()));
  Put32(&out, cd_offset);
  Put16(&out, 0);
  return out;
}

/// The header of the two known pre-fix crashes: a zero extent after two extents whose product
/// overflows int64. numpy cannot write it ("array is too big"); the readers must answer kOutOfRange.
inline std::string OverflowingEmptyShapeHeader(const std::string& descr = "<f4", bool fortran = false) {
  return "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
         ", 'shape': (1099511627776, 1099511627776, 0), }";
}

}  // namespace posewatch::io::testing
