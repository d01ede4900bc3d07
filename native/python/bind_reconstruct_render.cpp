// reconstruct: a mesh rendered with a depth buffer, and image points lifted back onto it
// (depth_render.h): the dense-landmark cue for registration.
#include "arrays.h"
#include "facetensor/reconstruct/depth_render.h"

namespace facetensor::python {

void bind_reconstruct_render(py::module_& m) {
  py::class_<DepthRenderOptions>(m, "DepthRenderOptions")
      .def(py::init<>())
      .def_readwrite("width", &DepthRenderOptions::width)
      .def_readwrite("height", &DepthRenderOptions::height)
      .def_readwrite("ambient", &DepthRenderOptions::ambient, "shade of a surface at a right angle to the light")
      .def_readwrite("light", &DepthRenderOptions::light, "towards the light, camera axes (right, down, forward)")
      .def_readwrite("albedo", &DepthRenderOptions::albedo, "RGB in [0, 1] without vertex colours")
      .def_readwrite("background", &DepthRenderOptions::background, "RGB in [0, 1]");
  py::class_<DepthRender>(m, "DepthRender", "render_depth's result: image rows top first.")
      .def_readonly("width", &DepthRender::width)
      .def_readonly("height", &DepthRender::height)
      .def_property_readonly("depth", [](py::object self) {
        const auto& r = self.cast<const DepthRender&>();
        return view<float>(r.depth.data(), {r.height, r.width}, self);
      }, "height x width float32 camera depths (R[2] . X), inf where empty")
      .def_property_readonly("triangle", [](py::object self) {
        const auto& r = self.cast<const DepthRender&>();
        return view<std::int32_t>(r.triangle.data(), {r.height, r.width}, self);
      }, "height x width int32: the triangle drawn, or -1")
      .def_property_readonly("image", [](py::object self) {
        const auto& r = self.cast<const DepthRender&>();
        return view<std::uint8_t>(r.image.data(), {r.height, r.width, 3}, self);
      }, "height x width x 3 uint8 RGB");
  m.def(
      "render_depth",
      [](const Array<double>& vertices, const Array<int>& triangles, const Camera& camera,
         const py::object& vertex_colours, const DepthRenderOptions& options) {
        const auto v = vertex_view(vertices);
        const auto t = triangle_view(triangles);
        RowMatrixXd colours(0, 3);
        if (!vertex_colours.is_none()) colours = matrix_view(vertex_colours.cast<Array<double>>(), "vertex_colours");
        py::gil_scoped_release nogil;
        return render_depth(v, t, camera, colours, options);
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("camera"), py::arg("vertex_colours") = py::none(),
      py::arg("options") = DepthRenderOptions(),
      "The mesh z-buffered and shaded through a scaled-orthographic camera (vertex colours n x 3 in [0, 1], or None).");
  py::class_<LiftOptions>(m, "LiftOptions")
      .def(py::init<>())
      .def_readwrite("radius", &LiftOptions::radius, "pixels around a point that must be drawn and smooth")
      .def_readwrite("max_slope", &LiftOptions::max_slope, "largest depth change per unit of image distance");
  m.def(
      "lift_points",
      [](const DepthRender& render, const Array<double>& vertices, const Array<int>& triangles,
         const Camera& camera, const Array<double>& points, const LiftOptions& options) {
        const auto v = vertex_view(vertices);
        const auto t = triangle_view(triangles);
        const auto p = matrix_view(points, "points");
        RowMatrixXd out;
        {
          py::gil_scoped_release nogil;
          out = lift_points(render, v, t, camera, p, options);
        }
        return give(std::move(out));
      },
      py::arg("render"), py::arg("vertices"), py::arg("triangles"), py::arg("camera"), py::arg("points"),
      py::arg("options") = LiftOptions(),
      "Image points (k x 2 pixels) onto the rendered mesh: k x 3, NaN rows off the mesh or at depth discontinuities.");
}

}  // namespace facetensor::python
