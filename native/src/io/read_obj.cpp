// OBJ, read here rather than by OpenMesh: its OBJ reader asserts on a corner without a vertex
// ("f /1"), skips lines it cannot parse (shifting every later index) and opens whatever file an
// mtllib line names.
#include "read_common.h"

#include <algorithm>
#include <string>
#include <string_view>
#include <vector>

#include "facetensor/core/errors.h"

namespace facetensor::mesh_reading {
namespace {

MeshArrays parse_obj(const std::string& path, const std::string& text) {
  std::vector<double> points;
  std::vector<float> texcoords;      // 2 per vt line
  std::vector<int32_t> indices, offsets{0};
  std::vector<int64_t> corner_texcoord;  // vt of every corner of the faces that have them
  int64_t faces_with_texcoords = 0, lineno = 0;
  // Positive references may point forward (OpenMesh read all vertices first): the largest is
  // checked once the file is read.
  struct Reference { int64_t index = 0, line = 0, face = 0; } last_vertex, last_texcoord;
  const char* p = text.data();
  const char* const end = p + text.size();
  std::vector<int64_t> face, face_texcoords;
  while (p < end) {
    const char* nl = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
    const char* line_end = nl ? nl : end;
    const char* line_begin = p;
    p = nl ? nl + 1 : end;
    ++lineno;
    LineFields f{line_begin, line_end};
    const char *b, *e;
    if (!f.next(b, e) || *b == '#') continue;
    const std::string_view key(b, size_t(e - b));
    auto fail = [&](const std::string& why) {
      throw InputError(path + ": line " + std::to_string(lineno) + " " + why + ": '" +
                       printable(std::string(line_begin, std::min(line_end, line_begin + 80))) + "'");
    };
    if (key == "v") {
      float x[3];
      for (float& c : x)
        if (!f.next(b, e) || !to_float(b, e, c) || !std::isfinite(c)) fail("is not a vertex of three finite numbers");
      if (int64_t(points.size() / 3) >= kMaxIndex) fail("is one vertex more than can be indexed");
      points.insert(points.end(), {double(x[0]), double(x[1]), double(x[2])});
    } else if (key == "vt") {
      float uv[2];
      for (float& c : uv)
        if (!f.next(b, e) || !to_float(b, e, c)) fail("is not a texture coordinate (two or three numbers)");
      texcoords.insert(texcoords.end(), {uv[0], uv[1]});
    } else if (key == "f") {
      face.clear();
      face_texcoords.clear();
      const int64_t n_points = int64_t(points.size() / 3), n_texcoords = int64_t(texcoords.size() / 2);
      const int64_t face_number = int64_t(offsets.size()) - 1;
      // A corner is v, v/vt, v//vn or v/vt/vn, numbered from 1, or from the end when negative.
      auto resolve = [&](const char* rb, const char* re, int64_t count, Reference& last, const char* what) {
        int64_t i = 0;
        if (!to_int(rb, re, i) || i > kMaxIndex || i < -kMaxIndex)
          fail("has a corner that is not a " + std::string(what) + " number (from 1, or negative from the end)");
        if (i == 0) fail("refers to " + std::string(what) + " 0 (OBJ numbers them from 1)");
        if (i < 0) {
          if (-i > count)
            fail("refers to " + std::string(what) + " " + std::to_string(i) + " but only " + std::to_string(count) +
                 " come before it");
          return count + i;
        }
        if (i > last.index) last = {i, lineno, face_number};
        return i - 1;
      };
      while (f.next(b, e)) {
        const char* s1 = std::find(b, e, '/');
        face.push_back(resolve(b, s1, n_points, last_vertex, "vertex"));
        if (s1 == e) continue;
        const char* s2 = std::find(s1 + 1, e, '/');
        if (s2 > s1 + 1) face_texcoords.push_back(resolve(s1 + 1, s2, n_texcoords, last_texcoord, "texture coordinate"));
        int64_t normal;
        if (s2 != e && s2 + 1 != e && !to_int(s2 + 1, e, normal))  // the normal is not read, but must be a number
          fail("has a corner that is not v, v/vt, v//vn or v/vt/vn");
      }
      // A repeated vertex is read as the file says, as in PLY and OFF: the import and the
      // registration clean such faces away (preprocess/clean_mesh.h) rather than refuse a scan.
      if (face.size() < 3) fail("is not a face of 3 or more vertices");
      if (!face_texcoords.empty() && face_texcoords.size() != face.size())
        fail("gives texture coordinates for some of the face's corners only");
      if (int64_t(indices.size() + face.size()) >= kMaxIndex) fail("is one face corner more than can be indexed");
      for (int64_t v : face) indices.push_back(int32_t(v));
      offsets.push_back(int32_t(indices.size()));
      if (!face_texcoords.empty()) {
        corner_texcoord.insert(corner_texcoord.end(), face_texcoords.begin(), face_texcoords.end());
        ++faces_with_texcoords;
      }
    }
    // Everything else (vn, g, o, s, usemtl, mtllib, l, p, ...) carries nothing the arrays hold.
  }
  const int64_t n_points = int64_t(points.size() / 3), n_texcoords = int64_t(texcoords.size() / 2);
  if (last_vertex.index > n_points)
    throw InputError(path + ": line " + std::to_string(last_vertex.line) + ": face " + std::to_string(last_vertex.face) +
                     " refers to vertex " + std::to_string(last_vertex.index) + " but the file has " +
                     std::to_string(n_points) + " vertices");
  if (last_texcoord.index > n_texcoords)
    throw InputError(path + ": line " + std::to_string(last_texcoord.line) + ": face " +
                     std::to_string(last_texcoord.face) + " refers to texture coordinate " +
                     std::to_string(last_texcoord.index) + " but the file has " + std::to_string(n_texcoords));
  if (points.empty()) throw InputError(path + ": the file has no vertices");
  MeshArrays mesh;
  mesh.V = Eigen::Map<const RowMatrixXd>(points.data(), Eigen::Index(n_points), 3);
  mesh.face_indices = std::move(indices);
  mesh.face_offsets = std::move(offsets);
  if (faces_with_texcoords == mesh.n_faces() && mesh.n_faces() > 0) {
    mesh.uvs.reserve(corner_texcoord.size() * 2);
    for (int64_t t : corner_texcoord) mesh.uvs.insert(mesh.uvs.end(), {texcoords[2 * t], texcoords[2 * t + 1]});
  }
  return mesh;
}

}  // namespace

MeshArrays read_obj(const std::string& path, uintmax_t) {
  require_text(path, head_of(path, kHead), "OBJ");
  return parse_obj(path, read_all(path));
}

}  // namespace facetensor::mesh_reading
