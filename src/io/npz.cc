#include <sys/stat.h>
#include <zip.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <memory>
#include <unordered_set>
#include <vector>

#include "io/npy_reader.h"
#include "posewatch/base/file.h"
#include "posewatch/io/npy.h"

namespace posewatch::io {
namespace {

using base::DataLossError;
using base::InternalError;
using base::InvalidArgumentError;
using base::NotFoundError;
using base::Status;
using base::StatusOr;
using base::UnimplementedError;

constexpr char kNpySuffix[] = ".npy";
// DOS date of 1980-01-01 (the zip epoch), time 00:00:00 — what numpy.savez writes; fixed for determinism.
constexpr zip_uint16_t kDosDate = (0 << 9) | (1 << 5) | 1;
constexpr zip_uint16_t kDosTime = 0;
// zlib's default level, the one numpy.savez_compressed uses (libzip would otherwise pick 9).
constexpr zip_uint32_t kDeflateLevel = 6;
// Deflate cannot expand data by more than ~1032:1; a directory claiming more is lying.
constexpr int64_t kMaxDeflateRatio = 1032;

struct ZipDiscard {
  void operator()(zip_t* z) const { zip_discard(z); }
};
struct ZipFileClose {
  void operator()(zip_file_t* f) const { zip_fclose(f); }
};
using ZipPtr = std::unique_ptr<zip_t, ZipDiscard>;
using ZipFilePtr = std::unique_ptr<zip_file_t, ZipFileClose>;

std::string ZipErrorText(int code) {
  zip_error_t error;
  zip_error_init_with_code(&error, code);
  std::string text = zip_error_strerror(&error);
  zip_error_fini(&error);
  return text;
}

bool EndsWith(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Checks that `path` is a readable regular non-empty file; returns its size.
StatusOr<int64_t> StatArchive(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) return NotFoundError(path + ": no such file");
    return DataLossError(path + ": cannot stat: " + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) return InvalidArgumentError(path + ": is a directory, expected an .npz file");
  if (st.st_size == 0) return DataLossError(path + ": empty file (0 bytes), expected an .npz (zip) archive");
  return static_cast<int64_t>(st.st_size);
}

StatusOr<ZipPtr> OpenArchive(const std::string& path) {
  int error = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_RDONLY, &error);
  if (z != nullptr) return ZipPtr(z);
  switch (error) {
    case ZIP_ER_NOENT: return NotFoundError(path + ": no such file");
    case ZIP_ER_NOZIP: return DataLossError(path + ": not a zip archive (no end-of-central-directory record); "
                                            "expected an .npz written by numpy.savez");
    case ZIP_ER_INCONS: return DataLossError(path + ": corrupt zip archive: " + ZipErrorText(error));
    case ZIP_ER_MEMORY: return InternalError(path + ": libzip: " + ZipErrorText(error));
    default: return DataLossError(path + ": cannot open zip archive: " + ZipErrorText(error));
  }
}

// One zip member as a ByteSource. libzip checks the CRC when the member is read to its end, so Finish()
// reads once more and expects end-of-data.
class ZipMemberSource : public internal::ByteSource {
 public:
  ZipMemberSource(ZipFilePtr file, int64_t size, const std::string& context)
      : file_(std::move(file)), size_(size), context_(context) {}
  int64_t size() const override { return size_; }
  Status Read(void* dst, int64_t n) override {
    auto* out = static_cast<uint8_t*>(dst);
    int64_t done = 0;
    while (done < n) {
      const zip_int64_t got = zip_fread(file_.get(), out + done, static_cast<zip_uint64_t>(n - done));
      if (got < 0) return Error();
      if (got == 0) {
        return DataLossError(context_ + ": member ends after " + std::to_string(offset_ + done) +
                             " bytes, the zip directory says " + std::to_string(size_));
      }
      done += got;
    }
    offset_ += done;
    return Status::Ok();
  }
  Status Finish() override {
    uint8_t extra = 0;
    const zip_int64_t got = zip_fread(file_.get(), &extra, 1);
    if (got < 0) return Error();
    if (got > 0) return DataLossError(context_ + ": member is longer than the zip directory says");
    return Status::Ok();
  }

 private:
  Status Error() const {
    const int code = zip_error_code_zip(zip_file_get_error(file_.get()));
    return DataLossError(context_ + ": corrupt zip member: " + zip_file_strerror(file_.get()) +
                         (code == ZIP_ER_CRC ? " (the data does not match its checksum)" : ""));
  }
  ZipFilePtr file_;
  int64_t size_;
  const std::string& context_;
  int64_t offset_ = 0;
};

// The keys for an error message; an archive of thousands of members lists its first 20 and the count.
std::string JoinKeys(const std::vector<std::string>& keys) {
  constexpr size_t kMaxListed = 20;
  std::string out;
  for (size_t i = 0; i < keys.size() && i < kMaxListed; ++i) out += (i ? ", " : "") + keys[i];
  if (keys.size() > kMaxListed) out += ", ... (" + std::to_string(keys.size()) + " in all)";
  return out.empty() ? "(none)" : out;
}

std::string KindLabel(const char* kind) { return std::string("expected ") + kind + " array of shape "; }

}  // namespace

StatusOr<NpzReader> NpzReader::Open(const std::string& path, const NpyLimits& limits) {
  POSEWATCH_RETURN_IF_ERROR(StatArchive(path).status());
  POSEWATCH_ASSIGN_OR_RETURN(ZipPtr zip, OpenArchive(path));
  NpzReader reader;
  reader.path_ = path;
  reader.limits_ = limits;
  const zip_int64_t n = zip_get_num_entries(zip.get(), 0);
  if (n < 0) return DataLossError(path + ": cannot read the zip directory");
  std::unordered_set<std::string> seen;
  for (zip_int64_t i = 0; i < n; ++i) {
    const char* raw = zip_get_name(zip.get(), static_cast<zip_uint64_t>(i), 0);
    if (raw == nullptr) {
      return DataLossError(path + ": zip entry " + std::to_string(i) + " has no readable name");
    }
    std::string name = raw;
    if (name.empty() || name.back() == '/') continue;  // directory entries
    std::string key = EndsWith(name, kNpySuffix) ? name.substr(0, name.size() - 4) : name;
    // "a" and "a.npy" both present: numpy also resolves to the first. A hash set keeps Open linear in the
    // member count (tens of thousands of members; Has() per member was quadratic).
    if (!seen.insert(key).second) continue;
    reader.keys_.push_back(std::move(key));
    reader.member_names_.push_back(std::move(name));
  }
  return reader;
}

bool NpzReader::Has(const std::string& key) const {
  for (const auto& k : keys_) {
    if (k == key) return true;
  }
  return false;
}

StatusOr<NpyArray> NpzReader::Read(const std::string& key) const {
  const std::string context = path_ + ": key '" + key + "'";
  size_t which = keys_.size();
  for (size_t i = 0; i < keys_.size() && which == keys_.size(); ++i) {
    if (keys_[i] == key) which = i;
  }
  if (which == keys_.size()) return NotFoundError(context + " not found; keys present: " + JoinKeys(keys_));
  const std::string& member = member_names_[which];

  POSEWATCH_ASSIGN_OR_RETURN(int64_t archive_bytes, StatArchive(path_));
  POSEWATCH_ASSIGN_OR_RETURN(ZipPtr zip, OpenArchive(path_));
  const zip_int64_t index = zip_name_locate(zip.get(), member.c_str(), 0);
  if (index < 0) return NotFoundError(context + ": member '" + member + "' is gone (was the file replaced?)");
  zip_stat_t st;
  zip_stat_init(&st);
  if (zip_stat_index(zip.get(), static_cast<zip_uint64_t>(index), 0, &st) != 0) {
    return DataLossError(context + ": cannot stat zip member: " + zip_strerror(zip.get()));
  }
  const zip_uint64_t need = ZIP_STAT_SIZE | ZIP_STAT_COMP_SIZE | ZIP_STAT_COMP_METHOD;
  if ((st.valid & need) != need) return DataLossError(context + ": zip directory entry lacks its sizes");
  if ((st.valid & ZIP_STAT_ENCRYPTION_METHOD) && st.encryption_method != ZIP_EM_NONE) {
    return UnimplementedError(context + ": encrypted zip members are not supported");
  }
  if (st.comp_method != ZIP_CM_STORE && st.comp_method != ZIP_CM_DEFLATE) {
    return UnimplementedError(context + ": zip compression method " + std::to_string(st.comp_method) +
                              " is not supported (numpy writes stored or deflate)");
  }
  // Plausibility of the directory's sizes against the bytes actually on disk, before anything is allocated.
  const int64_t size = st.size > static_cast<zip_uint64_t>(INT64_MAX) ? INT64_MAX : static_cast<int64_t>(st.size);
  const int64_t comp = st.comp_size > static_cast<zip_uint64_t>(INT64_MAX) ? INT64_MAX
                                                                          : static_cast<int64_t>(st.comp_size);
  if (comp > archive_bytes) {
    return DataLossError(context + ": zip directory says the member holds " + std::to_string(comp) +
                         " compressed bytes, but the archive has " + std::to_string(archive_bytes));
  }
  if (st.comp_method == ZIP_CM_STORE && size != comp) {
    return DataLossError(context + ": stored zip member declares " + std::to_string(size) + " bytes but occupies " +
                         std::to_string(comp));
  }
  if (st.comp_method == ZIP_CM_DEFLATE && size / kMaxDeflateRatio > comp + 1) {
    return DataLossError(context + ": zip directory declares " + std::to_string(size) + " bytes from " +
                         std::to_string(comp) + " compressed bytes, more than deflate can produce");
  }
  zip_file_t* file = zip_fopen_index(zip.get(), static_cast<zip_uint64_t>(index), 0);
  if (file == nullptr) return DataLossError(context + ": cannot open zip member: " + zip_strerror(zip.get()));
  ZipMemberSource source(ZipFilePtr(file), size, context);
  return internal::ReadNpyFromSource(source, context, limits_);
}

StatusOr<Array<float>> NpzReader::GetFloat32(const std::string& key, const std::vector<int64_t>& expected) const {
  POSEWATCH_ASSIGN_OR_RETURN(NpyArray a, Read(key));
  const std::string context = path_ + ": key '" + key + "'";
  if (!IsNumeric(a.dtype()) || !ShapeMatches(a.shape(), expected)) {
    return InvalidArgumentError(context + ": " + KindLabel("float") + ShapeToString(expected) + ", found " +
                                std::string(ToString(a.dtype())) + " " + ShapeToString(a.shape()));
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<float> data, a.ToFloat32());
  return Array<float>{a.shape(), std::move(data)};
}

StatusOr<Array<double>> NpzReader::GetFloat64(const std::string& key, const std::vector<int64_t>& expected) const {
  POSEWATCH_ASSIGN_OR_RETURN(NpyArray a, Read(key));
  const std::string context = path_ + ": key '" + key + "'";
  if (!IsNumeric(a.dtype()) || !ShapeMatches(a.shape(), expected)) {
    return InvalidArgumentError(context + ": " + KindLabel("float") + ShapeToString(expected) + ", found " +
                                std::string(ToString(a.dtype())) + " " + ShapeToString(a.shape()));
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<double> data, a.ToFloat64());
  return Array<double>{a.shape(), std::move(data)};
}

StatusOr<Array<int64_t>> NpzReader::GetInt64(const std::string& key, const std::vector<int64_t>& expected) const {
  POSEWATCH_ASSIGN_OR_RETURN(NpyArray a, Read(key));
  const std::string context = path_ + ": key '" + key + "'";
  if (!IsNumeric(a.dtype()) || !ShapeMatches(a.shape(), expected)) {
    return InvalidArgumentError(context + ": " + KindLabel("integer") + ShapeToString(expected) + ", found " +
                                std::string(ToString(a.dtype())) + " " + ShapeToString(a.shape()));
  }
  StatusOr<std::vector<int64_t>> data = a.ToInt64();
  if (!data.ok()) return data.status().WithContext(context);
  return Array<int64_t>{a.shape(), std::move(data).value()};
}

StatusOr<std::vector<std::string>> NpzReader::GetStrings(const std::string& key,
                                                         const std::vector<int64_t>& expected) const {
  POSEWATCH_ASSIGN_OR_RETURN(NpyArray a, Read(key));
  const std::string context = path_ + ": key '" + key + "'";
  if (IsNumeric(a.dtype()) || !ShapeMatches(a.shape(), expected)) {
    return InvalidArgumentError(context + ": " + KindLabel("string") + ShapeToString(expected) + ", found " +
                                std::string(ToString(a.dtype())) + " " + ShapeToString(a.shape()));
  }
  StatusOr<std::vector<std::string>> strings = a.ToStrings();
  if (!strings.ok()) return strings.status().WithContext(context);
  return strings;
}

void NpzWriter::Add(const std::string& key, NpyArray array) {
  for (auto& member : members_) {
    if (member.first == key) {
      member.second = std::move(array);
      return;
    }
  }
  members_.emplace_back(key, std::move(array));
}

bool NpzWriter::Has(const std::string& key) const {
  for (const auto& member : members_) {
    if (member.first == key) return true;
  }
  return false;
}

StatusOr<std::string> NpzWriter::Serialize(bool compressed) const {
  for (const auto& [key, array] : members_) {
    if (key.empty() || key.find('/') != std::string::npos || key.find('\0') != std::string::npos) {
      return InvalidArgumentError("npz key '" + key + "' is invalid: keys must be non-empty, without '/' or NUL");
    }
  }
  if (members_.empty()) {
    // libzip writes nothing for an empty archive; numpy.savez() writes the bare end-of-central-directory record.
    std::string eocd(22, '\0');
    std::memcpy(eocd.data(), "PK\x05\x06", 4);
    return eocd;
  }
  zip_error_t error;
  zip_error_init(&error);
  zip_source_t* buffer = zip_source_buffer_create(nullptr, 0, 0, &error);
  if (buffer == nullptr) {
    const std::string text = zip_error_strerror(&error);
    zip_error_fini(&error);
    return InternalError("libzip: cannot create an in-memory archive: " + text);
  }
  zip_source_keep(buffer);  // survives zip_close so that the bytes can be read back
  std::unique_ptr<zip_source_t, void (*)(zip_source_t*)> buffer_owner(buffer, zip_source_free);
  zip_t* zip = zip_open_from_source(buffer, ZIP_TRUNCATE, &error);
  if (zip == nullptr) {
    zip_source_free(buffer);  // the reference zip_open_from_source would have taken
    const std::string text = zip_error_strerror(&error);
    zip_error_fini(&error);
    return InternalError("libzip: cannot open the in-memory archive: " + text);
  }
  zip_error_fini(&error);
  ZipPtr zip_owner(zip);
  // libzip reads member data only at zip_close, so the serialised members live until then.
  std::vector<std::string> payloads;
  payloads.reserve(members_.size());
  for (const auto& [key, array] : members_) {
    payloads.push_back(SerializeNpy(array));
    const std::string& bytes = payloads.back();
    zip_source_t* source = zip_source_buffer(zip, bytes.data(), bytes.size(), 0);
    if (source == nullptr) return InternalError("libzip: cannot add member '" + key + "': " + zip_strerror(zip));
    const std::string name = key + kNpySuffix;
    const zip_int64_t index = zip_file_add(zip, name.c_str(), source, ZIP_FL_ENC_UTF_8);
    if (index < 0) {
      zip_source_free(source);
      return InternalError("libzip: cannot add member '" + key + "': " + zip_strerror(zip));
    }
    const auto i = static_cast<zip_uint64_t>(index);
    if (zip_set_file_compression(zip, i, compressed ? ZIP_CM_DEFLATE : ZIP_CM_STORE,
                                 compressed ? kDeflateLevel : 0) != 0 ||
        zip_file_set_dostime(zip, i, kDosTime, kDosDate, 0) != 0) {
      return InternalError("libzip: cannot configure member '" + key + "': " + zip_strerror(zip));
    }
  }
  if (zip_close(zip) != 0) return InternalError(std::string("libzip: cannot write the archive: ") + zip_strerror(zip));
  zip_owner.release();  // zip_close freed it

  zip_stat_t st;
  zip_stat_init(&st);
  if (zip_source_stat(buffer, &st) != 0 || !(st.valid & ZIP_STAT_SIZE) || zip_source_open(buffer) != 0) {
    return InternalError("libzip: cannot read back the in-memory archive");
  }
  std::string out(static_cast<size_t>(st.size), '\0');
  const zip_int64_t got = zip_source_read(buffer, out.data(), st.size);
  zip_source_close(buffer);
  if (got < 0 || static_cast<zip_uint64_t>(got) != st.size) {
    return InternalError("libzip: short read of the in-memory archive");
  }
  return out;
}

Status NpzWriter::Write(const std::string& path, bool compressed) const {
  POSEWATCH_ASSIGN_OR_RETURN(std::string bytes, Serialize(compressed));
  return base::WriteFileAtomically(path, bytes);
}

Status VerifyZipArchive(const std::string& path) {
  POSEWATCH_RETURN_IF_ERROR(StatArchive(path).status());  // libzip opens an empty file as an empty archive
  POSEWATCH_ASSIGN_OR_RETURN(ZipPtr zip, OpenArchive(path));
  const zip_int64_t n = zip_get_num_entries(zip.get(), 0);
  std::vector<uint8_t> buffer(64 * 1024);
  for (zip_int64_t i = 0; i < n; ++i) {
    const char* name = zip_get_name(zip.get(), static_cast<zip_uint64_t>(i), 0);
    const std::string context = path + ": member '" + (name != nullptr ? name : "?") + "'";
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat_index(zip.get(), static_cast<zip_uint64_t>(i), 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE)) {
      return DataLossError(context + ": corrupt zip directory entry: " + zip_strerror(zip.get()));
    }
    zip_file_t* file = zip_fopen_index(zip.get(), static_cast<zip_uint64_t>(i), 0);
    if (file == nullptr) return DataLossError(context + ": cannot open: " + zip_strerror(zip.get()));
    ZipMemberSource source(ZipFilePtr(file), static_cast<int64_t>(st.size), context);
    for (int64_t left = static_cast<int64_t>(st.size); left > 0;) {
      const int64_t chunk = std::min<int64_t>(left, static_cast<int64_t>(buffer.size()));
      POSEWATCH_RETURN_IF_ERROR(source.Read(buffer.data(), chunk));
      left -= chunk;
    }
    POSEWATCH_RETURN_IF_ERROR(source.Finish());
  }
  return Status::Ok();
}

}  // namespace posewatch::io
