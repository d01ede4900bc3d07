#include "facetensor/model/pca.h"

#include <algorithm>
#include <string>

#include "facetensor/core/checks.h"
#include "facetensor/core/symmetric_eigen.h"

namespace facetensor {
namespace {

// Columns per pass over X on the Gram route: N x 2,048 doubles, 41 MB at N = 2,500.
constexpr Eigen::Index kBlock = 2048;

// Columns [c, c + b) of X minus their mean, in double precision.
template <typename T>
void centred_block(const Eigen::Ref<const RowMatrix<T>>& X, const Eigen::VectorXd& mean, Eigen::Index c,
                   Eigen::Index b, RowMatrixXd& out) {
  out.resize(X.rows(), b);
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    out.row(i) = X.row(i).segment(c, b).template cast<double>() - mean.segment(c, b).transpose();
}

// The scatter matrix of X's rows about mean into S (lower triangle): on the Gram route (gram) Xc Xc^T,
// N x N, a block of columns at a time; else Xc^T Xc, d x d, with all of Xc kept in Xc. Returns the sum
// of the squares of Xc.
template <typename T>
double scatter(const Eigen::Ref<const RowMatrix<T>>& X, const Eigen::VectorXd& mean, bool gram, RowMatrixXd& Xc,
               Eigen::MatrixXd& S) {
  const Eigen::Index N = X.rows(), d = X.cols();
  RowMatrixXd block;
  S = Eigen::MatrixXd::Zero(gram ? N : d, gram ? N : d);
  double sum_squares = 0;
  if (gram) {
    for (Eigen::Index c = 0; c < d; c += kBlock) {
      centred_block<T>(X, mean, c, std::min(kBlock, d - c), block);
      sum_squares += block.squaredNorm();
      if (N > 1) S.selfadjointView<Eigen::Lower>().rankUpdate(block);  // += block block^T
    }
  } else {
    Xc = X.template cast<double>();
    Xc.rowwise() -= mean.transpose();
    sum_squares = Xc.squaredNorm();
    S.selfadjointView<Eigen::Lower>().rankUpdate(Xc.transpose());  // Xc^T Xc
  }
  return sum_squares;
}

// The modes kept (m: variance above rel_tol x the largest, at most max_modes) and of those the
// components to form (k: enough for component_energy; all of them on the covariance route).
void mode_counts(const Eigen::VectorXd& lam, const PCAOptions& opt, bool gram, Eigen::Index& m, Eigen::Index& k) {
  const Eigen::Index n = lam.size();
  const double largest = std::max(lam(0), 0.0);
  m = 0;
  while (m < n && lam(m) > opt.rel_tol * largest && largest > 0) ++m;
  if (opt.max_modes >= 0) m = std::min(m, opt.max_modes);
  k = 0;  // components to form
  for (double kept = 0; k < m && (opt.component_energy >= 1 || kept < opt.component_energy * lam.sum()); ++k)
    kept += lam(k);
  if (opt.component_energy <= 0) k = 0;
  if (!gram) k = m;  // the covariance route has them all for free
}

// The Gram route: scores and sample weights from U (N x m), then the first k components W_k^T Xc, a
// block of columns at a time.
template <typename T>
void gram_components(const Eigen::Ref<const RowMatrix<T>>& X, const Eigen::MatrixXd& U, const Eigen::VectorXd& lam,
                     Eigen::Index m, Eigen::Index k, const PCAOptions& opt, PCA& pca) {
  const Eigen::Index d = X.cols();
  const Eigen::VectorXd sqrt_lam = lam.head(m).cwiseSqrt();
  pca.scores = U * sqrt_lam.asDiagonal();
  pca.sample_weights = U * sqrt_lam.cwiseInverse().asDiagonal();
  if (k > 0) {  // components = W_k^T Xc, a block of columns at a time
    const Eigen::MatrixXd Wt = pca.sample_weights.leftCols(k).transpose();
    if (opt.float_components)
      pca.components_float.resize(k, d);
    else
      pca.components.resize(k, d);
    RowMatrixXd part, block;
    for (Eigen::Index c = 0; c < d; c += kBlock) {
      const Eigen::Index b = std::min(kBlock, d - c);
      centred_block<T>(X, pca.mean, c, b, block);
      if (opt.float_components) {
        part.noalias() = Wt * block;
        pca.components_float.middleCols(c, b) = part.cast<float>();
      } else {
        pca.components.middleCols(c, b).noalias() = Wt * block;
      }
    }
  }
}

// The covariance route: components U's first k columns, scores Xc U, signs by the scores.
void covariance_components(const RowMatrixXd& Xc, const Eigen::MatrixXd& U, Eigen::Index m, Eigen::Index k,
                           const PCAOptions& opt, PCA& pca) {
  const Eigen::Index d = Xc.cols();
  pca.components = U.leftCols(k).transpose();
  pca.scores.noalias() = Xc * U;
  for (Eigen::Index j = 0; j < m; ++j)  // signs by the scores here too
    if (pca.scores.col(j).array().cube().sum() < 0) {
      pca.scores.col(j) *= -1;
      if (j < k) pca.components.row(j) *= -1;
    }
  if (opt.float_components) {
    pca.components_float = pca.components.cast<float>();
    pca.components.resize(0, d);
  }
}

}  // namespace

template <typename T>
PCA fit_pca(const Eigen::Ref<const RowMatrix<T>>& X, const PCAOptions& opt) {
  const Eigen::Index N = X.rows(), d = X.cols();
  if (N < 1 || d < 1) throw InputError("PCA needs at least one sample and one coordinate, got " +
                                       std::to_string(N) + " x " + std::to_string(d));
  require_finite(X, "the sample matrix");

  PCA pca;
  pca.mean = Eigen::VectorXd::Zero(d);
  for (Eigen::Index i = 0; i < N; ++i) pca.mean += X.row(i).transpose().template cast<double>();
  pca.mean /= double(N);
  pca.components.resize(0, d);
  pca.components_float.resize(0, d);
  pca.variances.resize(0);
  pca.scores.resize(N, 0);

  const bool gram = N <= d;
  RowMatrixXd Xc;  // the covariance route (d < N, small d) keeps all of Xc
  Eigen::MatrixXd S;
  const double sum_squares = scatter<T>(X, pca.mean, gram, Xc, S);
  pca.total_variance = N > 1 ? sum_squares / double(N - 1) : 0.0;
  if (N == 1) return pca;

  const SymmetricEigen eig = symmetric_eigen(S);  // descending
  const Eigen::VectorXd& lam = eig.values;
  Eigen::Index m = 0, k = 0;
  mode_counts(lam, opt, gram, m, k);

  // Fix each mode's sign so results are reproducible: the sum of its scores'
  // cubes positive (a property of the data, not of the solver).
  Eigen::MatrixXd U = eig.vectors.leftCols(m);
  for (Eigen::Index j = 0; j < m; ++j)
    if (U.col(j).array().cube().sum() < 0) U.col(j) *= -1;
  if (gram)
    gram_components<T>(X, U, lam, m, k, opt, pca);
  else
    covariance_components(Xc, U, m, k, opt, pca);
  pca.variances = lam.head(m) / double(N - 1);
  return pca;
}

template <typename T>
RowMatrixXd to_coordinates(const PCA& pca, const Eigen::Ref<const RowMatrix<T>>& X, const Eigen::MatrixXd& W) {
  const Eigen::Index m = pca.scores.cols(), d = X.cols();
  if (W.rows() != m) throw InputError("to_coordinates: the vectors have the wrong length");
  if (pca.components.rows() == m) return W.transpose() * pca.components;
  if (pca.components_float.rows() == m) return W.transpose() * pca.components_float.cast<double>();
  if (pca.sample_weights.cols() != m || pca.sample_weights.rows() != X.rows())
    throw InputError("to_coordinates: components not formed and no sample weights");
  if (pca.mean.size() != d) throw InputError("to_coordinates: the PCA is of samples of another size");
  // v = Xc^T (sample_weights w); the mean would cancel (each weight column sums to 0),
  // but subtracting it keeps the sum free of the coordinates' large common offset.
  const Eigen::MatrixXd At = (pca.sample_weights * W).transpose();  // k x N
  RowMatrixXd out(W.cols(), d), block;
  for (Eigen::Index c = 0; c < d; c += kBlock) {
    const Eigen::Index b = std::min(kBlock, d - c);
    centred_block<T>(X, pca.mean, c, b, block);
    out.middleCols(c, b).noalias() = At * block;
  }
  return out;
}

template <typename T>
Eigen::VectorXd to_coordinates(const PCA& pca, const Eigen::Ref<const RowMatrix<T>>& X, const Eigen::VectorXd& w) {
  if (w.size() != pca.scores.cols()) throw InputError("to_coordinates: w has the wrong length");
  const Eigen::MatrixXd W = w;
  return to_coordinates<T>(pca, X, W).row(0).transpose();
}

template PCA fit_pca<float>(const Eigen::Ref<const RowMatrix<float>>&, const PCAOptions&);
template PCA fit_pca<double>(const Eigen::Ref<const RowMatrix<double>>&, const PCAOptions&);
template RowMatrixXd to_coordinates<float>(const PCA&, const Eigen::Ref<const RowMatrix<float>>&,
                                           const Eigen::MatrixXd&);
template RowMatrixXd to_coordinates<double>(const PCA&, const Eigen::Ref<const RowMatrix<double>>&,
                                            const Eigen::MatrixXd&);
template Eigen::VectorXd to_coordinates<float>(const PCA&, const Eigen::Ref<const RowMatrix<float>>&,
                                               const Eigen::VectorXd&);
template Eigen::VectorXd to_coordinates<double>(const PCA&, const Eigen::Ref<const RowMatrix<double>>&,
                                                const Eigen::VectorXd&);

}  // namespace facetensor
