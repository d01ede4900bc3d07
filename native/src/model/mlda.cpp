#include "facetensor/model/mlda.h"

#include <string>

#include "facetensor/core/checks.h"
#include "facetensor/core/symmetric_eigen.h"

namespace facetensor {
namespace {

// Unit directions from the columns of C (p x k); each is turned to point away from
// class 0's mean (its coordinate along the direction is <= the grand mean's), the
// two-class convention, so that the sign does not depend on the eigensolver.
void store_directions(const Eigen::MatrixXd& C, const Eigen::RowVectorXd& class0_offset, MLDA& out) {
  out.directions.resize(C.cols(), C.rows());
  for (Eigen::Index j = 0; j < C.cols(); ++j) {
    Eigen::VectorXd w = C.col(j);
    const double norm = w.norm();
    if (norm > 0) w /= norm;
    if (class0_offset.dot(w) > 0) w = -w;
    out.directions.row(j) = w.transpose();
  }
}

// Class sizes and means into out; each label must be in [0, g) and each class hold at least 2 samples.
void class_statistics(const Eigen::Ref<const RowMatrixXd>& Y, const std::vector<int>& labels, int g, MLDA& out) {
  const Eigen::Index N = Y.rows(), p = Y.cols();
  out.class_sizes.assign(size_t(g), 0);
  out.class_means = RowMatrixXd::Zero(g, p);
  for (Eigen::Index i = 0; i < N; ++i) {
    const int c = labels[size_t(i)];
    if (c < 0 || c >= g)
      throw InputError("label " + std::to_string(c) + " of sample " + std::to_string(i) +
                       " is outside [0, " + std::to_string(g) + ")");
    ++out.class_sizes[size_t(c)];
    out.class_means.row(c) += Y.row(i);
  }
  for (int c = 0; c < g; ++c) {
    if (out.class_sizes[size_t(c)] < 2)
      throw InputError("class " + std::to_string(c) + " has " + std::to_string(out.class_sizes[size_t(c)]) +
                       " sample(s); mLDA needs at least 2 per class to estimate its spread");
    out.class_means.row(c) /= double(out.class_sizes[size_t(c)]);
  }
}

// Maximum-uncertainty regularisation of S_p: eigenvalues below their mean are raised to it (the floor),
// so only the eigenvectors above the mean (kept of them) are computed. Fills out's within_eigenvalues,
// mean_eigenvalue and n_raised.
SymmetricEigen regularised_within(const Eigen::MatrixXd& Sp, const Eigen::MatrixXd& B, MLDA& out, double& floor,
                                  Eigen::Index& kept) {
  const Eigen::Index p = Sp.rows();
  floor = 0;
  kept = 0;
  return symmetric_eigen_leading(Sp, [&](const Eigen::VectorXd& values) {
    const Eigen::VectorXd lam = values.cwiseMax(0.0);  // descending
    out.within_eigenvalues = lam;
    out.mean_eigenvalue = lam.sum() / double(p);
    // All classes collapsed to points: no spread to regularise with. Any positive
    // floor then gives the same directions (those of S_b), so pick one from S_b.
    floor = out.mean_eigenvalue;
    if (!(floor > 0)) floor = std::max(B.squaredNorm() / double(p), 1.0) * 1e-12;
    while (kept < p && !(lam(kept) < floor)) ++kept;
    out.n_raised = p - kept;
    return kept;
  });
}

// Whether fewer than k discriminant directions exist: an eigenvalue of G (descending) not above
// 1e-12 x the largest.
bool too_few_directions(const Eigen::VectorXd& values, Eigen::Index k) {
  const double top = std::max(values(0), 0.0);
  bool degenerate = !(top > 0);
  for (Eigen::Index j = 0; j < k; ++j) degenerate = degenerate || !(values(j) > 1e-12 * top);
  return degenerate;
}

// Fewer than g - 1 discriminant directions exist (class means coincide or are
// affinely dependent): complete them as the dense formulation does, with the
// eigenvectors of the whitened S_b, some of eigenvalue 0.
void complete_directions(const Eigen::MatrixXd& Sp, const Eigen::MatrixXd& B, double floor, Eigen::Index k, MLDA& out) {
  const SymmetricEigen full = symmetric_eigen(Sp);
  const Eigen::VectorXd lam = full.values.cwiseMax(0.0).cwiseMax(floor);
  const Eigen::MatrixXd W = full.vectors * lam.cwiseInverse().cwiseSqrt().asDiagonal();
  const Eigen::MatrixXd WB = B * W;  // S_b = B^T B, so W^T S_b W = (B W)^T (B W)
  const SymmetricEigen em = symmetric_eigen(WB.transpose() * WB);
  for (Eigen::Index j = 0; j < k; ++j) out.eigenvalues(j) = std::max(em.values(j), 0.0);
  store_directions(W * em.vectors.leftCols(k), B.row(0), out);
}

}  // namespace

MLDA fit_mlda(const Eigen::Ref<const RowMatrixXd>& Y, const std::vector<int>& labels, int g) {
  const Eigen::Index N = Y.rows(), p = Y.cols();
  if (g < 2) throw InputError("LDA needs at least 2 classes, got " + std::to_string(g));
  if (Eigen::Index(labels.size()) != N)
    throw InputError("got " + std::to_string(labels.size()) + " labels for " + std::to_string(N) + " samples");
  require_finite(Y, "the feature matrix");

  MLDA out;
  class_statistics(Y, labels, g, out);
  if (p == 0) throw InputError("mLDA: the samples do not vary (no feature dimensions left)");

  // Pooled within-class covariance (lower triangle) and the between-class scatter
  // S_b = B^T B, B's rows sqrt(n_c) (mean_c - grand mean): rank at most g - 1.
  RowMatrixXd D(N, p);
  for (Eigen::Index i = 0; i < N; ++i) D.row(i) = Y.row(i) - out.class_means.row(labels[size_t(i)]);
  Eigen::MatrixXd Sp = Eigen::MatrixXd::Zero(p, p);
  Sp.selfadjointView<Eigen::Lower>().rankUpdate(D.transpose(), 1.0 / double(N - g));
  const Eigen::RowVectorXd grand = Y.colwise().mean();
  Eigen::MatrixXd B(g, p);
  for (int c = 0; c < g; ++c)
    B.row(c) = std::sqrt(double(out.class_sizes[size_t(c)])) * (out.class_means.row(c) - grand);

  // S_p*^-1 = I / floor + V_big (diag(1 / lambda_big) - I / floor) V_big^T.
  double floor = 0;
  Eigen::Index kept = 0;
  const SymmetricEigen ew = regularised_within(Sp, B, out, floor, kept);
  const Eigen::VectorXd lam_big = out.within_eigenvalues.head(kept);
  const Eigen::MatrixXd& V = ew.vectors;  // p x kept
  auto apply_inverse = [&](const Eigen::MatrixXd& R) -> Eigen::MatrixXd {  // S_p*^-1 R
    const Eigen::VectorXd scale = lam_big.cwiseInverse().array() - 1.0 / floor;
    Eigen::MatrixXd out_r = R / floor;
    if (kept > 0) out_r.noalias() += V * (scale.asDiagonal() * (V.transpose() * R));
    return out_r;
  };

  // The discriminant directions, the leading eigenvectors of S_p*^-1 S_b: with
  // a_j the eigenvectors of the g x g matrix G = B S_p*^-1 B^T (same non-zero
  // eigenvalues), they are S_p*^-1 B^T a_j.
  const Eigen::MatrixXd C = apply_inverse(B.transpose());  // p x g
  Eigen::MatrixXd G = B * C;
  G = (0.5 * (G + G.transpose())).eval();
  const SymmetricEigen eb = symmetric_eigen(G);
  const Eigen::Index k = std::min<Eigen::Index>(g - 1, p);
  out.eigenvalues.resize(k);
  if (!too_few_directions(eb.values, k)) {
    for (Eigen::Index j = 0; j < k; ++j) out.eigenvalues(j) = eb.values(j);
    store_directions(C * eb.vectors.leftCols(k), B.row(0), out);
    return out;
  }
  complete_directions(Sp, B, floor, k, out);
  return out;
}

}  // namespace facetensor
