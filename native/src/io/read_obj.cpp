// OBJ, read here rather than by OpenMesh: its OBJ reader asserts on a corner without a vertex
// ("f /1"), skips lines it cannot parse (shifting every later index) and opens whatever file an
// mtllib line names.
#include "read_common.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "facetensor/core/errors.h"

namespace facetensor::mesh_reading {
namespace {

// Positive references may point forward (OpenMesh read all vertices first): the largest is
// checked once the file is read.
struct Reference {
  int64_t index = 0, line = 0, face = 0;
};

// The file line by line: v, vt and f lines fill the arrays; everything else (vn, g, o, s, usemtl,
// mtllib, l, p, ...) carries nothing the arrays hold.
class ObjParser {
 public:
  explicit ObjParser(const std::string& path) : path_(path) {}

  void parse(const std::string& text) {
    const char* p = text.data();
    const char* const end = p + text.size();
    while (p < end) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
      line_begin_ = p;
      line_end_ = nl ? nl : end;
      p = nl ? nl + 1 : end;
      ++lineno_;
      line();
    }
  }

  MeshArrays finish() {
    const int64_t n_points = int64_t(points_.size() / 3), n_texcoords = int64_t(texcoords_.size() / 2);
    if (last_vertex_.index > n_points)
      throw InputError(path_ + ": line " + std::to_string(last_vertex_.line) + ": face " +
                       std::to_string(last_vertex_.face) + " refers to vertex " + std::to_string(last_vertex_.index) +
                       " but the file has " + std::to_string(n_points) + " vertices");
    if (last_texcoord_.index > n_texcoords)
      throw InputError(path_ + ": line " + std::to_string(last_texcoord_.line) + ": face " +
                       std::to_string(last_texcoord_.face) + " refers to texture coordinate " +
                       std::to_string(last_texcoord_.index) + " but the file has " + std::to_string(n_texcoords));
    if (points_.empty()) throw InputError(path_ + ": the file has no vertices");
    MeshArrays mesh;
    mesh.V = Eigen::Map<const RowMatrixXd>(points_.data(), Eigen::Index(n_points), 3);
    mesh.face_indices = std::move(indices_);
    mesh.face_offsets = std::move(offsets_);
    if (faces_with_texcoords_ == mesh.n_faces() && mesh.n_faces() > 0) {
      mesh.uvs.reserve(corner_texcoord_.size() * 2);
      for (int64_t t : corner_texcoord_) mesh.uvs.insert(mesh.uvs.end(), {texcoords_[2 * t], texcoords_[2 * t + 1]});
    }
    return mesh;
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw InputError(path_ + ": line " + std::to_string(lineno_) + " " + why + ": '" +
                     printable(std::string(line_begin_, std::min(line_end_, line_begin_ + 80))) + "'");
  }

  void line() {
    LineFields f{line_begin_, line_end_};
    const char *b, *e;
    if (!f.next(b, e) || *b == '#') return;
    const std::string_view key(b, size_t(e - b));
    if (key == "v") vertex(f);
    else if (key == "vt") texcoord(f);
    else if (key == "f") face(f);
  }

  void vertex(LineFields& f) {
    const char *b, *e;
    float x[3];
    for (float& c : x)
      if (!f.next(b, e) || !to_float(b, e, c) || !std::isfinite(c)) fail("is not a vertex of three finite numbers");
    if (int64_t(points_.size() / 3) >= kMaxIndex) fail("is one vertex more than can be indexed");
    points_.insert(points_.end(), {double(x[0]), double(x[1]), double(x[2])});
  }

  void texcoord(LineFields& f) {
    const char *b, *e;
    float uv[2];
    for (float& c : uv)
      if (!f.next(b, e) || !to_float(b, e, c)) fail("is not a texture coordinate (two or three numbers)");
    texcoords_.insert(texcoords_.end(), {uv[0], uv[1]});
  }

  // A corner's vertex or texture coordinate: numbered from 1, or from the end when negative.
  int64_t resolve(const char* rb, const char* re, int64_t count, Reference& last, const char* what, int64_t face_number) {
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
    if (i > last.index) last = {i, lineno_, face_number};
    return i - 1;
  }

  // A corner is v, v/vt, v//vn or v/vt/vn; the normal is not read, but must be a number.
  void corner(const char* b, const char* e, int64_t face_number) {
    const int64_t n_points = int64_t(points_.size() / 3), n_texcoords = int64_t(texcoords_.size() / 2);
    const char* s1 = std::find(b, e, '/');
    face_.push_back(resolve(b, s1, n_points, last_vertex_, "vertex", face_number));
    if (s1 == e) return;
    const char* s2 = std::find(s1 + 1, e, '/');
    if (s2 > s1 + 1)
      face_texcoords_.push_back(resolve(s1 + 1, s2, n_texcoords, last_texcoord_, "texture coordinate", face_number));
    int64_t normal;
    if (s2 != e && s2 + 1 != e && !to_int(s2 + 1, e, normal)) fail("has a corner that is not v, v/vt, v//vn or v/vt/vn");
  }

  void face(LineFields& f) {
    face_.clear();
    face_texcoords_.clear();
    const int64_t face_number = int64_t(offsets_.size()) - 1;
    const char *b, *e;
    while (f.next(b, e)) corner(b, e, face_number);
    // A repeated vertex is read as the file says, as in PLY and OFF: the import and the
    // registration clean such faces away (preprocess/clean_mesh.h) rather than refuse a scan.
    if (face_.size() < 3) fail("is not a face of 3 or more vertices");
    if (!face_texcoords_.empty() && face_texcoords_.size() != face_.size())
      fail("gives texture coordinates for some of the face's corners only");
    if (int64_t(indices_.size() + face_.size()) >= kMaxIndex) fail("is one face corner more than can be indexed");
    for (int64_t v : face_) indices_.push_back(int32_t(v));
    offsets_.push_back(int32_t(indices_.size()));
    if (!face_texcoords_.empty()) {
      corner_texcoord_.insert(corner_texcoord_.end(), face_texcoords_.begin(), face_texcoords_.end());
      ++faces_with_texcoords_;
    }
  }

  const std::string& path_;
  std::vector<double> points_;
  std::vector<float> texcoords_;          // 2 per vt line
  std::vector<int32_t> indices_, offsets_{0};
  std::vector<int64_t> corner_texcoord_;  // vt of every corner of the faces that have them
  int64_t faces_with_texcoords_ = 0, lineno_ = 0;
  Reference last_vertex_, last_texcoord_;
  std::vector<int64_t> face_, face_texcoords_;  // the current face's
  const char* line_begin_ = nullptr;
  const char* line_end_ = nullptr;
};

MeshArrays parse_obj(const std::string& path, const std::string& text) {
  ObjParser parser(path);
  parser.parse(text);
  return parser.finish();
}

}  // namespace

MeshArrays read_obj(const std::string& path, uintmax_t) {
  require_text(path, head_of(path, kHead), "OBJ");
  return parse_obj(path, read_all(path));
}

}  // namespace facetensor::mesh_reading
