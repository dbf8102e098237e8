#include "model/npz_archive.h"

#include <zip.h>

#include <cstring>
#include <limits>

namespace fisherposer {
namespace {

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw MotionFileError(where + ": " + what);
}

// The value after 'key': in the header dict, or "" when the key is absent.
std::string HeaderField(const std::string& header, const std::string& key,
                        const std::string& where) {
  const auto k = header.find("'" + key + "'");
  if (k == std::string::npos) Fail(where, "npy header lacks '" + key + "'");
  const auto colon = header.find(':', k);
  if (colon == std::string::npos) Fail(where, "npy header: no value for '" + key + "'");
  return header.substr(colon + 1);
}

std::vector<int64_t> ParseShape(const std::string& text, const std::string& where) {
  const auto open = text.find('('), close = text.find(')');
  if (open == std::string::npos || close == std::string::npos || close < open)
    Fail(where, "npy header: shape is not a tuple");
  std::vector<int64_t> shape;
  int64_t elements = 1;
  size_t pos = open + 1;
  while (pos < close) {
    const auto comma = std::min(text.find(',', pos), close);
    const std::string token = text.substr(pos, comma - pos);
    int64_t value = -1;
    bool digits = false;
    for (char c : token) {
      if (c == ' ') continue;
      if (c < '0' || c > '9') Fail(where, "npy header: shape entry '" + token + "' is not a size");
      value = (digits ? value : 0) * 10 + (c - '0');
      digits = true;
      if (value > kMaxNpyElements) Fail(where, "npy header: array too large");
    }
    if (digits) {
      shape.push_back(value);
      elements *= value;  // each factor <= 2^28 and the product is checked at every step
      if (elements > kMaxNpyElements) Fail(where, "npy header: array too large");
    }
    pos = comma + 1;
  }
  if (shape.size() > 32) Fail(where, "npy header: more than 32 dimensions");
  return shape;
}

}  // namespace

NpyArray ParseNpy(const std::string& bytes, const std::string& where) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) Fail(where, "not a .npy array");
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) Fail(where, "truncated .npy header");
    for (int k = 0; k < 4; ++k)
      header_len |= static_cast<size_t>(static_cast<unsigned char>(bytes[8 + k])) << (8 * k);
    offset = 12;
  } else {
    Fail(where, "unsupported .npy format version " + std::to_string(major));
  }
  if (header_len > bytes.size() - offset) Fail(where, "truncated .npy header");
  const std::string header = bytes.substr(offset, header_len);
  const std::string descr = HeaderField(header, "descr", where);
  const auto q1 = descr.find('\'');
  const auto q2 = q1 == std::string::npos ? std::string::npos : descr.find('\'', q1 + 1);
  if (q2 == std::string::npos) Fail(where, "npy header: descr is not a quoted dtype");
  const std::string dtype = descr.substr(q1 + 1, q2 - q1 - 1);
  const std::string order = HeaderField(header, "fortran_order", where);
  if (order.find("True") < order.find(',')) Fail(where, "Fortran-ordered arrays are not supported");
  NpyArray a;
  a.shape = ParseShape(HeaderField(header, "shape", where), where);
  int64_t n = 1;
  for (auto s : a.shape) n *= s;  // bounded by ParseShape
  size_t element_size = 0;
  if (dtype == "<f8")
    element_size = 8;
  else if (dtype == "<f4")
    element_size = 4;
  else
    Fail(where, "unsupported dtype '" + dtype + "' (expected <f8 or <f4)");
  const char* p = bytes.data() + offset + header_len;
  const size_t avail = bytes.size() - offset - header_len;
  if (avail < static_cast<size_t>(n) * element_size) Fail(where, "array data truncated");
  a.data.resize(static_cast<size_t>(n));
  if (element_size == 8) {
    if (n > 0) std::memcpy(a.data.data(), p, static_cast<size_t>(n) * 8);
  } else {
    for (int64_t i = 0; i < n; ++i) {
      float f;
      std::memcpy(&f, p + 4 * i, 4);
      a.data[i] = f;
    }
  }
  return a;
}

NpzArchive NpzArchive::Open(const std::string& path) {
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_RDONLY, &err);
  if (!z)
    Fail(path, "cannot open as a .npz (zip) archive (libzip error " + std::to_string(err) + ")");
  return NpzArchive(std::shared_ptr<zip_t>(z, &zip_discard), path);
}

NpzArchive NpzArchive::FromMemory(const std::string& bytes, const std::string& name) {
  zip_error_t error;
  zip_error_init(&error);
  zip_source_t* src = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &error);
  zip_t* z = src ? zip_open_from_source(src, ZIP_RDONLY, &error) : nullptr;
  const int code = zip_error_code_zip(&error);
  zip_error_fini(&error);
  if (!z) {
    if (src) zip_source_free(src);
    Fail(name, "cannot open as a .npz (zip) archive (libzip error " + std::to_string(code) + ")");
  }
  return NpzArchive(std::shared_ptr<zip_t>(z, &zip_discard), name);
}

std::optional<NpyArray> NpzArchive::Read(const std::string& field) const {
  const std::string entry = field + ".npy", where = name_ + " field '" + field + "'";
  zip_stat_t st;
  zip_stat_init(&st);
  if (zip_stat(zip_.get(), entry.c_str(), 0, &st) != 0) return std::nullopt;
  if (!(st.valid & ZIP_STAT_SIZE)) Fail(where, "entry has no size");
  // The size in the directory is only what the archive claims: read in chunks, never
  // allocating more than what actually inflates (bounded by the largest array accepted).
  constexpr zip_uint64_t kMaxEntry = static_cast<zip_uint64_t>(kMaxNpyElements) * 8 + 65536;
  if (st.size > kMaxEntry) Fail(where, "entry too large");
  std::unique_ptr<zip_file_t, decltype(&zip_fclose)> f(zip_fopen(zip_.get(), entry.c_str(), 0),
                                                       &zip_fclose);
  if (!f) Fail(where, "cannot read it");
  std::string bytes;
  char chunk[65536];
  for (;;) {
    const zip_int64_t got = zip_fread(f.get(), chunk, sizeof(chunk));
    if (got < 0) Fail(where, "damaged in the archive");
    if (got == 0) break;
    bytes.append(chunk, static_cast<size_t>(got));
    if (bytes.size() > st.size) Fail(where, "longer than the archive says");
  }
  if (bytes.size() != st.size) Fail(where, "truncated in the archive");
  return ParseNpy(bytes, where);
}

}  // namespace fisherposer
