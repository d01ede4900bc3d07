// core: Similarity (the one pose type), rotation builders, BLAS threads and the thread policy.
#include "arrays.h"
#include "facetensor/core/blas_threads.h"
#include "facetensor/core/rotation.h"
#include "facetensor/core/similarity.h"
#include "facetensor/core/threads.h"

namespace facetensor::python {

namespace {

Eigen::Matrix3d matrix3(const Array<double>& a, const char* what) {
  if (a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3) throw InputError(std::string(what) + " must be 3 x 3");
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(a.data());
}

Eigen::Vector3d vector3(const Array<double>& a, const char* what) {
  if (a.size() != 3) throw InputError(std::string(what) + " must have 3 values");
  return Eigen::Map<const Eigen::Vector3d>(a.data());
}

py::array_t<double> matrix_array(const Eigen::Matrix3d& R) {
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r = R;
  return give<double>(std::move(r), {3, 3});
}

}  // namespace

void bind_core(py::module_& m) {
  py::class_<Similarity>(m, "Similarity", "A pose x -> s R x + t (R a rotation, s > 0).")
      .def(py::init([](const py::object& R, const py::object& t, double s) {
             Similarity T;
             if (!R.is_none()) T.R = matrix3(R.cast<Array<double>>(), "Similarity: R");
             if (!t.is_none()) T.t = vector3(t.cast<Array<double>>(), "Similarity: t");
             T.s = s;
             check_similarity(T, "Similarity");
             return T;
           }),
           py::arg("R") = py::none(), py::arg("t") = py::none(), py::arg("s") = 1.0,
           "R (3 x 3, default identity), t (3, default 0), s (default 1); checked.")
      .def_readonly("R", &Similarity::R, "3 x 3 rotation (read-only view)")
      .def_readonly("t", &Similarity::t, "translation (3,) (read-only view)")
      .def_readonly("s", &Similarity::s, "scale")
      .def(
          "apply",
          [](const Similarity& T, const Array<double>& X) {
            const auto P = vertex_view(X, "apply: the points");
            RowMatrixXd out;
            {
              py::gil_scoped_release nogil;
              out = apply(T, P);
            }
            return give(std::move(out));
          },
          py::arg("points"), "s R x + t for every row x of points (n x 3): n x 3.")
      .def("inverse", &Similarity::inverse, "The inverse pose: x -> R^T (x - t) / s.")
      .def("compose", &Similarity::compose, py::arg("first"), "This pose after `first`: x -> self(first(x)).")
      .def("__repr__", [](const Similarity& T) {
        return "Similarity(s=" + std::to_string(T.s) + ", t=[" + std::to_string(T.t(0)) + ", " +
               std::to_string(T.t(1)) + ", " + std::to_string(T.t(2)) + "])";
      });

  m.def(
      "axis_angle_rotation",
      [](const Array<double>& axis, double degrees) {
        return matrix_array(axis_angle_rotation(vector3(axis, "axis_angle_rotation: the axis"), degrees));
      },
      py::arg("axis"), py::arg("degrees"), "3 x 3 rotation about axis (any length > 0) by degrees (right-handed).");
  m.def(
      "euler_rotation",
      [](const Array<double>& degrees, const std::string& order) {
        return matrix_array(euler_rotation(vector3(degrees, "euler_rotation: the angles"), order));
      },
      py::arg("degrees"), py::arg("order") = "xyz",
      "Rotations about the fixed x, y, z axes by degrees[0..2], applied in the order of `order` ('xyz': Rz Ry Rx).");
  m.def(
      "quaternion_rotation",
      [](const Array<double>& q) {
        if (q.size() != 4) throw InputError("quaternion_rotation: the quaternion must have 4 values (w, x, y, z)");
        return matrix_array(quaternion_rotation(Eigen::Map<const Eigen::Vector4d>(q.data())));
      },
      py::arg("wxyz"), "3 x 3 rotation of the quaternion (w, x, y, z), normalised first.");
  m.def(
      "axis_aligned_rotations",
      [] {
        py::list out;
        for (const auto& R : axis_aligned_rotations()) out.append(matrix_array(R));
        return out;
      },
      "The 24 rotations mapping the coordinate axes onto themselves, the identity first.");

  m.def("available_threads", &available_threads,
        "The CPUs this process may run on (sched_getaffinity): what threads=0 means.");
  m.def("blas_threads", &blas_threads, "OpenBLAS's thread count (dense and sparse factorisations).");
  m.def(
      "set_blas_threads",
      [](int n) {
        if (n < 1) throw InputError("set_blas_threads: n must be >= 1");
        set_blas_threads(n);
      },
      py::arg("n"), "Sets OpenBLAS's thread count for the whole process (not thread-safe).");
}

}  // namespace facetensor::python
