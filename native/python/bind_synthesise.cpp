// synthesise: walks along a direction, thin-plate splines and deformation transfer.
#include "arrays.h"
#include "facetensor/synthesise/deformation_transfer.h"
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
}

}  // namespace facetensor::python
