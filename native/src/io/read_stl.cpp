// STL (ASCII and binary), checked in full before OpenMesh reads it.
#include "read_common.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include "facetensor/core/errors.h"

namespace facetensor::mesh_reading {
namespace {

// Binary STL when the size is exactly 84 + 50 x the header's triangle count: every coordinate
// finite. Returns false (nothing checked) for any other size.
bool check_binary_stl(const std::string& path, const std::string& head, uintmax_t size, Expected& ex) {
  if (size < 84) return false;
  uint32_t n = 0;
  std::memcpy(&n, head.data() + 80, 4);
  if (uintmax_t(84) + uintmax_t(50) * n != size) return false;
  std::ifstream in(path, std::ios::binary);
  in.seekg(84);
  char tri[50];
  for (uint32_t i = 0; i < n; ++i) {
    if (!in.read(tri, 50)) throw FileError(path, "cannot be read");
    for (int c = 3; c < 12; ++c) {
      float v;
      std::memcpy(&v, tri + 4 * c, 4);
      if (!std::isfinite(v)) throw InputError(path + ": triangle " + std::to_string(i) + " has a non-finite coordinate");
    }
  }
  ex.faces = n;
  return true;
}

// Neither binary (the size) nor ASCII (no 'solid' first): why not, as an InputError.
[[noreturn]] void refuse_stl(const std::string& path, const std::string& head, uintmax_t size) {
  if (head.find_first_not_of('\0') == std::string::npos) require_text(path, head, "STL");  // all zeros
  std::string why = "neither ASCII (it does not start with 'solid') nor binary (";
  if (size < 84) why += "shorter than the 84-byte header)";
  else {
    uint32_t n = 0;
    std::memcpy(&n, head.data() + 80, 4);
    why += "the header says " + std::to_string(n) + " triangles, which take " +
           std::to_string(uintmax_t(84) + uintmax_t(50) * n) + " bytes, but the file has " + std::to_string(size) + ")";
  }
  throw InputError(path + ": not an STL file: " + why);
}

// An ASCII STL 'vertex' line (f: after its keyword): three finite numbers, inside a facet.
void check_stl_vertex(const std::string& path, int64_t lineno, const std::string& line, std::istringstream& f,
                      int64_t corners) {
  std::string a[3];
  double x[3];
  f >> a[0] >> a[1] >> a[2];
  if (corners < 0 || !parse_number(a[0], x[0]) || !parse_number(a[1], x[1]) || !parse_number(a[2], x[2]))
    throw InputError(path + ": line " + std::to_string(lineno) + ": not a vertex of a facet with three numbers: '" +
                     printable(line.substr(0, 60)) + "'");
  if (!std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2]))
    throw InputError(path + ": line " + std::to_string(lineno) + ": a vertex has a non-finite coordinate: '" +
                     printable(line.substr(0, 60)) + "'");
}

// ASCII STL line by line: facets of three vertices each, up to 'endsolid'. Returns the facet count.
int64_t check_ascii_stl(const std::string& path) {
  const std::string text = read_all(path);
  std::istringstream in(text);
  int64_t lineno = 0, facets = 0, corners = -1;
  bool ended = false;
  for (std::string line; !ended && std::getline(in, line);) {
    ++lineno;
    std::istringstream f(line);
    std::string key;
    if (!(f >> key)) continue;
    if (key == "facet") {
      if (corners >= 0) throw InputError(path + ": line " + std::to_string(lineno) + ": a facet inside a facet");
      corners = 0;
    } else if (key == "vertex") {
      check_stl_vertex(path, lineno, line, f, corners);
      ++corners;
    } else if (key == "endfacet") {
      if (corners != 3)
        throw InputError(path + ": line " + std::to_string(lineno) + ": facet " + std::to_string(facets) + " has " +
                         std::to_string(std::max<int64_t>(corners, 0)) + " vertices, not 3");
      ++facets;
      corners = -1;
    } else if (key == "endsolid") {
      ended = true;
    }
  }
  if (!ended)
    throw InputError(path + ": the file ends " + (corners >= 0 ? "inside facet " + std::to_string(facets) : std::string("")) +
                     " without 'endsolid' (truncated file?)");
  return facets;
}

// STL: binary when the size is exactly 84 + 50 x the header's triangle count,
// ASCII when it starts with 'solid'. OpenMesh drops a triangle whose corners
// coincide or are NaN and reads a truncated ASCII file as far as it goes.
Expected check_stl(const std::string& path, uintmax_t size) {
  const std::string head = head_of(path, kHead);
  Expected ex;
  if (check_binary_stl(path, head, size, ex)) return ex;
  size_t start = head.find_first_not_of(" \t\r\n");
  if (start == std::string::npos || head.compare(start, 5, "solid") != 0) refuse_stl(path, head, size);
  require_text(path, head, "STL");
  ex.faces = check_ascii_stl(path);
  return ex;
}

}  // namespace

MeshArrays read_stl(const std::string& path, uintmax_t size) { return read_with_openmesh(path, ".stl", check_stl(path, size)); }

}  // namespace facetensor::mesh_reading
