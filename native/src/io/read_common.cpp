// The helpers every mesh reader shares (read_common.h), and the plain-array importer through which
// OpenMesh's PLY and STL readers deliver a file's contents.
#include "read_common.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>

#include "facetensor/core/errors.h"

namespace facetensor::mesh_reading {
namespace {

using namespace OpenMesh;

// Collects exactly what the file says, in file order: no halfedge structure,
// so non-manifold faces neither fail nor duplicate vertices.
class ArrayImporter final : public IO::BaseImporter {
 public:
  std::vector<double> points;
  std::vector<int32_t> face_indices;
  std::vector<int32_t> face_offsets{0};
  std::vector<float> uvs;            // per corner, filled once the first face has UVs
  int64_t faces_with_uv = 0;
  std::string problem;               // first structural problem met

  VertexHandle add_vertex(const Vec3f& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex(const Vec3d& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex() override { return push(0, 0, 0); }
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }

  FaceHandle add_face(const VHandles& idx) override {
    const int64_t nv = int64_t(points.size() / 3);
    for (auto vh : idx)
      if (vh.idx() < 0 || vh.idx() >= nv) {
        note("face " + std::to_string(face_offsets.size()) + " refers to vertex " +
             std::to_string(vh.idx()) + " but the file has " + std::to_string(nv) +
             " vertices before it");
        return FaceHandle();
      }
    if (idx.size() < 3) {
      note("face " + std::to_string(face_offsets.size()) + " has fewer than 3 corners");
      return FaceHandle();
    }
    for (auto vh : idx) face_indices.push_back(vh.idx());
    face_offsets.push_back(int32_t(face_indices.size()));
    if (!uvs.empty()) uvs.resize(face_indices.size() * 2, 0.f);
    return FaceHandle(int(face_offsets.size()) - 2);
  }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }

  void add_face_texcoords(FaceHandle fh, VertexHandle, const std::vector<Vec2f>& tc) override {
    set_corner_uvs(fh, tc.size(), [&](size_t i, int c) { return tc[i][c]; });
  }
  void add_face_texcoords(FaceHandle fh, VertexHandle, const std::vector<Vec3f>& tc) override {
    set_corner_uvs(fh, tc.size(), [&](size_t i, int c) { return tc[i][c]; });
  }

  // Per-vertex data the arrays do not carry (yet): accepted and dropped.
  void set_face_texindex(FaceHandle, int) override {}
  void set_point(VertexHandle vh, const Vec3f& p) override {
    if (vh.idx() >= 0 && size_t(vh.idx()) * 3 < points.size())
      for (int c = 0; c < 3; ++c) points[size_t(vh.idx()) * 3 + c] = p[c];
  }
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_normal(VertexHandle, const Vec3f&) override {}
  void set_normal(VertexHandle, const Vec3d&) override {}
  void set_color(VertexHandle, const Vec3uc&) override {}
  void set_color(VertexHandle, const Vec4uc&) override {}
  void set_color(VertexHandle, const Vec3f&) override {}
  void set_color(VertexHandle, const Vec4f&) override {}
  void set_texcoord(VertexHandle, const Vec2f&) override {}
  void set_status(VertexHandle, const Attributes::StatusInfo&) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const Vec2f&) override {}
  void set_texcoord(VertexHandle, const Vec3f&) override {}
  void set_texcoord(HalfedgeHandle, const Vec3f&) override {}
  void set_status(HalfedgeHandle, const Attributes::StatusInfo&) override {}
  void set_color(EdgeHandle, const Vec3uc&) override {}
  void set_color(EdgeHandle, const Vec4uc&) override {}
  void set_color(EdgeHandle, const Vec3f&) override {}
  void set_color(EdgeHandle, const Vec4f&) override {}
  void set_status(EdgeHandle, const Attributes::StatusInfo&) override {}
  void set_normal(FaceHandle, const Vec3f&) override {}
  void set_normal(FaceHandle, const Vec3d&) override {}
  void set_color(FaceHandle, const Vec3uc&) override {}
  void set_color(FaceHandle, const Vec4uc&) override {}
  void set_color(FaceHandle, const Vec3f&) override {}
  void set_color(FaceHandle, const Vec4f&) override {}
  void set_status(FaceHandle, const Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}

  void reserve(unsigned int nv, unsigned int, unsigned int nf) override {
    points.reserve(size_t(nv) * 3);
    face_offsets.reserve(size_t(nf) + 1);
  }
  size_t n_vertices() const override { return points.size() / 3; }
  size_t n_faces() const override { return face_offsets.size() - 1; }
  size_t n_edges() const override { return 0; }

 private:
  VertexHandle push(double x, double y, double z) {
    points.insert(points.end(), {x, y, z});
    return VertexHandle(int(points.size() / 3) - 1);
  }
  void note(const std::string& s) {
    if (problem.empty()) problem = s;
  }
  template <typename Get>
  void set_corner_uvs(FaceHandle fh, size_t count, Get get) {
    if (!fh.is_valid() || count == 0) return;
    const int32_t begin = face_offsets[size_t(fh.idx())], end = face_offsets[size_t(fh.idx()) + 1];
    if (count != size_t(end - begin)) {
      note("face " + std::to_string(fh.idx() + 1) + " has " + std::to_string(end - begin) +
           " corners but " + std::to_string(count) + " texture coordinates");
      return;
    }
    if (uvs.empty()) uvs.assign(face_indices.size() * 2, 0.f);
    for (size_t i = 0; i < count; ++i)
      for (int c = 0; c < 2; ++c) uvs[(size_t(begin) + i) * 2 + c] = get(i, c);
    ++faces_with_uv;
  }
};

// OpenMesh reports problems on its omerr() stream; collect them for the error message. The
// stream is redirected once and for good (OpenMesh's connect() leaks a holder every time, and
// nothing else in the process uses its streams); reads take turns on it.
class CaptureOpenMeshErrors {
 public:
  CaptureOpenMeshErrors() : lock_(mutex()) {
    static const bool redirected = [] {
      omerr().disconnect(std::cerr);
      omerr().connect(log());
      omlog().disable();
      return true;
    }();
    (void)redirected;
    log().str("");
  }
  std::string text() const {
    std::string s = log().str();
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
  }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::ostringstream& log() {
    static std::ostringstream s;
    return s;
  }
  std::lock_guard<std::mutex> lock_;
};

}  // namespace

std::string head_of(const std::string& path, size_t n) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot be opened");
  std::string s(n, '\0');
  in.read(s.data(), std::streamsize(n));
  s.resize(size_t(in.gcount()));
  return s;
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot be opened");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void require_text(const std::string& path, const std::string& head, const char* format) {
  const size_t nul = head.find('\0');
  if (nul == std::string::npos) return;
  if (head.find_first_not_of('\0') == std::string::npos)
    throw InputError(path + ": the file starts with " + std::to_string(head.size()) +
                     " zero bytes, not " + format + " data (a sparse or unwritten file?)");
  throw InputError(path + ": binary data (a NUL byte at byte " + std::to_string(nul) + ") in what should be a text " +
                   format + " file, so no vertices can be read");
}

MeshArrays read_with_openmesh(const std::string& path, const std::string& ext, const Expected& expected) {
  ArrayImporter importer;
  IO::Options opt = IO::Options::FaceTexCoord;
  bool ok;
  std::string om_errors;
  {
    CaptureOpenMeshErrors capture;
    ok = IO::IOManager().read(path, importer, opt);
    om_errors = capture.text();
  }
  if (!ok)
    throw InputError(path + ": not a readable mesh" + (om_errors.empty() ? "" : " (" + printable(om_errors) + ")"));
  if (!importer.problem.empty()) throw InputError(path + ": " + importer.problem);
  if (importer.points.empty()) throw InputError(path + ": the file has no vertices");
  if (expected.vertices >= 0 && int64_t(importer.n_vertices()) != expected.vertices)
    throw InputError(path + ": the header says " + std::to_string(expected.vertices) + " vertices, " +
                     std::to_string(importer.n_vertices()) + " could be read");
  if (expected.faces >= 0 && int64_t(importer.n_faces()) != expected.faces)
    throw InputError(path + ": the file has " + std::to_string(expected.faces) + " faces, " +
                     std::to_string(importer.n_faces()) + " could be read" +
                     (ext == ".stl" ? " (OpenMesh's STL reader drops triangles whose corners coincide)" : ""));
  MeshArrays mesh;
  const Eigen::Index n = Eigen::Index(importer.points.size() / 3);
  mesh.V = Eigen::Map<const RowMatrixXd>(importer.points.data(), n, 3);
  mesh.face_indices = std::move(importer.face_indices);
  mesh.face_offsets = std::move(importer.face_offsets);
  if (importer.faces_with_uv == mesh.n_faces() && mesh.n_faces() > 0) mesh.uvs = std::move(importer.uvs);
  return mesh;
}

}  // namespace facetensor::mesh_reading
