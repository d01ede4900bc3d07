// read_mesh: the dispatch by extension. Each format's reader is its own file (read_obj.cpp,
// read_off.cpp, read_ply.cpp, read_stl.cpp, read_vrml.cpp); what they share is read_common.h.
#include "facetensor/io/read_mesh.h"

#include <cctype>
#include <filesystem>

#include "facetensor/core/errors.h"
#include "facetensor/io/read_vrml.h"
#include "read_common.h"

namespace facetensor {
namespace {

// The readers by extension (lower case), in the order the messages and mesh_extensions() list them.
// sized: the file's size is checked here (> 0) and the result validated; VRML does both itself.
struct MeshFormat {
  const char* extension;
  MeshArrays (*read)(const std::string& path, uintmax_t size);
  bool sized;
};

MeshArrays read_vrml_file(const std::string& path, uintmax_t) { return read_vrml(path); }

constexpr MeshFormat kFormats[] = {
    {".obj", mesh_reading::read_obj, true},  {".ply", mesh_reading::read_ply, true},
    {".off", mesh_reading::read_off, true},  {".stl", mesh_reading::read_stl, true},
    {".wrl", read_vrml_file, false},         {".vrml", read_vrml_file, false},
};

std::string readable_list() {
  std::string s;
  for (const MeshFormat& f : kFormats) s += (s.empty() ? "" : ", ") + std::string(f.extension);
  return s;
}

MeshArrays read_mesh_file(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) throw FileError(path, "no such file", true);
  if (fs::is_directory(path, ec)) throw FileError(path, "is a folder, not a mesh file");
  std::string ext = fs::path(path).extension().string();
  for (auto& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  const MeshFormat* format = nullptr;
  for (const MeshFormat& f : kFormats)
    if (ext == f.extension) format = &f;
  if (!format) throw InputError(path + ": unsupported mesh format '" + ext + "' (readable: " + readable_list() + ")");
  if (!format->sized) return format->read(path, 0);

  const uintmax_t size = fs::file_size(path, ec);
  if (ec) throw FileError(path, "cannot be read (" + ec.message() + ")");
  if (size == 0) throw InputError(path + ": the file is empty (no vertices, no faces)");
  MeshArrays mesh = format->read(path, size);
  validate_mesh(mesh, path);
  return mesh;
}

}  // namespace

std::vector<std::string> mesh_extensions() {
  std::vector<std::string> out;
  for (const MeshFormat& f : kFormats) out.emplace_back(f.extension);
  return out;
}

MeshArrays read_mesh(const std::string& path) {
  // Memory is bounded by the file's size, but a large file can still need more than there is:
  // say which file, rather than let a bare std::bad_alloc out.
  try {
    return read_mesh_file(path);
  } catch (const std::bad_alloc&) {
    throw FileError(path, "cannot be read: not enough memory for its contents");
  } catch (const std::length_error&) {
    throw FileError(path, "cannot be read: not enough memory for its contents");
  }
}

}  // namespace facetensor
