// synthesise: walks along a direction, thin-plate splines, deformation transfer and surface bindings.
#include "arrays.h"
#include "facetensor/synthesise/deformation_transfer.h"
#include "facetensor/synthesise/surface_binding.h"
#include "facetensor/synthesise/thin_plate_spline.h"
#include "facetensor/synthesise/walk.h"

namespace facetensor::python {

void bind_synthesise(py::module_& m) {
  m.def(
      "walk",
      [](const Array<float>& base, const Array<float>& direction, const Array<double>& ts) {
        const Eigen::Map<const Eigen::VectorXf> b(base.data(), base.size()), d(direction.data(), direction.size());
        const Eigen::Map<const Eigen::VectorXd> t(ts.data(), ts.size());
        RowMatrixXf out = walk(b, d, t);
        const py::ssize_t r = out.rows(), c = out.cols();
        return give<float>(std::move(out), {r, c});
      },
      py::arg("base"), py::arg("direction"), py::arg("ts"), "base + t * direction for every t: k x d float32.");

  py::class_<ThinPlateSpline>(m, "ThinPlateSpline", "3D thin-plate spline from landmarks to query points, prepared once.")
      .def(py::init([](const Array<double>& controls, const Array<double>& queries, double regularisation) {
             const auto c = matrix_view(controls, "controls");
             const auto q = matrix_view(queries, "queries");
             py::gil_scoped_release nogil;
             return fit_thin_plate_spline(c, q, regularisation);
           }),
           py::arg("controls"), py::arg("queries"), py::arg("regularisation") = 0.0)
      .def_readonly("condition", &ThinPlateSpline::condition)
      .def_property_readonly("n_landmarks", [](const ThinPlateSpline& t) { return t.weights.cols(); })
      .def(
          "apply",
          [](const ThinPlateSpline& t, const Array<double>& values, double scale) {
            RowMatrixXf out = apply_thin_plate_spline(t, matrix_view(values, "values"), scale);
            const py::ssize_t r = out.rows();
            return give<float>(std::move(out), {r, 3});
          },
          py::arg("values"), py::arg("scale") = 1.0, "The field at the queries (n x 3 float32) for L x 3 values.");

  py::class_<DeformationTransfer>(m, "DeformationTransfer",
                                  "Deformation transfer onto one target (Sumner & Popovic 2004), prepared once.")
      .def(py::init([](const Array<double>& target, const Array<int>& triangles) {
             const auto t = matrix_view(target, "target");
             const auto tri = triangle_view(triangles);
             py::gil_scoped_release nogil;
             return prepare_deformation_transfer(t, tri);
           }),
           py::arg("target"), py::arg("triangles"))
      .def_readonly("n_degenerate", &DeformationTransfer::n_degenerate)
      .def(
          "apply",
          [](const DeformationTransfer& d, const Array<double>& s0, const Array<double>& s1) {
            const auto a = matrix_view(s0, "source_neutral");
            const auto b = matrix_view(s1, "source_expression");
            RowMatrixXd out;
            {
              py::gil_scoped_release nogil;
              out = apply_deformation_transfer(d, a, b);
            }
            return give(std::move(out));
          },
          py::arg("source_neutral"), py::arg("source_expression"),
          "The target's displacement (n x 3) reproducing the source's change.");
  py::class_<SurfaceBindingOptions>(m, "SurfaceBindingOptions", "How bind_to_surface chooses each point's triangle.")
      .def(py::init<>())
      .def_readwrite("neighbours", &SurfaceBindingOptions::neighbours,
                     "surface vertices whose triangles are searched per point")
      .def_readwrite("max_normal_angle_degrees", &SurfaceBindingOptions::max_normal_angle_degrees,
                     "a candidate triangle's normal within this of the point's own is preferred")
      .def_readwrite("region_rings", &SurfaceBindingOptions::region_rings,
                     "rings of the point's own mesh voting for its region")
      .def_readwrite("trust_distance", &SurfaceBindingOptions::trust_distance,
                     "a point this close to its nearest triangle keeps that triangle's region")
      .def_readwrite("contact_distance", &SurfaceBindingOptions::contact_distance,
                     "a point whose opposite side is at most this much farther than its nearest triangle may "
                     "take its side from its own mesh")
      .def_readwrite("side_reach", &SurfaceBindingOptions::side_reach,
                     "how far along its own mesh such a point looks for a point whose side is clear (0: off)")
      .def_readwrite("near_distance", &SurfaceBindingOptions::near_distance, "weight 1 up to this distance")
      .def_readwrite("far_distance", &SurfaceBindingOptions::far_distance, "weight 0 from this distance")
      .def_readwrite("still_piece_fraction", &SurfaceBindingOptions::still_piece_fraction,
                     "a piece of the points' mesh with fewer of its points near the surface stays still (0: off)")
      .def_readwrite("threads", &SurfaceBindingOptions::threads, "0: all this process may use");

  py::class_<SurfaceBinding>(m, "SurfaceBinding", "Each point's triangle, barycentric coordinates, offset and weight.")
      .def_property_readonly("triangles", vector_property(&SurfaceBinding::triangle), "q, into the surface's triangles")
      .def_readonly("barycentric", &SurfaceBinding::barycentric, "q x 3")
      .def_readonly("offset", &SurfaceBinding::offset, "q, signed distance along the bound triangle's normal")
      .def_readonly("distance", &SurfaceBinding::distance, "q, to the bound surface point")
      .def_readonly("weight", &SurfaceBinding::weight, "q, in [0, 1]")
      .def_property_readonly("region", vector_property(&SurfaceBinding::region), "q, each point's region label")
      .def_property_readonly(
          "normal_compatible", [](const SurfaceBinding& b) { return bool_array(b.normal_compatible); },
          "q, the bound triangle passed the normal rule")
      .def_readonly("n_region_constrained", &SurfaceBinding::n_region_constrained,
                    "points whose nearest triangle was in the region opposite their own")
      .def_readonly("n_ambiguous", &SurfaceBinding::n_ambiguous,
                    "points with both sides of a seam within contact_distance (their side from their own mesh)")
      .def_readonly("n_side_from_mesh", &SurfaceBinding::n_side_from_mesh,
                    "of them, those whose mesh gave the other side than their nearest triangle")
      .def_readonly("n_still_pieces", &SurfaceBinding::n_still_pieces, "pieces of the points' mesh left still");

  m.def(
      "bind_to_surface",
      [](const SurfaceIndex& surface, const Array<double>& points, const Array<int>& point_triangles,
         const Array<int>& vertex_region, const Array<int>& opposite, const SurfaceBindingOptions& options) {
        const auto p = vertex_view(points, "points");
        const auto t = triangle_view(point_triangles);
        const std::vector<int32_t> labels = to_labels(vertex_region), opp = to_labels(opposite);
        py::gil_scoped_release nogil;
        return bind_to_surface(surface, p, t, labels, opp, options);
      },
      py::arg("surface"), py::arg("points"), py::arg("point_triangles"), py::arg("vertex_region"),
      py::arg("opposite"), py::arg("options") = SurfaceBindingOptions(),
      "Bind every point (a mesh of any topology, with its triangles) to the surface: triangle, barycentric "
      "coordinates, offset and weight; points never bind to the region opposite their own.");

  m.def(
      "seam_regions",
      [](const Array<double>& vertices, const Array<int>& triangles, const Array<int>& openings,
         const Array<double>& radii, double corner_margin) {
        const auto v = vertex_view(vertices, "vertices");
        const auto t = triangle_view(triangles);
        const auto o = matrix_view(openings, "openings");
        const auto r = vector_view(radii, "radii");
        if (o.cols() != 5) throw InputError("openings must be k x 5 (corner_a, corner_b, upper_hint, upper, lower)");
        if (r.size() != o.rows()) throw InputError("radii must hold one radius per opening");
        std::vector<SeamOpening> ops(static_cast<size_t>(o.rows()));
        for (Eigen::Index k = 0; k < o.rows(); ++k)
          ops[size_t(k)] = {o(k, 0), o(k, 1), o(k, 2), o(k, 3), o(k, 4), r(k)};
        std::vector<int32_t> labels;
        {
          py::gil_scoped_release nogil;
          labels = seam_regions(v, t, ops, corner_margin);
        }
        const py::ssize_t size = py::ssize_t(labels.size());
        return give<int32_t>(std::move(labels), {size});
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("openings"), py::arg("radii"),
      py::arg("corner_margin") = 0.04,
      "(n,) int32 labels of the vertices around each opening (a boundary loop), measured along the surface: "
      "openings k x 5 (corner_a, corner_b, upper_hint vertices; upper and lower labels), radii k; the "
      "corner_margin fraction of each rim at either corner stays 0.");

  m.def(
      "transfer_through_binding",
      [](const Array<int>& corners, const Array<double>& barycentric, const Array<double>& weight,
         const Array<float>& displacements, const Array<double>& linear) {
        const auto c = matrix_view(corners, "corners");
        const auto b = matrix_view(barycentric, "barycentric");
        const auto w = vector_view(weight, "weight");
        const auto d = matrix_view(displacements, "displacements");
        const auto l = matrix_view(linear, "linear");
        if (c.cols() != 3) throw InputError("corners must be q x 3");
        if (l.rows() != 3 || l.cols() != 3) throw InputError("linear must be 3 x 3");
        const Eigen::Matrix3d L = l;
        RowMatrixXf out;
        {
          py::gil_scoped_release nogil;
          out = transfer_through_binding(c, b, w, d, L);
        }
        const py::ssize_t r = out.rows(), cols = out.cols();
        return give<float>(std::move(out), {r, cols});
      },
      py::arg("corners"), py::arg("barycentric"), py::arg("weight"), py::arg("displacements"), py::arg("linear"),
      "K x 3q float32: linear x weight x the barycentric mix of each point's corner displacements "
      "(K x 3n float32; corners at or beyond n count as still).");
}

}  // namespace facetensor::python
