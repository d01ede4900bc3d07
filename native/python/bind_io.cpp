// io: mesh files in and out, as Blender lays a mesh out (positions, face corners, face offsets, UVs).
#include "arrays.h"
#include "facetensor/io/read_mesh.h"
#include "facetensor/io/write_mesh.h"

namespace facetensor::python {

namespace {

MeshArrays mesh_from_arrays(const Array<double>& V, const Array<int32_t>& idx, const Array<int32_t>& off,
                            const float* uvs, py::ssize_t n_uvs) {
  if (V.ndim() != 2 || V.shape(1) != 3) throw InputError("vertices must be an n x 3 array");
  MeshArrays m;
  m.V = Eigen::Map<const RowMatrixXd>(V.data(), V.shape(0), 3);
  m.face_indices.assign(idx.data(), idx.data() + idx.size());
  m.face_offsets.assign(off.data(), off.data() + off.size());
  m.uvs.assign(uvs, uvs + n_uvs);
  return m;
}

}  // namespace

void bind_io(py::module_& m) {
  m.def(
      "read_mesh",
      [](const std::string& path, bool triangulated) {
        MeshArrays mesh;
        {
          py::gil_scoped_release nogil;
          try {
            mesh = read_mesh(path);
          } catch (const InputError& e) {  // malformed content: the file is at fault
            if (!e.path.empty()) throw;
            throw InputError(e.what(), path);
          }
          if (triangulated) {
            std::vector<float> colors = std::move(mesh.colors);  // per vertex: unchanged by triangulation
            mesh = triangulate(mesh);
            mesh.colors = std::move(colors);
          }
        }
        const py::ssize_t k = py::ssize_t(mesh.face_indices.size()), f = py::ssize_t(mesh.face_offsets.size());
        const py::ssize_t nuv = py::ssize_t(mesh.uvs.size() / 2), nc = py::ssize_t(mesh.colors.size() / 3);
        return py::make_tuple(give(std::move(mesh.V)), give<int32_t>(std::move(mesh.face_indices), {k}),
                              give<int32_t>(std::move(mesh.face_offsets), {f}),
                              give<float>(std::move(mesh.uvs), {nuv, 2}), give<float>(std::move(mesh.colors), {nc, 3}));
      },
      py::arg("path"), py::arg("triangulate") = false,
      "Read an OBJ, PLY, OFF, STL or VRML 2.0 (.wrl) file: (vertices n x 3 float64, face corner indices int32, "
      "face offsets int32, per-corner UVs k x 2 float32 or 0 x 2, per-vertex colours n x 3 float32 or 0 x 3), "
      "in file order.");
  m.def(
      "mesh_extensions",
      [] {
        const std::vector<std::string> ext = mesh_extensions();
        py::tuple out(ext.size());
        for (size_t i = 0; i < ext.size(); ++i) out[i] = py::str(ext[i]);
        return out;
      },
      "The extensions read_mesh reads, lower case with the dot ('.obj', ...): the one list of mesh formats.");
  m.def(
      "write_obj",
      [](const std::string& path, const Array<double>& V, const Array<int32_t>& idx, const Array<int32_t>& off,
         const Array<float>& uvs, const std::string& mtllib, const std::vector<std::string>& materials,
         const Array<int32_t>& face_materials) {
        const MeshArrays mesh = mesh_from_arrays(V, idx, off, uvs.data(), uvs.size());
        const ObjMaterials m{mtllib, materials,
                             std::vector<int32_t>(face_materials.data(), face_materials.data() + face_materials.size())};
        py::gil_scoped_release nogil;
        write_obj(path, mesh, m);
      },
      py::arg("path"), py::arg("vertices"), py::arg("face_indices"), py::arg("face_offsets"), py::arg("uvs"),
      py::arg("mtllib") = std::string(), py::arg("materials") = std::vector<std::string>(),
      py::arg_v("face_materials", py::array_t<int32_t>(0), "[]"),
      "An OBJ (atomically); with `mtllib` its `mtllib` line, with `face_materials` (per face, an index into "
      "`materials`) the faces material by material, each after its `usemtl` line.");
  m.def(
      "write_ply",
      [](const std::string& path, const Array<double>& V, const Array<int32_t>& idx, const Array<int32_t>& off) {
        const MeshArrays mesh = mesh_from_arrays(V, idx, off, nullptr, 0);
        py::gil_scoped_release nogil;
        write_ply(path, mesh);
      },
      py::arg("path"), py::arg("vertices"), py::arg("face_indices"), py::arg("face_offsets"));
}

}  // namespace facetensor::python
