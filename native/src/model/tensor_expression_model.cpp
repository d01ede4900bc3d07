#include "facetensor/model/tensor_expression_model.h"

#include <string>

#include "facetensor/core/blas_threads.h"
#include "facetensor/core/checks.h"
#include "facetensor/model/two_class_direction.h"

namespace facetensor {

namespace {

// The shape checks; returns the number of cells (the product of dims), which must be Y's row count.
Eigen::Index check_tensor_inputs(const Eigen::Ref<const RowMatrixXd>& Y, const std::vector<std::vector<int>>& cells,
                                 const std::vector<Eigen::Index>& dims, const TensorExpressionOptions& opt) {
  const size_t K = dims.size();
  const Eigen::Index N = Y.rows(), r = Y.cols();
  if (K < 2) throw InputError("the tensor model needs a subject mode and an expression mode");
  if (cells.size() != K) throw InputError("one index list per factor mode is needed");
  if (opt.ranks.size() != K) throw InputError("one rank per factor mode is needed");
  if (r < 1) throw InputError("the tensor model needs at least one score dimension");
  require_finite(Y, "the scores");
  Eigen::Index n_cells = 1;
  for (auto d : dims) n_cells *= d;
  if (n_cells != N)
    throw InputError("a complete tensor of " + std::to_string(n_cells) + " cells needs " +
                     std::to_string(n_cells) + " faces, got " + std::to_string(N));
  return n_cells;
}

// Face i's cell (row-major over the factor modes).
Eigen::Index cell_of(const std::vector<std::vector<int>>& cells, const std::vector<Eigen::Index>& dims, Eigen::Index N,
                     Eigen::Index i) {
  Eigen::Index c = 0;
  for (size_t k = 0; k < dims.size(); ++k) {
    if (cells[k].size() != size_t(N)) throw InputError("every factor index list needs one entry per face");
    const int v = cells[k][size_t(i)];
    if (v < 0 || v >= dims[k])
      throw InputError("face " + std::to_string(i) + ": index " + std::to_string(v) + " of mode " +
                       std::to_string(k) + " is outside [0, " + std::to_string(dims[k]) + ")");
    c = c * dims[k] + v;
  }
  return c;
}

// Every face placed at its cell: the tensor of the factor modes and a last mode of the scores.
DenseTensor place_faces(const Eigen::Ref<const RowMatrixXd>& Y, const std::vector<std::vector<int>>& cells,
                        const std::vector<Eigen::Index>& dims, Eigen::Index n_cells) {
  const Eigen::Index N = Y.rows(), r = Y.cols();
  DenseTensor T;
  T.dims = dims;
  T.dims.push_back(r);
  T.data = Eigen::VectorXd::Zero(n_cells * r);
  std::vector<char> filled(size_t(n_cells), 0);
  for (Eigen::Index i = 0; i < N; ++i) {
    const Eigen::Index c = cell_of(cells, dims, N, i);
    if (filled[size_t(c)]++) throw InputError("face " + std::to_string(i) + " repeats a cell of the tensor");
    T.data.segment(c * r, r) = Y.row(i).transpose();
  }
  return T;
}

// Identity-normalised features of the S subjects' C cells each: each subject's mean over its cells
// subtracted; their mean per cell into cell_means.
RowMatrixXd identity_normalised(const DenseTensor& That, Eigen::Index S, Eigen::Index n_cells, Eigen::Index r,
                                RowMatrixXd& cell_means) {
  const Eigen::Index C = n_cells / S;
  RowMatrixXd R = Eigen::Map<const RowMatrixXd>(That.data.data(), n_cells, r);
  for (Eigen::Index s = 0; s < S; ++s) {
    const Eigen::RowVectorXd m = R.middleRows(s * C, C).colwise().mean();
    R.middleRows(s * C, C).rowwise() -= m;
  }
  cell_means = RowMatrixXd::Zero(C, r);
  for (Eigen::Index s = 0; s < S; ++s) cell_means += R.middleRows(s * C, C);
  cell_means /= double(S);
  return R;
}

void check_pairs(const TensorExpressionOptions& opt, Eigen::Index classes) {
  for (const auto& [a, b] : opt.pairs)
    if (a < 0 || b < 0 || a >= classes || b >= classes || a == b)
      throw InputError("class pair (" + std::to_string(a) + ", " + std::to_string(b) + ") is not two different classes of " +
                       std::to_string(classes));
}

// The discriminant direction of classes a and b on the features R (S subjects x C cells, per_class
// cells per class).
PairDirection fit_pair(const RowMatrixXd& R, int a, int b, Eigen::Index S, Eigen::Index C, Eigen::Index per_class) {
  std::vector<Eigen::Index> rows;
  std::vector<int> labels;
  for (Eigen::Index s = 0; s < S; ++s)
    for (int cls : {a, b})
      for (Eigen::Index j = 0; j < per_class; ++j) {
        rows.push_back(s * C + cls * per_class + j);
        labels.push_back(cls == b);
      }
  RowMatrixXd X(Eigen::Index(rows.size()), R.cols());
  for (size_t k = 0; k < rows.size(); ++k) X.row(Eigen::Index(k)) = R.row(rows[k]);
  const TwoClassDirection t = fit_two_class_direction<double>(X, labels);
  PairDirection p;
  p.a = a;
  p.b = b;
  p.w = t.direction;
  p.mean_a = t.mean0 + t.mean.dot(t.direction);  // along w from the feature origin, not the pair mean
  p.mean_b = t.mean1 + t.mean.dot(t.direction);
  p.sd_a = t.sd0;
  p.sd_b = t.sd1;
  p.n_a = t.n0;
  p.n_b = t.n1;
  p.n_modes = t.n_modes;
  p.n_raised = t.n_raised;
  return p;
}

}  // namespace

TensorExpressionModel fit_tensor_expression_model(const Eigen::Ref<const RowMatrixXd>& Y,
                                                  const std::vector<std::vector<int>>& cells,
                                                  const std::vector<Eigen::Index>& dims,
                                                  const TensorExpressionOptions& opt) {
  const Eigen::Index n_cells = check_tensor_inputs(Y, cells, dims, opt);
  const size_t K = dims.size();
  const Eigen::Index r = Y.cols();
  const DenseTensor T = place_faces(Y, cells, dims, n_cells);

  TensorExpressionModel out;
  std::vector<Eigen::Index> ranks = opt.ranks;
  ranks.push_back(-1);
  out.hosvd = hosvd(T, ranks, opt.energy, {K});
  const DenseTensor That = reconstruct(out.hosvd);
  const double norm = T.data.norm();
  out.relative_error = norm > 0 ? (T.data - That.data).norm() / norm : 0.0;

  const Eigen::Index S = dims[0], C = n_cells / S;
  const RowMatrixXd R = identity_normalised(That, S, n_cells, r, out.feature_cell_means);

  // One discriminant direction per requested class pair, on the features: independent
  // fits, run side by side (one per BLAS thread).
  const Eigen::Index per_class = C / dims[1];  // cells of the later modes (levels)
  check_pairs(opt, dims[1]);
  out.pairs.resize(opt.pairs.size());
  parallel_tasks(int(opt.pairs.size()), [&](int i) {
    const auto [a, b] = opt.pairs[size_t(i)];
    out.pairs[size_t(i)] = fit_pair(R, a, b, S, C, per_class);
  });
  return out;
}

}  // namespace facetensor
