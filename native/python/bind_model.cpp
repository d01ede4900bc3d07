// model: PCA, mLDA, the two-class and multi-class discriminants, HOSVD and the tensor expression model.
#include "arrays.h"
#include "facetensor/model/discriminant_directions.h"
#include "facetensor/model/hosvd.h"
#include "facetensor/model/mlda.h"
#include "facetensor/model/pca.h"
#include "facetensor/model/tensor_expression_model.h"
#include "facetensor/model/two_class_direction.h"

namespace facetensor::python {

namespace {

// A dense tensor's data as a numpy view of its dims.
py::array_t<double> tensor_view(const DenseTensor& t, py::handle owner) {
  return view<double>(t.data.data(), std::vector<py::ssize_t>(t.dims.begin(), t.dims.end()), owner);
}

DenseTensor tensor_from(const Array<double>& a) {
  DenseTensor t;
  for (py::ssize_t k = 0; k < a.ndim(); ++k) t.dims.push_back(a.shape(k));
  t.data = Eigen::Map<const Eigen::VectorXd>(a.data(), a.size());
  return t;
}

// What the discriminant reuses of a given PCA of the same samples (as the fit of its own would
// have): mean, scores, and the sample weights, or, without them (the covariance route), all the
// components in double precision.
PCA shared_part(const PCA& p) {
  PCA out;
  out.mean = p.mean;
  out.scores = p.scores;
  out.sample_weights = p.sample_weights;
  if (p.sample_weights.cols() != p.scores.cols()) {
    if (p.components.rows() == p.scores.cols())
      out.components = p.components;
    else if (p.components_float.rows() == p.scores.cols())
      out.components = p.components_float.cast<double>();
  }
  return out;
}

template <typename T>
PCA pca_of(const Array<T>& X, const PCAOptions& options) {
  const auto view = matrix_view(X, "X");
  py::gil_scoped_release nogil;
  return fit_pca<T>(view, options);
}

template <typename T>
TwoClassDirection two_class_of(const Array<T>& X, const Array<int>& labels, Eigen::Index max_modes) {
  const auto view = matrix_view(X, "X");
  const auto lab = to_labels(labels);
  py::gil_scoped_release nogil;
  return fit_two_class_direction<T>(view, lab, max_modes);
}

template <typename T>
DiscriminantDirections discriminant_of(const Array<T>& X, const Array<int>& labels, int g, const PCA* pca) {
  const auto view = matrix_view(X, "X");
  const auto lab = to_labels(labels);
  const PCA given = pca ? shared_part(*pca) : PCA{};
  py::gil_scoped_release nogil;
  return fit_discriminant_directions<T>(view, lab, g, pca ? &given : nullptr);
}

}  // namespace

void bind_model(py::module_& m) {
  py::class_<PCAOptions>(m, "PCAOptions")
      .def(py::init<>())
      .def_readwrite("max_modes", &PCAOptions::max_modes, "at most this many modes (negative: no limit)")
      .def_readwrite("rel_tol", &PCAOptions::rel_tol, "only modes with variance > rel_tol x the largest")
      .def_readwrite("component_energy", &PCAOptions::component_energy,
                     "components for the leading modes holding this fraction of the variance")
      .def_readwrite("float_components", &PCAOptions::float_components, "store the components as float32");

  py::class_<PCA>(m, "PCA", "PCA of the rows of X; give it to discriminant_directions(pca=...) for the same X.")
      .def_readonly("mean", &PCA::mean)
      .def_readonly("variances", &PCA::variances, "m, descending")
      .def_readonly("scores", &PCA::scores, "N x m")
      .def_property_readonly(
          "components",
          [](py::object self) -> py::object {
            const PCA& p = self.cast<const PCA&>();
            if (p.components_float.rows() > 0 || p.components.rows() == 0)
              return view<float>(p.components_float.data(), {p.components_float.rows(), p.components_float.cols()}, self);
            return view<double>(p.components.data(), {p.components.rows(), p.components.cols()}, self);
          },
          "k x d, orthonormal rows (float32 with float_components)")
      .def_readonly("sample_weights", &PCA::sample_weights, "N x m on the Gram route, else 0 x 0")
      .def_readonly("total_variance", &PCA::total_variance);
  // float32 data is read in place (no float64 copy of the whole data set); anything else is converted.
  m.def("pca", &pca_of<float>, py::arg("X").noconvert(), py::arg_v("options", PCAOptions(), "PCAOptions()"));
  m.def("pca", &pca_of<double>, py::arg("X"), py::arg_v("options", PCAOptions(), "PCAOptions()"), "PCA of the rows of X.");

  py::class_<DiscriminantDirections>(m, "DiscriminantDirections")
      .def_readonly("mean", &DiscriminantDirections::mean)
      .def_readonly("directions", &DiscriminantDirections::directions, "k x d, unit, most discriminant first")
      .def_readonly("eigenvalues", &DiscriminantDirections::eigenvalues)
      .def_readonly("class_means", &DiscriminantDirections::class_means, "g x k, along each direction")
      .def_readonly("class_sds", &DiscriminantDirections::class_sds, "g x k")
      .def_readonly("n_modes", &DiscriminantDirections::n_modes)
      .def_readonly("n_raised", &DiscriminantDirections::n_raised);
  m.def("discriminant_directions", &discriminant_of<float>, py::arg("X").noconvert(), py::arg("labels"),
        py::arg("n_classes"), py::arg("pca") = nullptr);
  m.def("discriminant_directions", &discriminant_of<double>, py::arg("X"), py::arg("labels"), py::arg("n_classes"),
        py::arg("pca") = nullptr,
        "Multi-class PCA + mLDA. pca: a PCA of these same samples, to reuse instead of computing one.");

  py::class_<MLDA>(m, "MLDA")
      .def_readonly("directions", &MLDA::directions, "k x p")
      .def_readonly("eigenvalues", &MLDA::eigenvalues)
      .def_readonly("within_eigenvalues", &MLDA::within_eigenvalues)
      .def_readonly("class_means", &MLDA::class_means)
      .def_readonly("mean_eigenvalue", &MLDA::mean_eigenvalue)
      .def_readonly("n_raised", &MLDA::n_raised);
  m.def(
      "mlda",
      [](const Array<double>& Y, const Array<int>& labels, int n_classes) {
        const auto view = matrix_view(Y, "Y");
        const auto lab = to_labels(labels);
        py::gil_scoped_release nogil;
        return fit_mlda(view, lab, n_classes);
      },
      py::arg("Y"), py::arg("labels"), py::arg("n_classes"), "Maximum-uncertainty LDA of the rows of Y.");

  py::class_<TwoClassDirection>(m, "TwoClassDirection")
      .def_readonly("mean", &TwoClassDirection::mean)
      .def_readonly("direction", &TwoClassDirection::direction, "unit, from class 0 towards class 1")
      .def_readonly("projections", &TwoClassDirection::projections)
      .def_property_readonly("class_means", [](const TwoClassDirection& t) { return py::make_tuple(t.mean0, t.mean1); })
      .def_property_readonly("class_sds", [](const TwoClassDirection& t) { return py::make_tuple(t.sd0, t.sd1); })
      .def_property_readonly("class_sizes", [](const TwoClassDirection& t) { return py::make_tuple(t.n0, t.n1); })
      .def_readonly("n_modes", &TwoClassDirection::n_modes)
      .def_readonly("n_raised", &TwoClassDirection::n_raised);
  m.def("two_class_direction", &two_class_of<float>, py::arg("X").noconvert(), py::arg("labels"),
        py::arg("max_modes") = -1);
  m.def("two_class_direction", &two_class_of<double>, py::arg("X"), py::arg("labels"), py::arg("max_modes") = -1,
        "PCA + mLDA most discriminant direction between labels 0 and 1.");

  py::class_<HOSVD>(m, "HOSVD")
      .def_property_readonly(
          "factors",
          [](py::object self) {
            py::list out;
            for (const auto& f : self.cast<const HOSVD&>().factors) out.append(py::cast(f, py::return_value_policy::reference_internal, self));
            return out;
          },
          "U_k: dims[k] x rank_k, orthonormal columns")
      .def_property_readonly(
          "mode_energies",
          [](py::object self) {
            py::list out;
            for (const auto& e : self.cast<const HOSVD&>().mode_energies)
              out.append(py::cast(e, py::return_value_policy::reference_internal, self));
            return out;
          },
          "all eigenvalues of each mode's Gram, descending")
      .def_property_readonly("core", [](py::object self) { return tensor_view(self.cast<const HOSVD&>().core, self); });
  m.def(
      "hosvd",
      [](const Array<double>& A, const std::vector<Eigen::Index>& ranks, double energy) {
        DenseTensor t = tensor_from(A);
        py::gil_scoped_release nogil;
        return hosvd(t, ranks, energy);
      },
      py::arg("tensor"), py::arg("ranks"), py::arg("energy") = 1.0, "N-mode SVD.");

  py::class_<TensorExpressionOptions>(m, "TensorExpressionOptions")
      .def(py::init<>())
      .def_readwrite("ranks", &TensorExpressionOptions::ranks, "one per factor mode; negative keeps the whole mode")
      .def_readwrite("energy", &TensorExpressionOptions::energy)
      .def_readwrite("pairs", &TensorExpressionOptions::pairs, "(a, b) class pairs to learn a direction for");
  py::class_<PairDirection>(m, "PairDirection")
      .def_readonly("a", &PairDirection::a)
      .def_readonly("b", &PairDirection::b)
      .def_readonly("w", &PairDirection::w, "unit direction in score space, from a towards b")
      .def_readonly("mean_a", &PairDirection::mean_a)
      .def_readonly("mean_b", &PairDirection::mean_b)
      .def_readonly("sd_a", &PairDirection::sd_a)
      .def_readonly("sd_b", &PairDirection::sd_b)
      .def_readonly("n_a", &PairDirection::n_a)
      .def_readonly("n_b", &PairDirection::n_b)
      .def_readonly("n_modes", &PairDirection::n_modes)
      .def_readonly("n_raised", &PairDirection::n_raised);
  py::class_<TensorExpressionModel>(m, "TensorExpressionModel")
      .def_readonly("hosvd", &TensorExpressionModel::hosvd, "factor modes, then the score mode (identity)")
      .def_readonly("relative_error", &TensorExpressionModel::relative_error)
      .def_readonly("feature_cell_means", &TensorExpressionModel::feature_cell_means, "(cells of modes 1..) x r")
      .def_readonly("pairs", &TensorExpressionModel::pairs, "a PairDirection per requested pair");
  m.def(
      "tensor_expression_model",
      [](const Array<double>& scores, const Array<int>& cells, const std::vector<Eigen::Index>& dims,
         const TensorExpressionOptions& options) {
        const auto Y = matrix_view(scores, "scores");
        if (cells.ndim() != 2 || cells.shape(0) != py::ssize_t(dims.size()) || cells.shape(1) != Y.rows())
          throw InputError("cells must be (number of factor modes) x (number of faces)");
        std::vector<std::vector<int>> c(dims.size());
        for (size_t k = 0; k < dims.size(); ++k)
          c[k].assign(cells.data() + k * Y.rows(), cells.data() + (k + 1) * Y.rows());
        py::gil_scoped_release nogil;
        return fit_tensor_expression_model(Y, c, dims, options);
      },
      py::arg("scores"), py::arg("cells"), py::arg("dims"), py::arg("options"),
      "Tensor expression model on PCA scores (mode 0 subjects, mode 1 classes).");
}

}  // namespace facetensor::python
