// The Python face of the core: numpy in, numpy out, C++ errors as Python
// exceptions. Inputs of the right dtype and order are read in place; outputs
// hand their buffers to numpy without a copy. Long computations drop the GIL.
#include <numeric>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "facetensor/core/blas_threads.h"
#include "facetensor/core/checks.h"
#include "facetensor/core/errors.h"
#include "facetensor/io/read_mesh.h"
#include "facetensor/io/write_mesh.h"
#include "facetensor/model/mlda.h"
#include "facetensor/model/discriminant_directions.h"
#include "facetensor/model/hosvd.h"
#include "facetensor/model/pca.h"
#include "facetensor/model/tensor_expression_model.h"
#include "facetensor/model/two_class_direction.h"
#include "facetensor/preprocess/clean_mesh.h"
#include "facetensor/register/closest_point.h"
#include "facetensor/register/fit_shape_model.h"
#include "facetensor/register/nearest_neighbours.h"
#include "facetensor/register/nonrigid_icp.h"
#include "facetensor/register/procrustes.h"
#include "facetensor/register/rigid_icp.h"
#include "facetensor/synthesise/deformation_transfer.h"
#include "facetensor/synthesise/thin_plate_spline.h"
#include "facetensor/synthesise/walk.h"

namespace py = pybind11;
using namespace facetensor;

namespace {

template <typename T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

// Moves a container onto the heap and lets numpy own it.
template <typename Scalar, typename Container>
py::array_t<Scalar> give(Container&& c, std::vector<py::ssize_t> shape) {
  auto* heap = new Container(std::move(c));
  py::capsule owner(heap, [](void* p) { delete static_cast<Container*>(p); });
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t s = sizeof(Scalar);
  for (size_t i = shape.size(); i-- > 0;) {
    strides[i] = s;
    s *= shape[i];
  }
  return py::array_t<Scalar>(shape, strides, heap->data(), owner);
}

py::array_t<double> give(RowMatrixXd&& m) {
  const py::ssize_t r = m.rows(), c = m.cols();
  return give<double>(std::move(m), {r, c});
}
py::array_t<double> give(Eigen::VectorXd&& v) {
  const py::ssize_t n = v.size();
  return give<double>(std::move(v), {n});
}

template <typename T, int Flags>
Eigen::Map<const RowMatrix<T>> matrix_view(const py::array_t<T, Flags>& a, const char* what) {
  if (a.ndim() != 2) throw InputError(std::string(what) + " must be 2-D (samples x coordinates), got " +
                                      std::to_string(a.ndim()) + "-D");
  return {a.data(), a.shape(0), a.shape(1)};
}

std::vector<int> to_labels(const py::array_t<int, py::array::c_style | py::array::forcecast>& a) {
  if (a.ndim() != 1) throw InputError("labels must be 1-D");
  return {a.data(), a.data() + a.shape(0)};
}

MeshArrays mesh_from_arrays(const CArray<double>& V, const CArray<int32_t>& idx, const CArray<int32_t>& off,
                            const CArray<float>& uvs) {
  if (V.ndim() != 2 || V.shape(1) != 3) throw InputError("vertices must be an n x 3 array");
  MeshArrays m;
  m.V = Eigen::Map<const RowMatrixXd>(V.data(), V.shape(0), 3);
  m.face_indices.assign(idx.data(), idx.data() + idx.size());
  m.face_offsets.assign(off.data(), off.data() + off.size());
  m.uvs.assign(uvs.data(), uvs.data() + uvs.size());
  return m;
}

CorrespondenceRules rules_from(double reject_distance, double reject_factor, double reject_angle, bool reject_boundary,
                               int neighbours, int threads) {
  CorrespondenceRules r;
  r.reject_distance = reject_distance;
  r.reject_factor = reject_factor;
  r.reject_angle_degrees = reject_angle;
  r.reject_boundary = reject_boundary;
  r.neighbours = neighbours;
  r.threads = threads;
  return r;
}

py::array_t<bool> bool_array(const std::vector<bool>& flags) {
  py::array_t<bool> out(py::ssize_t(flags.size()));
  for (size_t i = 0; i < flags.size(); ++i) out.mutable_at(py::ssize_t(i)) = flags[i];
  return out;
}

// Optional landmarks: template vertex indices (L) and their points (L x 3), both or neither.
std::pair<std::vector<int64_t>, RowMatrixXd> landmarks_from(const py::object& vertices, const py::object& points,
                                                            const std::string& where) {
  std::pair<std::vector<int64_t>, RowMatrixXd> out{{}, RowMatrixXd(0, 3)};
  if (vertices.is_none() != points.is_none())
    throw InputError(where + ": give both landmark_vertices and landmark_points, or neither");
  if (vertices.is_none()) return out;
  const auto idx = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(vertices);
  if (!idx || idx.ndim() != 1) throw InputError(where + ": landmark_vertices must be a 1-D integer array");
  out.first.assign(idx.data(), idx.data() + idx.size());
  const auto pts = CArray<double>::ensure(points);
  if (!pts || pts.ndim() != 2) throw InputError(where + ": landmark_points must be an L x 3 array");
  out.second = matrix_view(pts, "landmark_points");
  return out;
}

// A similarity from optional R (3 x 3), t (3) and s.
Similarity similarity_from(const py::object& R_obj, const py::object& t_obj, double s) {
  Similarity T;
  T.s = s;
  if (!R_obj.is_none()) {
    const auto R = CArray<double>::ensure(R_obj);
    if (!R || R.ndim() != 2 || R.shape(0) != 3 || R.shape(1) != 3) throw InputError("initial_R must be 3 x 3");
    T.R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R.data());
  }
  if (!t_obj.is_none()) {
    const auto t = CArray<double>::ensure(t_obj);
    if (!t || t.size() != 3) throw InputError("initial_t must have 3 values");
    T.t = Eigen::Map<const Eigen::Vector3d>(t.data());
  }
  if (!(T.s > 0) || !std::isfinite(T.s)) throw InputError("the initial scale must be > 0");
  return T;
}

py::dict pca_dict(PCA&& p, bool float_components, bool with_sample_weights) {
  py::dict d;
  d["total_variance"] = p.total_variance;
  d["mean"] = give(std::move(p.mean));
  if (float_components) {
    const py::ssize_t r = p.components_float.rows(), c = p.components_float.cols();
    d["components"] = give<float>(std::move(p.components_float), {r, c});
  } else {
    d["components"] = give(std::move(p.components));
  }
  d["variances"] = give(std::move(p.variances));
  d["scores"] = give(std::move(p.scores));
  if (with_sample_weights) d["sample_weights"] = give(RowMatrixXd(p.sample_weights));
  return d;
}

template <typename T>
py::dict pca_of(const py::array_t<T, py::array::c_style>& X, Eigen::Index max_modes, double component_energy,
                bool float_components, bool sample_weights) {
  const auto view = matrix_view(X, "X");
  PCAOptions options;
  options.max_modes = max_modes;
  options.component_energy = component_energy;
  options.float_components = float_components;
  PCA p;
  {
    py::gil_scoped_release nogil;
    p = fit_pca<T>(view, options);
  }
  return pca_dict(std::move(p), float_components, sample_weights);
}

// A PCA given back from Python (the dict of `pca(..., sample_weights=True)`), for a fit
// of the same samples: mean, scores, and sample_weights or all the components.
PCA pca_from_dict(const py::dict& d) {
  PCA p;
  for (const char* key : {"mean", "scores", "components"})
    if (!d.contains(key)) throw InputError(std::string("the given PCA has no '") + key + "'");
  const auto mean = CArray<double>::ensure(d["mean"]);
  const auto scores = CArray<double>::ensure(d["scores"]);
  if (!mean || !scores || mean.ndim() != 1 || scores.ndim() != 2)
    throw InputError("the given PCA's mean must be 1-D and its scores 2-D");
  p.mean = Eigen::Map<const Eigen::VectorXd>(mean.data(), mean.shape(0));
  p.scores = matrix_view(scores, "the given PCA's scores");
  if (d.contains("sample_weights")) {
    const auto w = CArray<double>::ensure(d["sample_weights"]);
    if (!w || w.ndim() != 2) throw InputError("the given PCA's sample_weights must be 2-D");
    p.sample_weights = matrix_view(w, "the given PCA's sample weights");
  }
  // Without sample weights (the covariance route), the components of all modes.
  const py::array comps = py::array::ensure(d["components"]);
  if (p.sample_weights.cols() != p.scores.cols() && comps && comps.ndim() == 2 &&
      comps.shape(0) == scores.shape(1)) {
    const auto c = CArray<double>::ensure(comps);
    p.components = matrix_view(c, "the given PCA's components");
  }
  return p;
}

py::array_t<double> give(DenseTensor&& t) {
  std::vector<py::ssize_t> shape(t.dims.begin(), t.dims.end());
  return give<double>(std::move(t.data), shape);
}

DenseTensor tensor_from(const CArray<double>& a) {
  DenseTensor t;
  for (py::ssize_t k = 0; k < a.ndim(); ++k) t.dims.push_back(a.shape(k));
  t.data = Eigen::Map<const Eigen::VectorXd>(a.data(), a.size());
  return t;
}

py::dict hosvd_dict(HOSVD&& h) {
  py::list factors, energies;
  for (auto& f : h.factors) factors.append(py::array_t<double>(py::cast(RowMatrixXd(f))));
  for (auto& e : h.mode_energies) energies.append(give(std::move(e)));
  py::dict d;
  d["factors"] = factors;
  d["mode_energies"] = energies;
  d["core"] = give(std::move(h.core));
  return d;
}

template <typename T>
py::dict two_class_of(const py::array_t<T, py::array::c_style>& X,
                      const py::array_t<int, py::array::c_style | py::array::forcecast>& labels,
                      Eigen::Index max_modes) {
  const auto view = matrix_view(X, "X");
  const auto lab = to_labels(labels);
  TwoClassDirection t;
  {
    py::gil_scoped_release nogil;
    t = fit_two_class_direction<T>(view, lab, max_modes);
  }
  py::dict d;
  d["mean"] = give(std::move(t.mean));
  d["direction"] = give(std::move(t.direction));
  d["projections"] = give(std::move(t.projections));
  d["class_means"] = py::make_tuple(t.mean0, t.mean1);
  d["class_sds"] = py::make_tuple(t.sd0, t.sd1);
  d["class_sizes"] = py::make_tuple(t.n0, t.n1);
  d["n_modes"] = t.n_modes;
  d["n_raised"] = t.n_raised;
  return d;
}

template <typename T>
py::dict discriminant_of(const py::array_t<T, py::array::c_style>& X,
                         const py::array_t<int, py::array::c_style | py::array::forcecast>& labels, int g,
                         const py::object& pca) {
  const auto view = matrix_view(X, "X");
  const auto lab = to_labels(labels);
  const bool shared = !pca.is_none();
  const PCA given = shared ? pca_from_dict(pca.cast<py::dict>()) : PCA{};
  DiscriminantDirections r;
  {
    py::gil_scoped_release nogil;
    r = fit_discriminant_directions<T>(view, lab, g, shared ? &given : nullptr);
  }
  py::dict d;
  d["mean"] = give(std::move(r.mean));
  d["directions"] = give(std::move(r.directions));
  d["eigenvalues"] = give(std::move(r.eigenvalues));
  d["class_means"] = give(std::move(r.class_means));
  d["class_sds"] = give(std::move(r.class_sds));
  d["n_modes"] = r.n_modes;
  d["n_raised"] = r.n_raised;
  return d;
}

using IntArray = py::array_t<int, py::array::c_style | py::array::forcecast>;

Eigen::Map<const TriangleIndices> triangle_view(const IntArray& triangles) {
  if (triangles.ndim() != 2 || triangles.shape(1) != 3) throw InputError("triangles must be m x 3");
  return {triangles.data(), triangles.shape(0), 3};
}

Eigen::Map<const RowMatrixXd> vertex_view(const CArray<double>& vertices) {
  if (vertices.ndim() != 2 || vertices.shape(1) != 3) throw InputError("vertices must be n x 3");
  return {vertices.data(), vertices.shape(0), 3};
}

py::array_t<int64_t> give_indices(std::vector<int64_t>&& v) {
  const py::ssize_t n = py::ssize_t(v.size());
  return give<int64_t>(std::move(v), {n});
}

py::dict cleaned_dict(CleanedMesh&& c) {
  py::dict d;
  const py::ssize_t m = c.triangles.rows();
  d["vertices"] = give(std::move(c.vertices));
  d["triangles"] = give<int>(std::move(c.triangles), {m, 3});
  d["kept_vertex"] = give_indices(std::move(c.kept_vertex));
  d["kept_face"] = give_indices(std::move(c.kept_face));
  d["count"] = c.count;
  d["removed_vertices"] = c.removed_vertices;
  return d;
}

// new -> old maps of two steps in a row: first's, then second's (indices into the first's output).
std::vector<int64_t> chain(const std::vector<int64_t>& first, const std::vector<int64_t>& second) {
  std::vector<int64_t> out(second.size());
  for (size_t i = 0; i < second.size(); ++i) out[i] = second[i] < 0 ? -1 : first[size_t(second[i])];
  return out;
}

// One cleaning step: view the arrays, run it without the GIL, return its dict.
template <typename Step>
py::dict run_cleaning_step(const CArray<double>& vertices, const IntArray& triangles, Step&& step) {
  const auto v = vertex_view(vertices);
  const auto t = triangle_view(triangles);
  CleanedMesh c;
  {
    py::gil_scoped_release nogil;
    c = step(v, t);
  }
  return cleaned_dict(std::move(c));
}

}  // namespace

PYBIND11_MODULE(_native, m) {
  m.doc() = "facetensor's C++ core (Eigen, OpenMesh)";

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const FileError& e) {
      PyErr_SetString(e.missing ? PyExc_FileNotFoundError : PyExc_OSError, e.what());
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  m.def(
      "read_mesh",
      [](const std::string& path, bool triangulated) {
        MeshArrays mesh;
        {
          py::gil_scoped_release nogil;
          mesh = read_mesh(path);
          if (triangulated) {
            std::vector<float> colors = std::move(mesh.colors);  // per vertex: unchanged by triangulation
            mesh = triangulate(mesh);
            mesh.colors = std::move(colors);
          }
        }
        const py::ssize_t n = mesh.V.rows(), k = py::ssize_t(mesh.face_indices.size()),
                          f = py::ssize_t(mesh.face_offsets.size());
        const py::ssize_t nuv = py::ssize_t(mesh.uvs.size() / 2), nc = py::ssize_t(mesh.colors.size() / 3);
        return py::make_tuple(give(std::move(mesh.V)), give<int32_t>(std::move(mesh.face_indices), {k}),
                              give<int32_t>(std::move(mesh.face_offsets), {f}),
                              give<float>(std::move(mesh.uvs), {nuv, 2}),
                              give<float>(std::move(mesh.colors), {nc, 3}));
      },
      py::arg("path"), py::arg("triangulate") = false,
      "Read an OBJ, PLY, OFF, STL or VRML 2.0 (.wrl) file: (vertices n x 3 float64, face corner indices int32, "
      "face offsets int32, per-corner UVs k x 2 float32 or 0 x 2, per-vertex colours n x 3 float32 or 0 x 3), "
      "in file order.");

  m.def(
      "write_obj",
      [](const std::string& path, const CArray<double>& V, const CArray<int32_t>& idx, const CArray<int32_t>& off,
         const CArray<float>& uvs) {
        const MeshArrays mesh = mesh_from_arrays(V, idx, off, uvs);
        py::gil_scoped_release nogil;
        write_obj(path, mesh);
      },
      py::arg("path"), py::arg("vertices"), py::arg("face_indices"), py::arg("face_offsets"), py::arg("uvs"));

  m.def(
      "write_ply",
      [](const std::string& path, const CArray<double>& V, const CArray<int32_t>& idx, const CArray<int32_t>& off) {
        const MeshArrays mesh = mesh_from_arrays(V, idx, off, CArray<float>(std::vector<py::ssize_t>{0}));
        py::gil_scoped_release nogil;
        write_ply(path, mesh);
      },
      py::arg("path"), py::arg("vertices"), py::arg("face_indices"), py::arg("face_offsets"));

  // float32 data is read in place (no float64 copy of the whole data set); anything else is converted.
  m.def("pca", &pca_of<float>, py::arg("X").noconvert(), py::arg("max_modes") = -1,
        py::arg("component_energy") = 1.0, py::arg("float_components") = false,
        py::arg("sample_weights") = false);
  m.def(
      "pca",
      [](const CArray<double>& X, Eigen::Index max_modes, double component_energy, bool float_components,
         bool sample_weights) {
        return pca_of<double>(X, max_modes, component_energy, float_components, sample_weights);
      },
      py::arg("X"), py::arg("max_modes") = -1, py::arg("component_energy") = 1.0,
      py::arg("float_components") = false, py::arg("sample_weights") = false,
      "PCA of the rows of X: dict of mean, variances (m), scores (N x m), total_variance, and "
      "components (k x d; float32 with float_components) for the leading modes holding "
      "component_energy of the variance; with sample_weights also the N x m weights that make "
      "any mode from the samples (Gram route), so that the dict can be given to "
      "discriminant_directions(pca=...).");

  m.def("discriminant_directions", &discriminant_of<float>, py::arg("X").noconvert(), py::arg("labels"),
        py::arg("n_classes"), py::arg("pca") = py::none());
  m.def(
      "discriminant_directions",
      [](const CArray<double>& X, const py::array_t<int, py::array::c_style | py::array::forcecast>& labels,
         int g, const py::object& pca) { return discriminant_of<double>(X, labels, g, pca); },
      py::arg("X"), py::arg("labels"), py::arg("n_classes"), py::arg("pca") = py::none(),
      "Multi-class PCA + mLDA: dict of mean, directions (k x d, unit), eigenvalues, class_means and "
      "class_sds (g x k, along each direction), n_modes, n_raised. pca: the dict of "
      "pca(X, sample_weights=True) of these same samples, to reuse instead of computing one.");

  m.def(
      "hosvd",
      [](const CArray<double>& A, const std::vector<Eigen::Index>& ranks, double energy) {
        DenseTensor t = tensor_from(A);
        HOSVD h;
        {
          py::gil_scoped_release nogil;
          h = hosvd(t, ranks, energy);
        }
        return hosvd_dict(std::move(h));
      },
      py::arg("tensor"), py::arg("ranks"), py::arg("energy") = 1.0,
      "N-mode SVD: dict of factors (list of I_k x r_k), mode_energies, core.");

  m.def(
      "tensor_expression_model",
      [](const CArray<double>& scores, const py::array_t<int, py::array::c_style | py::array::forcecast>& cells,
         const std::vector<Eigen::Index>& dims, const std::vector<Eigen::Index>& ranks, double energy,
         const std::vector<std::pair<int, int>>& pairs) {
        const auto Y = matrix_view(scores, "scores");
        if (cells.ndim() != 2 || cells.shape(0) != py::ssize_t(dims.size()) || cells.shape(1) != Y.rows())
          throw InputError("cells must be (number of factor modes) x (number of faces)");
        std::vector<std::vector<int>> c(dims.size());
        for (size_t k = 0; k < dims.size(); ++k)
          c[k].assign(cells.data() + k * Y.rows(), cells.data() + (k + 1) * Y.rows());
        TensorExpressionOptions options{ranks, energy, pairs};
        TensorExpressionModel t;
        {
          py::gil_scoped_release nogil;
          t = fit_tensor_expression_model(Y, c, dims, options);
        }
        const py::ssize_t P = py::ssize_t(t.pairs.size()), r = Y.cols();
        RowMatrixXd w(P, r), stats(P, 4);
        Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> counts(P, 6);
        for (py::ssize_t i = 0; i < P; ++i) {
          const auto& p = t.pairs[size_t(i)];
          w.row(i) = p.w.transpose();
          stats.row(i) << p.mean_a, p.mean_b, p.sd_a, p.sd_b;
          counts.row(i) << p.a, p.b, p.n_a, p.n_b, p.n_modes, p.n_raised;
        }
        py::dict d = hosvd_dict(std::move(t.hosvd));
        d["relative_error"] = t.relative_error;
        d["feature_cell_means"] = give(std::move(t.feature_cell_means));
        d["pair_directions"] = give(std::move(w));
        d["pair_stats"] = give(std::move(stats));  // mean_a, mean_b, sd_a, sd_b
        d["pair_counts"] = py::array_t<int64_t>(py::cast(counts));  // a, b, n_a, n_b, n_modes, n_raised
        return d;
      },
      py::arg("scores"), py::arg("cells"), py::arg("dims"), py::arg("ranks"), py::arg("energy") = 1.0,
      py::arg("pairs") = std::vector<std::pair<int, int>>{},
      "Tensor expression model on PCA scores (mode 0 subjects, mode 1 classes): HOSVD factors, core "
      "(dims x r), relative_error, feature_cell_means, pair_directions (P x r), pair_stats, pair_counts.");

  m.def(
      "mlda",
      [](const CArray<double>& Y, const py::array_t<int, py::array::c_style | py::array::forcecast>& labels,
         int n_classes) {
        const auto view = matrix_view(Y, "Y");
        const auto lab = to_labels(labels);
        MLDA r;
        {
          py::gil_scoped_release nogil;
          r = fit_mlda(view, lab, n_classes);
        }
        py::dict d;
        d["directions"] = give(std::move(r.directions));
        d["eigenvalues"] = give(std::move(r.eigenvalues));
        d["within_eigenvalues"] = give(std::move(r.within_eigenvalues));
        d["class_means"] = give(std::move(r.class_means));
        d["mean_eigenvalue"] = r.mean_eigenvalue;
        d["n_raised"] = r.n_raised;
        return d;
      },
      py::arg("Y"), py::arg("labels"), py::arg("n_classes"),
      "Maximum-uncertainty LDA of the rows of Y: dict of directions (k x p), eigenvalues, "
      "within_eigenvalues, class_means, mean_eigenvalue, n_raised.");

  m.def("two_class_direction", &two_class_of<float>, py::arg("X").noconvert(), py::arg("labels"),
        py::arg("max_modes") = -1);
  m.def(
      "two_class_direction",
      [](const CArray<double>& X, const py::array_t<int, py::array::c_style | py::array::forcecast>& labels,
         Eigen::Index max_modes) { return two_class_of<double>(X, labels, max_modes); },
      py::arg("X"), py::arg("labels"), py::arg("max_modes") = -1,
      "PCA + mLDA most discriminant direction between labels 0 and 1: dict of mean, direction (unit), "
      "projections, class_means, class_sds, class_sizes, n_modes, n_raised.");

  m.def(
      "procrustes",
      [](const CArray<double>& src, const CArray<double>& dst, bool with_scale) {
        const Similarity r = procrustes(matrix_view(src, "src"), matrix_view(dst, "dst"), with_scale);
        py::dict d;
        d["R"] = py::array_t<double>(py::cast(RowMatrixXd(r.R)));
        d["s"] = r.s;
        d["t"] = give(Eigen::VectorXd(r.t));
        d["rms"] = r.rms;
        return d;
      },
      py::arg("src"), py::arg("dst"), py::arg("with_scale") = true,
      "Similarity (or rigid) alignment s R src + t ~ dst of corresponding L x 3 points: dict of R, s, t, rms.");

  py::class_<KdTree>(m, "NearestNeighbours", "Exact k-nearest-neighbour search over an n x 3 point set (a kd-tree, built once).")
      .def(py::init([](const CArray<double>& points) {
             const auto p = matrix_view(points, "points");
             py::gil_scoped_release nogil;
             return build_kd_tree(p);
           }),
           py::arg("points"))
      .def_property_readonly("n_points", [](const KdTree& t) { return t.size(); })
      .def(
          "query",
          [](const KdTree& t, const CArray<double>& points, int k, double max_distance, int threads) {
            const auto q = matrix_view(points, "points");
            Neighbours nn;
            {
              py::gil_scoped_release nogil;
              nn = nearest_neighbours(t, q, k, max_distance, threads);
            }
            const py::ssize_t r = nn.indices.rows(), c = nn.indices.cols();
            return py::make_tuple(give<int64_t>(std::move(nn.indices), {r, c}), give(std::move(nn.squared_distances)));
          },
          py::arg("points"), py::arg("k") = 1, py::arg("max_distance") = std::numeric_limits<double>::infinity(),
          py::arg("threads") = 2,
          "(indices q x k int64, squared distances q x k float64) of the k nearest points to each row, nearest "
          "first, ties by the smaller index; -1 and inf where fewer than k lie within max_distance.");

  m.def(
      "vertex_normals",
      [](const CArray<double>& vertices, const py::array_t<int, py::array::c_style | py::array::forcecast>& triangles) {
        const auto v = matrix_view(vertices, "vertices");
        if (triangles.ndim() != 2 || triangles.shape(1) != 3) throw InputError("triangles must be m x 3");
        const Eigen::Map<const TriangleIndices> tri(triangles.data(), triangles.shape(0), 3);
        RowMatrixXd N;
        {
          py::gil_scoped_release nogil;
          N = vertex_normals(v, tri);
        }
        return give(std::move(N));
      },
      py::arg("vertices"), py::arg("triangles"),
      "Area-weighted unit vertex normals (n x 3; zero for a vertex on no triangle).");

  m.def(
      "rigid_icp",
      [](const CArray<double>& source, const CArray<double>& target, const CArray<double>& target_normals,
         const py::object& initial_R, const py::object& initial_t, double initial_s, const py::object& source_normals,
         int max_iterations, double tolerance, double reject_distance, double reject_factor, double reject_angle,
         bool with_scale, int threads) {
        const auto src = matrix_view(source, "source");
        const auto dst = matrix_view(target, "target");
        const auto nrm = matrix_view(target_normals, "target_normals");
        const Similarity init = similarity_from(initial_R, initial_t, initial_s);
        CArray<double> sn_array = source_normals.is_none() ? CArray<double>(std::vector<py::ssize_t>{0, 3})
                                                           : CArray<double>::ensure(source_normals);
        if (!sn_array) throw InputError("source_normals must be an n x 3 array");
        const auto sn = matrix_view(sn_array, "source_normals");
        RigidIcpOptions o;
        o.max_iterations = max_iterations;
        o.tolerance = tolerance;
        o.reject_distance = reject_distance;
        o.reject_factor = reject_factor;
        o.reject_angle_degrees = reject_angle;
        o.with_scale = with_scale;
        o.threads = threads;
        RigidIcp r;
        {
          py::gil_scoped_release nogil;
          r = rigid_icp(src, dst, nrm, sn, init, o);
        }
        py::array_t<bool> mask = bool_array(r.inlier);
        py::dict d;
        d["R"] = py::array_t<double>(py::cast(RowMatrixXd(r.transform.R)));
        d["s"] = r.transform.s;
        d["t"] = give(Eigen::VectorXd(r.transform.t));
        d["rms"] = give(Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(r.rms.data(), Eigen::Index(r.rms.size()))));
        d["final_rms"] = r.transform.rms;
        d["iterations"] = r.iterations;
        d["converged"] = r.converged;
        d["inliers"] = r.inliers;
        d["inlier_mask"] = mask;
        d["residuals"] = give(std::move(r.residuals));
        return d;
      },
      py::arg("source"), py::arg("target"), py::arg("target_normals"), py::arg("initial_R") = py::none(),
      py::arg("initial_t") = py::none(), py::arg("initial_s") = 1.0, py::arg("source_normals") = py::none(),
      py::arg("max_iterations") = 50, py::arg("tolerance") = 1e-6,
      py::arg("reject_distance") = std::numeric_limits<double>::infinity(),
      py::arg("reject_factor") = std::numeric_limits<double>::infinity(), py::arg("reject_angle") = 180.0,
      py::arg("with_scale") = false, py::arg("threads") = 2,
      "Point-to-plane ICP of source (n x 3) onto target (m x 3, unit normals m x 3): s R source + t ~ target. "
      "Pairs farther than reject_distance, or than reject_factor x the median pair distance, or (with "
      "source_normals) whose normals differ by more than reject_angle degrees, are left out. dict of R, s, t, "
      "rms (per iteration, point-to-plane, inliers), final_rms, iterations, converged, inliers, inlier_mask (n), "
      "residuals (n, distance to the nearest target point at the end).");

  py::class_<ThinPlateSpline>(m, "ThinPlateSpline",
                              "3D thin-plate spline from landmarks to query points, prepared once.")
      .def(py::init([](const CArray<double>& controls, const CArray<double>& queries, double regularization) {
             const auto c = matrix_view(controls, "controls");
             const auto q = matrix_view(queries, "queries");
             py::gil_scoped_release nogil;
             return fit_thin_plate_spline(c, q, regularization);
           }),
           py::arg("controls"), py::arg("queries"), py::arg("regularization") = 0.0)
      .def_property_readonly("condition", [](const ThinPlateSpline& t) { return t.condition; })
      .def_property_readonly("n_landmarks", [](const ThinPlateSpline& t) { return t.weights.cols(); })
      .def(
          "apply",
          [](const ThinPlateSpline& t, const CArray<double>& values, double scale) {
            RowMatrixXf out = apply_thin_plate_spline(t, matrix_view(values, "values"), scale);
            const py::ssize_t r = out.rows();
            return give<float>(std::move(out), {r, 3});
          },
          py::arg("values"), py::arg("scale") = 1.0, "The field at the queries (n x 3 float32) for L x 3 values.");

  py::class_<DeformationTransfer>(m, "DeformationTransfer",
                                  "Deformation transfer onto one target (Sumner & Popovic 2004), prepared once.")
      .def(py::init([](const CArray<double>& target, const py::array_t<int, py::array::c_style | py::array::forcecast>& triangles) {
             const auto t = matrix_view(target, "target");
             if (triangles.ndim() != 2 || triangles.shape(1) != 3) throw InputError("triangles must be m x 3");
             const Eigen::Map<const Triangles> tri(triangles.data(), triangles.shape(0), 3);
             py::gil_scoped_release nogil;
             return prepare_deformation_transfer(t, tri);
           }),
           py::arg("target"), py::arg("triangles"))
      .def_property_readonly("n_degenerate", [](const DeformationTransfer& d) { return d.n_degenerate; })
      .def(
          "apply",
          [](const DeformationTransfer& d, const CArray<double>& s0, const CArray<double>& s1) {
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

  m.def(
      "walk",
      [](const CArray<float>& base, const CArray<float>& direction, const CArray<double>& ts) {
        const Eigen::Map<const Eigen::VectorXf> b(base.data(), base.size()), d(direction.data(), direction.size());
        const Eigen::Map<const Eigen::VectorXd> t(ts.data(), ts.size());
        RowMatrixXf out = walk(b, d, t);
        const py::ssize_t r = out.rows(), c = out.cols();
        return give<float>(std::move(out), {r, c});
      },
      py::arg("base"), py::arg("direction"), py::arg("ts"),
      "base + t * direction for every t: k x d float32.");
  m.def(
      "clean_mesh",
      [](const CArray<double>& vertices, const IntArray& triangles, bool degenerate, double relative_area,
         bool spikes, double spike_factor, bool components, int64_t min_vertices,
         double min_fraction, bool holes, int max_hole_edges) {
        const auto v = vertex_view(vertices);
        const auto t = triangle_view(triangles);
        py::dict counts;
        CleanedMesh cur;
        {
          py::gil_scoped_release nogil;
          validate_triangle_mesh(v, t, "clean_mesh");
          cur.vertices = v;
          cur.triangles = t;
          cur.kept_vertex.resize(size_t(v.rows()));
          std::iota(cur.kept_vertex.begin(), cur.kept_vertex.end(), 0);
          cur.kept_face.resize(size_t(t.rows()));
          std::iota(cur.kept_face.begin(), cur.kept_face.end(), 0);
        }
        auto step = [&](const char* name, auto&& run) {
          CleanedMesh next;
          {
            py::gil_scoped_release nogil;
            if (cur.triangles.rows() == 0)
              throw InputError(std::string("clean_mesh: no triangle is left before the step '") + name + "'");
            next = run(cur);
            next.kept_vertex = chain(cur.kept_vertex, next.kept_vertex);
            next.kept_face = chain(cur.kept_face, next.kept_face);
          }
          counts[name] = next.count;
          cur = std::move(next);
        };
        if (degenerate)
          step("degenerate_faces", [&](const CleanedMesh& c) { return remove_degenerate_faces(c.vertices, c.triangles, relative_area); });
        if (spikes)
          step("spikes", [&](const CleanedMesh& c) { return remove_spikes(c.vertices, c.triangles, spike_factor); });
        if (components)
          step("small_components", [&](const CleanedMesh& c) {
            return remove_small_components(c.vertices, c.triangles, min_vertices, min_fraction);
          });
        if (holes)
          step("holes_filled", [&](const CleanedMesh& c) { return fill_small_holes(c.vertices, c.triangles, max_hole_edges); });
        std::vector<int64_t> vertex_map(size_t(v.rows()), -1);
        for (size_t i = 0; i < cur.kept_vertex.size(); ++i)
          if (cur.kept_vertex[i] >= 0) vertex_map[size_t(cur.kept_vertex[i])] = int64_t(i);
        py::dict d = cleaned_dict(std::move(cur));
        d.attr("pop")("count");
        d.attr("pop")("removed_vertices");
        d["vertex_map"] = give_indices(std::move(vertex_map));
        d["counts"] = counts;
        return d;
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("degenerate") = true, py::arg("relative_area") = 1e-8,
      py::arg("spikes") = true, py::arg("spike_factor") = 4.0, py::arg("components") = true,
      py::arg("min_vertices") = 100, py::arg("min_fraction") = 0.05, py::arg("holes") = true,
      py::arg("max_hole_edges") = 30,
      "Clean a triangle mesh: degenerate faces, then spikes, then small components, then small holes (each "
      "step can be switched off). dict of vertices, triangles, kept_vertex (new -> input vertex, -1 for added "
      "hole-fill vertices), kept_face (new -> input triangle, -1 for added), vertex_map (input -> new, -1 if "
      "removed) and counts (per step run: degenerate_faces, spikes, small_components, holes_filled).");

  m.def(
      "remove_degenerate_faces",
      [](const CArray<double>& vertices, const IntArray& triangles, double relative_area) {
        return run_cleaning_step(vertices, triangles, [&](const auto& v, const auto& t) { return remove_degenerate_faces(v, t, relative_area); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("relative_area") = 1e-8,
      "Drop triangles with a repeated vertex or area below relative_area x mean edge length^2. dict of "
      "vertices, triangles, kept_vertex, kept_face (new -> old), count, removed_vertices.");

  m.def(
      "remove_small_components",
      [](const CArray<double>& vertices, const IntArray& triangles, int64_t min_vertices, double min_fraction) {
        return run_cleaning_step(vertices, triangles, [&](const auto& v, const auto& t) { return remove_small_components(v, t, min_vertices, min_fraction); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("min_vertices") = 100, py::arg("min_fraction") = 0.05,
      "Remove connected components with fewer than min_vertices vertices or min_fraction x the largest's; "
      "unreferenced vertices dropped. dict as remove_degenerate_faces (count = components removed).");

  m.def(
      "remove_spikes",
      [](const CArray<double>& vertices, const IntArray& triangles, double factor) {
        return run_cleaning_step(vertices, triangles, [&](const auto& v, const auto& t) { return remove_spikes(v, t, factor); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("factor") = 4.0,
      "Remove vertices farther than factor x the median edge spacing from the mean of their 1-ring (each "
      "measured again without the spikes found before it), with their triangles. dict as remove_degenerate_faces (count = spike vertices).");

  m.def(
      "fill_small_holes",
      [](const CArray<double>& vertices, const IntArray& triangles, int max_edges) {
        return run_cleaning_step(vertices, triangles, [&](const auto& v, const auto& t) { return fill_small_holes(v, t, max_edges); });
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("max_edges") = 30,
      "Fill boundary loops of at most max_edges edges, except the longest, with a fan around a new centroid "
      "vertex (one triangle for 3 edges). dict as remove_degenerate_faces (count = holes filled; kept_vertex "
      "and kept_face -1 for the added ones).");

  m.def(
      "boundary_loops",
      [](const IntArray& triangles, int64_t n_vertices) {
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

  py::class_<SurfaceIndex>(m, "Surface",
                           "A triangle mesh prepared once for closest-point queries and non-rigid registration: "
                           "a kd-tree over its vertices, their triangles, boundary flags and normals.")
      .def(py::init([](const CArray<double>& vertices, const IntArray& triangles) {
             const auto v = vertex_view(vertices);
             const auto t = triangle_view(triangles);
             py::gil_scoped_release nogil;
             return build_surface_index(v, t);
           }),
           py::arg("vertices"), py::arg("triangles"))
      .def_property_readonly("n_vertices", [](const SurfaceIndex& s) { return s.vertices.rows(); })
      .def_property_readonly("n_triangles", [](const SurfaceIndex& s) { return s.triangles.rows(); })
      .def_property_readonly("boundary",
                             [](const SurfaceIndex& s) { return bool_array(s.boundary); },
                             "Per vertex: on an edge used by one triangle.")
      .def_property_readonly("normals", [](const SurfaceIndex& s) { return give(RowMatrixXd(s.normals)); })
      .def(
          "closest_points",
          [](const SurfaceIndex& s, const CArray<double>& queries, int k, int threads) {
            const auto q = matrix_view(queries, "queries");
            if (q.cols() != 3) throw InputError("closest_points: the queries must be q x 3");
            ClosestPoints cp;
            {
              py::gil_scoped_release nogil;
              require_finite(q, "the query points");
              cp = closest_points(s, q, k, threads);
            }
            const py::ssize_t r = py::ssize_t(cp.triangle.size());
            py::dict d;
            d["points"] = give(std::move(cp.points));
            d["distances"] = give(std::move(cp.distances));
            d["triangles"] = give<int32_t>(std::move(cp.triangle), {r});
            d["barycentric"] = give(std::move(cp.barycentric));
            d["nearest_vertices"] = give<int32_t>(std::move(cp.nearest_vertex), {r});
            return d;
          },
          py::arg("queries"), py::arg("k") = 3, py::arg("threads") = 2,
          "dict of points (q x 3, the closest surface points), distances, triangles, barycentric (q x 3) and "
          "nearest_vertices, searching the triangles around the k nearest vertices.");

  m.def(
      "nonrigid_icp",
      [](const CArray<double>& template_vertices, const IntArray& template_triangles, const SurfaceIndex& scan,
         const py::object& landmark_vertices, const py::object& landmark_points, const py::object& stages,
         double gamma, double tolerance, double reject_distance, double reject_factor, double reject_angle,
         bool reject_boundary, int neighbours, int threads, double refactor_fraction, const std::string& solver,
         double cg_tolerance) {
        const auto v = vertex_view(template_vertices);
        const auto t = triangle_view(template_triangles);
        const auto [lv, lp] = landmarks_from(landmark_vertices, landmark_points, "nonrigid_icp");
        NonrigidIcpOptions o;
        if (!stages.is_none() && py::len(stages) == 0) throw InputError("nonrigid_icp: the stage list is empty");
        if (!stages.is_none())
          for (const auto& item : stages) {
            const auto st = item.cast<std::tuple<double, double, int>>();
            o.stages.push_back({std::get<0>(st), std::get<1>(st), std::get<2>(st)});
          }
        o.gamma = gamma;
        o.tolerance = tolerance;
        o.refactor_fraction = refactor_fraction;
        if (solver == "direct")
          o.solver = NonrigidSolver::Direct;
        else if (solver == "iterative")
          o.solver = NonrigidSolver::Iterative;
        else
          throw InputError("nonrigid_icp: solver must be 'direct' or 'iterative', not '" + solver + "'");
        o.cg_tolerance = cg_tolerance;
        o.rules = rules_from(reject_distance, reject_factor, reject_angle, reject_boundary, neighbours, threads);
        NonrigidIcp r;
        {
          py::gil_scoped_release nogil;
          r = nonrigid_icp(v, t, scan, lv, lp, o);
        }
        py::array_t<bool> mask = bool_array(r.inlier);
        py::list reports;
        for (const auto& st : r.stages) {
          py::dict d;
          d["stiffness"] = st.stiffness;
          d["landmark_weight"] = st.landmark_weight;
          d["iterations"] = st.iterations;
          d["rms"] = st.rms;
          d["inliers"] = st.inliers;
          reports.append(d);
        }
        py::dict d;
        d["vertices"] = give(std::move(r.vertices));
        d["residuals"] = give(std::move(r.residuals));
        d["inlier_mask"] = mask;
        d["closest"] = give(std::move(r.closest));
        d["stages"] = reports;
        d["iterations"] = r.iterations;
        d["factorisations"] = r.factorisations;
        d["cg_iterations"] = r.cg_iterations;
        d["landmark_rms"] = r.landmark_rms;
        return d;
      },
      py::arg("template_vertices"), py::arg("template_triangles"), py::arg("scan"),
      py::arg("landmark_vertices") = py::none(), py::arg("landmark_points") = py::none(),
      py::arg("stages") = py::none(), py::arg("gamma") = 1.0, py::arg("tolerance") = 0.02,
      py::arg("reject_distance") = std::numeric_limits<double>::infinity(),
      py::arg("reject_factor") = std::numeric_limits<double>::infinity(), py::arg("reject_angle") = 60.0,
      py::arg("reject_boundary") = true, py::arg("neighbours") = 1, py::arg("threads") = 1,
      py::arg("refactor_fraction") = 0.05, py::arg("solver") = "iterative", py::arg("cg_tolerance") = 3e-3,
      "Optimal-step non-rigid ICP (Amberg 2007) of a rigidly aligned template (n x 3, m x 3 triangles) onto "
      "a Surface. stages: (stiffness, landmark_weight, max_iterations) from stiff to soft (None: the default "
      "schedule). dict of vertices, residuals (distance to the scan surface), inlier_mask, closest (n x 3), "
      "stages (a report per stage), iterations, landmark_rms.");
  m.def(
      "fit_shape_model",
      [](const CArray<double>& mean, const CArray<float>& basis, const CArray<double>& sd, const IntArray& triangles,
         const SurfaceIndex& scan, const py::object& landmark_vertices, const py::object& landmark_points,
         const py::object& initial_R, const py::object& initial_t, double initial_s, int iterations,
         double regularisation_start, double regularisation_end, double landmark_weight, bool with_scale,
         int64_t max_points, double reject_distance, double reject_factor, double reject_angle, bool reject_boundary,
         int neighbours, int threads) {
        const auto v = vertex_view(mean);
        const auto t = triangle_view(triangles);
        const auto B = matrix_view(basis, "basis");
        if (sd.ndim() != 1) throw InputError("fit_shape_model: sd must be 1-D");
        const Eigen::Map<const Eigen::VectorXd> s(sd.data(), sd.shape(0));
        const auto [lv, lp] = landmarks_from(landmark_vertices, landmark_points, "fit_shape_model");
        const Similarity init = similarity_from(initial_R, initial_t, initial_s);
        ShapeModelFitOptions o;
        o.iterations = iterations;
        o.regularisation_start = regularisation_start;
        o.regularisation_end = regularisation_end;
        o.landmark_weight = landmark_weight;
        o.with_scale = with_scale;
        o.max_points = max_points;
        o.rules = rules_from(reject_distance, reject_factor, reject_angle, reject_boundary, neighbours, threads);
        ShapeModelFit r;
        {
          py::gil_scoped_release nogil;
          r = fit_shape_model(v, B, s, t, scan, lv, lp, init, o);
        }
        py::dict d;
        d["coefficients"] = give(std::move(r.coefficients));
        d["R"] = give(RowMatrixXd(r.pose.R));
        d["s"] = r.pose.s;
        d["t"] = give(Eigen::VectorXd(r.pose.t));
        d["model_vertices"] = give(std::move(r.model_vertices));
        d["vertices"] = give(std::move(r.vertices));
        d["rms"] = give(Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(r.rms.data(), Eigen::Index(r.rms.size()))));
        d["iterations"] = r.iterations;
        return d;
      },
      py::arg("mean"), py::arg("basis"), py::arg("sd"), py::arg("triangles"), py::arg("scan"),
      py::arg("landmark_vertices") = py::none(), py::arg("landmark_points") = py::none(),
      py::arg("initial_R") = py::none(), py::arg("initial_t") = py::none(), py::arg("initial_s") = 1.0,
      py::arg("iterations") = 12, py::arg("regularisation_start") = 1.0, py::arg("regularisation_end") = 1e-3,
      py::arg("landmark_weight") = 1.0, py::arg("with_scale") = true, py::arg("max_points") = 3000,
      py::arg("reject_distance") = std::numeric_limits<double>::infinity(), py::arg("reject_factor") = 3.0,
      py::arg("reject_angle") = 60.0, py::arg("reject_boundary") = true, py::arg("neighbours") = 1,
      py::arg("threads") = 1,
      "Model-based ICP: a similarity pose and coefficients c (prior sd per shape) so that s R (mean + basis^T c) "
      "+ t fits the Surface (basis: k x 3n float32). dict of coefficients, R, s, t, model_vertices (model frame), "
      "vertices (scan frame), rms (per iteration), iterations.");
  m.def("blas_threads", &blas_threads, "OpenBLAS's thread count (dense and sparse factorisations).");
  m.def(
      "set_blas_threads",
      [](int n) {
        if (n < 1) throw InputError("set_blas_threads: n must be >= 1");
        set_blas_threads(n);
      },
      py::arg("n"), "Sets OpenBLAS's thread count for the whole process.");
  m.attr("DEFAULT_NONRIGID_STAGES") = [] {
    py::list l;
    for (const auto& st : default_nonrigid_stages()) l.append(py::make_tuple(st.stiffness, st.landmark_weight, st.max_iterations));
    return l;
  }();
}
