#pragma once
// What the mesh readers (read_obj.cpp, read_off.cpp, read_ply.cpp, read_stl.cpp) share: reading a
// file's start or whole, the text checks, the token cursors and number parsers, and the one path
// through OpenMesh (PLY and STL, once checked in full). Internal: not installed, not bound.
#include <cctype>
#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <string>

#include "facetensor/io/mesh_arrays.h"

namespace facetensor::mesh_reading {

// Each format's reader: the file exists, is not a folder and holds size > 0 bytes; the result is
// validated by read_mesh.
MeshArrays read_obj(const std::string& path, uintmax_t size);
MeshArrays read_off(const std::string& path, uintmax_t size);
MeshArrays read_ply(const std::string& path, uintmax_t size);
MeshArrays read_stl(const std::string& path, uintmax_t size);

std::string head_of(const std::string& path, size_t n);
std::string read_all(const std::string& path);

constexpr size_t kHead = 1 << 16;

// A text format must not hold NUL bytes; checking the start keeps a file of
// zeros (a sparse or never-written file) from being scanned to its end.
void require_text(const std::string& path, const std::string& head, const char* format);

// What the checks before OpenMesh learn from the header: -1 where unknown.
struct Expected {
  int64_t vertices = -1, faces = -1;
};

inline bool parse_count(const std::string& tok, int64_t& out) {
  if (tok.empty() || tok.size() > 18 || tok.find_first_not_of("0123456789") != std::string::npos) return false;
  out = std::stoll(tok);
  return true;
}

// A cursor over whitespace-separated tokens, counting lines.
struct Tokens {
  const char* p;
  const char* e;
  int64_t line = 1;
  bool next(std::string& tok) {
    while (p < e && std::isspace(static_cast<unsigned char>(*p))) {
      if (*p == '\n') ++line;
      ++p;
    }
    if (p >= e) return false;
    const char* b = p;
    while (p < e && !std::isspace(static_cast<unsigned char>(*p))) ++p;
    tok.assign(b, p);
    return true;
  }
};

inline bool parse_number(const std::string& tok, double& out) {
  if (tok.empty()) return false;
  char* end = nullptr;
  out = std::strtod(tok.c_str(), &end);
  return end == tok.c_str() + tok.size();
}

// The whole of [b, e) as one float (a leading '+' allowed, as streams allow it); coordinates are
// parsed as floats, as OpenMesh parsed them, so the vertices read are the same; std::from_chars
// ignores the C locale.
inline bool to_float(const char* b, const char* e, float& out) {
  if (e - b > 1 && *b == '+' && b[1] != '-') ++b;
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e && b < e;
}

// The whole of [b, e) as one integer.
inline bool to_int(const char* b, const char* e, int64_t& out) {
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e && b < e;
}

inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// The whitespace-separated fields of one line [p, e).
struct LineFields {
  const char* p;
  const char* e;
  bool next(const char*& b, const char*& f) {
    while (p < e && is_blank(*p)) ++p;
    if (p >= e) return false;
    b = p;
    while (p < e && !is_blank(*p)) ++p;
    f = p;
    return true;
  }
};

constexpr int64_t kMaxIndex = std::numeric_limits<int32_t>::max();

// PLY and STL, checked in full by their readers, through OpenMesh (ext: ".ply" or ".stl").
MeshArrays read_with_openmesh(const std::string& path, const std::string& ext, const Expected& expected);

}  // namespace facetensor::mesh_reading
