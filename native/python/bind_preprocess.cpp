// preprocess: cleaning of raw triangle meshes, and of polygon meshes before Blender builds them (clean_mesh.h).
#include "arrays.h"
#include "facetensor/preprocess/clean_mesh.h"

namespace facetensor::python {

namespace {

// One cleaning step: view the arrays, run it without the GIL.
template <typename Step>
CleanedMesh run_step(const Array<double>& vertices, const Array<int>& triangles, Step&& step) {
  const auto v = vertex_view(vertices);
  const auto t = triangle_view(triangles);
  py::gil_scoped_release nogil;
  return step(v, t);
}

}  // namespace

void bind_preprocess(py::module_& m) {
  py::class_<CleanMeshOptions>(m, "CleanMeshOptions", "Which cleaning steps run, and their parameters.")
      .def(py::init<>())
      .def_readwrite("degenerate", &CleanMeshOptions::degenerate)
      .def_readwrite("relative_area", &CleanMeshOptions::relative_area)
      .def_readwrite("spikes", &CleanMeshOptions::spikes)
      .def_readwrite("spike_factor", &CleanMeshOptions::spike_factor)
      .def_readwrite("components", &CleanMeshOptions::components)
      .def_readwrite("min_vertices", &CleanMeshOptions::min_vertices)
      .def_readwrite("min_fraction", &CleanMeshOptions::min_fraction)
      .def_readwrite("holes", &CleanMeshOptions::holes)
      .def_readwrite("max_hole_edges", &CleanMeshOptions::max_hole_edges);

  py::class_<CleanedMesh>(m, "CleanedMesh", "One cleaning step's mesh, its maps back to the input, and its count.")
      .def_readonly("vertices", &CleanedMesh::vertices)
      .def_readonly("triangles", &CleanedMesh::triangles)
      .def_property_readonly("kept_vertex", vector_property(&CleanedMesh::kept_vertex), "new -> old vertex, -1 if added")
      .def_property_readonly("kept_face", vector_property(&CleanedMesh::kept_face), "new -> old triangle, -1 if added")
      .def_readonly("count", &CleanedMesh::count, "what the step removed or filled")
      .def_readonly("removed_vertices", &CleanedMesh::removed_vertices);

  py::class_<CleaningStep>(m, "CleaningStep")
      .def_readonly("name", &CleaningStep::name)
      .def_readonly("count", &CleaningStep::count);

  py::class_<MeshCleaning>(m, "MeshCleaning", "clean_mesh's result.")
      .def_readonly("vertices", &MeshCleaning::vertices)
      .def_readonly("triangles", &MeshCleaning::triangles)
      .def_property_readonly("kept_vertex", vector_property(&MeshCleaning::kept_vertex),
                             "new -> input vertex, -1 for added hole-fill vertices")
      .def_property_readonly("kept_face", vector_property(&MeshCleaning::kept_face), "new -> input triangle, -1 if added")
      .def_property_readonly("vertex_map", vector_property(&MeshCleaning::vertex_map), "input -> new vertex, -1 if removed")
      .def_readonly("steps", &MeshCleaning::steps, "the steps run, in order (name, count)");

  m.def(
      "clean_mesh",
      [](const Array<double>& vertices, const Array<int>& triangles, const CleanMeshOptions& options) {
        const auto v = vertex_view(vertices);
        const auto t = triangle_view(triangles);
        py::gil_scoped_release nogil;
        return clean_mesh(v, t, options);
      },
      py::arg("vertices"), py::arg("triangles"), py::arg_v("options", CleanMeshOptions(), "CleanMeshOptions()"),
      "Clean a triangle mesh: degenerate faces, then spikes, then small components, then small holes (each "
      "step can be switched off in the options).");

  const CleanMeshOptions defaults;
  m.def(
      "remove_degenerate_faces",
      [](const Array<double>& vertices, const Array<int>& triangles, double relative_area) {
        return run_step(vertices, triangles, [&](const auto& v, const auto& t) { return remove_degenerate_faces(v, t, relative_area); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("relative_area") = defaults.relative_area,
      "Drop triangles with a repeated vertex or area below relative_area x mean edge length^2.");
  m.def(
      "remove_small_components",
      [](const Array<double>& vertices, const Array<int>& triangles, int64_t min_vertices, double min_fraction) {
        return run_step(vertices, triangles, [&](const auto& v, const auto& t) {
          return remove_small_components(v, t, min_vertices, min_fraction);
        });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("min_vertices") = defaults.min_vertices,
      py::arg("min_fraction") = defaults.min_fraction,
      "Remove connected components with fewer than min_vertices vertices or min_fraction x the largest's; "
      "unreferenced vertices dropped (count = components removed).");
  m.def(
      "remove_spikes",
      [](const Array<double>& vertices, const Array<int>& triangles, double factor) {
        return run_step(vertices, triangles, [&](const auto& v, const auto& t) { return remove_spikes(v, t, factor); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("factor") = defaults.spike_factor,
      "Remove vertices farther than factor x the median edge spacing from the mean of their 1-ring, with their "
      "triangles (count = spike vertices).");
  m.def(
      "fill_small_holes",
      [](const Array<double>& vertices, const Array<int>& triangles, int max_edges) {
        return run_step(vertices, triangles, [&](const auto& v, const auto& t) { return fill_small_holes(v, t, max_edges); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("max_edges") = defaults.max_hole_edges,
      "Fill boundary loops of at most max_edges edges, except the longest (count = holes filled; kept_vertex "
      "and kept_face -1 for the added ones).");
  py::class_<FaceCleaning>(m, "FaceCleaning", "clean_faces' result: the polygon mesh, its maps back to the input "
                                             "and what was removed.")
      .def_property_readonly("vertices", [](py::object self) {
        const auto& V = self.cast<const FaceCleaning&>().mesh.V;
        return view<double>(V.data(), {V.rows(), 3}, self);
      })
      .def_property_readonly("face_indices", [](py::object self) {
        return view<int32_t>(self.cast<const FaceCleaning&>().mesh.face_indices, self);
      })
      .def_property_readonly("face_offsets", [](py::object self) {
        return view<int32_t>(self.cast<const FaceCleaning&>().mesh.face_offsets, self);
      })
      .def_property_readonly("uvs", [](py::object self) {
        const auto& uvs = self.cast<const FaceCleaning&>().mesh.uvs;
        return view<float>(uvs.data(), {py::ssize_t(uvs.size() / 2), 2}, self);
      }, "k x 2 per corner, or 0 x 2")
      .def_property_readonly("colors", [](py::object self) {
        const auto& colors = self.cast<const FaceCleaning&>().mesh.colors;
        return view<float>(colors.data(), {py::ssize_t(colors.size() / 3), 3}, self);
      }, "n x 3 per vertex, or 0 x 3")
      .def_property_readonly("kept_vertex", vector_property(&FaceCleaning::kept_vertex), "new -> input vertex")
      .def_property_readonly("kept_face", vector_property(&FaceCleaning::kept_face), "new -> input face")
      .def_readonly("degenerate_faces", &FaceCleaning::degenerate_faces, "faces with a repeated vertex or no area")
      .def_readonly("duplicate_faces", &FaceCleaning::duplicate_faces, "faces using an earlier face's vertices")
      .def_readonly("unused_vertices", &FaceCleaning::unused_vertices, "vertices no kept face uses, removed");

  m.def(
      "clean_faces",
      [](const Array<double>& vertices, const Array<int32_t>& face_indices, const Array<int32_t>& face_offsets,
         const Array<float>& uvs, const Array<float>& colors, double relative_area, bool drop_unused_vertices) {
        MeshArrays mesh;
        mesh.V = vertex_view(vertices);
        mesh.face_indices.assign(face_indices.data(), face_indices.data() + face_indices.size());
        mesh.face_offsets.assign(face_offsets.data(), face_offsets.data() + face_offsets.size());
        mesh.uvs.assign(uvs.data(), uvs.data() + uvs.size());
        mesh.colors.assign(colors.data(), colors.data() + colors.size());
        py::gil_scoped_release nogil;
        return clean_faces(mesh, relative_area, drop_unused_vertices);
      },
      py::arg("vertices"), py::arg("face_indices"), py::arg("face_offsets"), py::arg("uvs"), py::arg("colors"),
      py::arg("relative_area") = defaults.relative_area, py::arg("drop_unused_vertices") = true,
      "Remove the polygons Blender refuses or that bound no surface (a repeated vertex, area below relative_area x "
      "mean edge length^2, the same vertices as an earlier face), then unused vertices; UVs (per corner, k x 2 or "
      "0 x 2) and colours (per vertex, n x 3 or 0 x 3) carried along.");
  m.def(
      "boundary_loops",
      [](const Array<int>& triangles, int64_t n_vertices) {
        const auto t = triangle_view(triangles);
        for (Eigen::Index f = 0; f < t.rows(); ++f)
          for (int c = 0; c < 3; ++c)
            if (t(f, c) < 0 || t(f, c) >= n_vertices)
              throw InputError("boundary_loops: triangle " + std::to_string(f) + " has vertex index " +
                               std::to_string(t(f, c)) + ", outside [0, " + std::to_string(n_vertices) + ")");
        std::vector<std::vector<int32_t>> loops;
        {
          py::gil_scoped_release nogil;
          loops = boundary_loops(t, n_vertices);
        }
        py::list out;
        for (auto& l : loops) {
          const py::ssize_t k = py::ssize_t(l.size());
          out.append(give<int32_t>(std::move(l), {k}));
        }
        return out;
      },
      py::arg("triangles"), py::arg("n_vertices"),
      "Boundary loops (edges used by one triangle, in their triangle's direction) as int32 vertex arrays, "
      "longest first.");
}

}  // namespace facetensor::python
