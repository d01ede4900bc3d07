#include "facetensor/io/write_mesh.h"

#include <charconv>
#include <cstdio>
#include <cstring>
#include <memory>
#include <unordered_map>

#include "facetensor/core/errors.h"

namespace facetensor {
namespace {

// Written to a temporary beside the target and renamed into place on close, so that a reader never
// sees half a file (and a failed write leaves the old one).
struct File {
  explicit File(const std::string& path) : path(path), temp(path + ".tmp"), f(std::fopen(temp.c_str(), "wb")) {
    if (!f) throw FileError(path, std::string("cannot open for writing: ") + std::strerror(errno));
  }
  ~File() {
    if (!f) return;
    std::fclose(f);
    std::remove(temp.c_str());
  }
  void write(const void* data, size_t bytes) {
    if (bytes && std::fwrite(data, 1, bytes, f) != bytes)
      throw FileError(path, std::string("write failed: ") + std::strerror(errno));
  }
  void close() {
    const int rc = std::fclose(f);
    f = nullptr;
    if (rc != 0 || std::rename(temp.c_str(), path.c_str()) != 0) {
      const std::string why = std::strerror(errno);
      std::remove(temp.c_str());
      throw FileError(path, "write failed: " + why);
    }
  }
  std::string path, temp;
  std::FILE* f;
};

// Appends text to a buffer; far faster than iostreams for 100k-line files.
struct Text {
  std::string s;
  void put(const char* c) { s += c; }
  void put(float x) {
    char b[32];
    auto r = std::to_chars(b, b + sizeof b, x);
    s.append(b, r.ptr);
  }
  void put(int64_t x) {
    char b[24];
    auto r = std::to_chars(b, b + sizeof b, x);
    s.append(b, r.ptr);
  }
};

}  // namespace

namespace {

bool one_line(const std::string& s) { return s.find_first_of("\r\n") == std::string::npos; }

void check_materials(const std::string& path, const MeshArrays& mesh, const ObjMaterials& materials) {
  if (!one_line(materials.mtllib)) throw InputError(path + ": the mtllib name must be one line");
  for (const auto& name : materials.names)
    if (name.empty() || !one_line(name)) throw InputError(path + ": material names must be one line, not empty");
  if (materials.face_material.empty()) return;
  if (int64_t(materials.face_material.size()) != mesh.n_faces())
    throw InputError(path + ": " + std::to_string(materials.face_material.size()) + " face materials for " +
                     std::to_string(mesh.n_faces()) + " faces");
  for (int32_t m : materials.face_material)
    if (m < 0 || size_t(m) >= materials.names.size())
      throw InputError(path + ": face material " + std::to_string(m) + " is not one of the " +
                       std::to_string(materials.names.size()) + " material names");
}

void put_vertices(Text& t, const MeshArrays& mesh) {
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    t.put("v ");
    t.put(float(mesh.V(i, 0)));
    t.put(" ");
    t.put(float(mesh.V(i, 1)));
    t.put(" ");
    t.put(float(mesh.V(i, 2)));
    t.put("\n");
  }
}

// One `vt` per distinct UV pair (corners on the same vertex mostly share one); returns each
// corner's 1-based `vt` index (empty without UVs).
std::vector<int64_t> put_uvs(Text& t, const MeshArrays& mesh) {
  std::vector<int64_t> uv_index;
  if (mesh.uvs.empty()) return uv_index;
  std::unordered_map<uint64_t, int64_t> seen;
  uv_index.resize(mesh.face_indices.size());
  for (size_t k = 0; k < mesh.face_indices.size(); ++k) {
    uint32_t a, b;
    std::memcpy(&a, &mesh.uvs[2 * k], 4);
    std::memcpy(&b, &mesh.uvs[2 * k + 1], 4);
    auto [it, fresh] = seen.emplace((uint64_t(a) << 32) | b, int64_t(seen.size()) + 1);
    if (fresh) {
      t.put("vt ");
      t.put(mesh.uvs[2 * k]);
      t.put(" ");
      t.put(mesh.uvs[2 * k + 1]);
      t.put("\n");
    }
    uv_index[k] = it->second;
  }
  return uv_index;
}

void put_face(Text& t, const MeshArrays& mesh, const std::vector<int64_t>& uv_index, int64_t f) {
  t.put("f");
  for (int32_t k = mesh.face_offsets[f]; k < mesh.face_offsets[f + 1]; ++k) {
    t.put(" ");
    t.put(int64_t(mesh.face_indices[k]) + 1);
    if (!uv_index.empty()) {
      t.put("/");
      t.put(uv_index[k]);
    }
  }
  t.put("\n");
}

}  // namespace

void write_obj(const std::string& path, const MeshArrays& mesh, const ObjMaterials& materials) {
  validate_mesh(mesh, path);
  check_materials(path, mesh, materials);
  Text t;
  t.s.reserve(size_t(mesh.V.rows()) * 32 + mesh.face_indices.size() * 16);
  t.put("# written by facetensor\n");
  if (!materials.mtllib.empty()) {
    t.put("mtllib ");
    t.put(materials.mtllib.c_str());
    t.put("\n");
  }
  put_vertices(t, mesh);
  const std::vector<int64_t> uv_index = put_uvs(t, mesh);
  if (materials.face_material.empty()) {
    for (int64_t f = 0; f < mesh.n_faces(); ++f) put_face(t, mesh, uv_index, f);
  } else {
    // Material by material, in the order of their names, each face once, in mesh order within one.
    for (size_t m = 0; m < materials.names.size(); ++m) {
      bool named = false;
      for (int64_t f = 0; f < mesh.n_faces(); ++f) {
        if (materials.face_material[size_t(f)] != int32_t(m)) continue;
        if (!named) {
          t.put("usemtl ");
          t.put(materials.names[m].c_str());
          t.put("\n");
          named = true;
        }
        put_face(t, mesh, uv_index, f);
      }
    }
  }
  File file(path);
  file.write(t.s.data(), t.s.size());
  file.close();
}

void write_ply(const std::string& path, const MeshArrays& mesh) {
  validate_mesh(mesh, path);
  std::string header = "ply\nformat binary_little_endian 1.0\ncomment written by facetensor\n";
  header += "element vertex " + std::to_string(mesh.V.rows()) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  header += "element face " + std::to_string(mesh.n_faces()) + "\n";
  header += "property list uchar int vertex_indices\nend_header\n";
  std::vector<float> xyz(size_t(mesh.V.size()));
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i)
    for (int c = 0; c < 3; ++c) xyz[size_t(i) * 3 + c] = float(mesh.V(i, c));
  std::string faces;
  faces.reserve(size_t(mesh.n_faces()) + mesh.face_indices.size() * 4);
  for (int64_t f = 0; f < mesh.n_faces(); ++f) {
    const int32_t b = mesh.face_offsets[f], e = mesh.face_offsets[f + 1];
    if (e - b > 255) throw InputError(path + ": PLY face lists hold at most 255 corners");
    faces.push_back(char(uint8_t(e - b)));
    faces.append(reinterpret_cast<const char*>(&mesh.face_indices[b]), size_t(e - b) * 4);
  }
  static_assert(sizeof(float) == 4 && sizeof(int32_t) == 4);
  File file(path);
  file.write(header.data(), header.size());
  file.write(xyz.data(), xyz.size() * 4);
  file.write(faces.data(), faces.size());
  file.close();
}

}  // namespace facetensor
