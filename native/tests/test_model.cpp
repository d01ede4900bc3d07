// model/: PCA, mLDA, HOSVD, the two-class direction and the tensor expression model, on small
// random data whose answer is known.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

#include "facetensor/model/hosvd.h"
#include "facetensor/model/mlda.h"
#include "facetensor/model/pca.h"
#include "facetensor/model/tensor_expression_model.h"
#include "facetensor/model/two_class_direction.h"

using namespace facetensor;

namespace {

RowMatrixXd gaussian(Eigen::Index rows, Eigen::Index cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  RowMatrixXd X(rows, cols);
  for (Eigen::Index i = 0; i < X.size(); ++i) X.data()[i] = normal(rng);
  return X;
}

// n samples per class, class 1 shifted by `shift` along `along` (unit).
RowMatrixXd two_classes(Eigen::Index n, const Eigen::VectorXd& along, double shift, std::vector<int>& labels,
                        unsigned seed) {
  RowMatrixXd X = gaussian(2 * n, along.size(), seed);
  labels.assign(size_t(2 * n), 0);
  for (Eigen::Index i = n; i < 2 * n; ++i) {
    X.row(i) += shift * along.transpose();
    labels[size_t(i)] = 1;
  }
  return X;
}

}  // namespace

TEST_CASE("fit_pca: orthonormal components, descending variances, exact reconstruction at full rank") {
  for (const Eigen::Index d : {Eigen::Index(5), Eigen::Index(40)}) {  // covariance route and Gram route (N < d)
    CAPTURE(d);
    const RowMatrixXd X = gaussian(12, d, 3);
    const PCA pca = fit_pca<double>(X);
    const Eigen::Index m = pca.variances.size();
    CHECK(m == std::min<Eigen::Index>(d, 11));
    CHECK((pca.components * pca.components.transpose() - Eigen::MatrixXd::Identity(m, m)).norm() < 1e-10);
    for (Eigen::Index j = 1; j < m; ++j) CHECK(pca.variances(j) <= pca.variances(j - 1));
    const RowMatrixXd back = (pca.scores * pca.components).rowwise() + pca.mean.transpose();
    CHECK((back - X).norm() < 1e-9 * X.norm());
    const RowMatrixXd centred = X.rowwise() - X.colwise().mean();
    CHECK(pca.total_variance == doctest::Approx(centred.squaredNorm() / 11).epsilon(1e-10));
    CHECK(pca.variances.sum() == doctest::Approx(pca.total_variance).epsilon(1e-10));
  }
}

TEST_CASE("fit_pca: max_modes keeps the leading modes; identical samples give none") {
  const RowMatrixXd X = gaussian(10, 30, 4);
  PCAOptions o;
  o.max_modes = 3;
  const PCA pca = fit_pca<double>(X, o);
  CHECK(pca.variances.size() == 3);
  CHECK(pca.components.rows() == 3);
  const PCA full = fit_pca<double>(X);
  CHECK((pca.variances - full.variances.head(3)).norm() < 1e-10);
  const RowMatrixXd same = RowMatrixXd::Ones(6, 8);
  CHECK(fit_pca<double>(same).variances.size() == 0);
}

TEST_CASE("fit_mlda: eigenvalues below the mean are raised to it, and the direction separates the classes") {
  Eigen::VectorXd along = Eigen::VectorXd::Zero(6);
  along(2) = 1;
  std::vector<int> labels;
  RowMatrixXd Y = two_classes(20, along, 5.0, labels, 5);
  for (Eigen::Index j = 0; j < Y.cols(); ++j) Y.col(j) *= 1.0 + j;  // unequal within-class spreads
  const MLDA lda = fit_mlda(Y, labels, 2);
  REQUIRE(lda.directions.rows() == 1);
  const Eigen::Index p = Y.cols();
  CHECK(lda.within_eigenvalues.size() == p);
  CHECK(lda.mean_eigenvalue == doctest::Approx(lda.within_eigenvalues.sum() / double(p)));
  Eigen::Index below = 0;
  for (Eigen::Index j = 0; j < p; ++j) below += lda.within_eigenvalues(j) < lda.mean_eigenvalue;
  CHECK(lda.n_raised == below);
  CHECK(lda.n_raised > 0);
  CHECK(lda.directions.row(0).norm() == doctest::Approx(1.0));
  // Pointing away from class 0, and nearly the shift's axis (the within-class spread there is small).
  const double m0 = lda.class_means.row(0).dot(lda.directions.row(0)), m1 = lda.class_means.row(1).dot(lda.directions.row(0));
  CHECK(m1 > m0);
  CHECK(std::abs(lda.directions(0, 2)) > 0.9);
  CHECK(lda.class_sizes == std::vector<Eigen::Index>{20, 20});
}

TEST_CASE("fit_two_class_direction: unit, oriented from class 0 to 1, along the shift, projections consistent") {
  const Eigen::Index d = 50;
  Eigen::VectorXd along = Eigen::VectorXd::Zero(d);
  along.head(5).setConstant(1 / std::sqrt(5.0));
  std::vector<int> labels;
  const RowMatrixXd X = two_classes(15, along, 8.0, labels, 6);
  const TwoClassDirection t = fit_two_class_direction<double>(X, labels);
  CHECK(t.direction.norm() == doctest::Approx(1.0));
  CHECK(t.mean1 > t.mean0);
  CHECK(t.direction.dot(along) > 0.8);
  CHECK(t.n0 == 15);
  CHECK(t.n1 == 15);
  const Eigen::VectorXd proj = (X.rowwise() - t.mean.transpose()) * t.direction;
  CHECK((proj - t.projections).norm() < 1e-9 * (1 + proj.norm()));
  // The classes separate along it: the gap is several within-class spreads.
  CHECK(t.mean1 - t.mean0 > 3 * std::max(t.sd0, t.sd1));
  // Swapping the labels flips the direction.
  std::vector<int> swapped(labels.size());
  for (size_t i = 0; i < labels.size(); ++i) swapped[i] = 1 - labels[i];
  CHECK(fit_two_class_direction<double>(X, swapped).direction.dot(t.direction) == doctest::Approx(-1.0).epsilon(1e-8));
}

TEST_CASE("hosvd: orthonormal factors, full-rank reconstruction exact, truncation error = dropped energy bound") {
  DenseTensor A;
  A.dims = {4, 3, 5};
  A.data = Eigen::Map<const Eigen::VectorXd>(gaussian(1, 60, 7).data(), 60);
  const HOSVD full = hosvd(A, {-1, -1, -1});
  for (size_t k = 0; k < 3; ++k) {
    const Eigen::MatrixXd& U = full.factors[k];
    CHECK((U.transpose() * U - Eigen::MatrixXd::Identity(U.cols(), U.cols())).norm() < 1e-10);
  }
  CHECK((reconstruct(full).data - A.data).norm() < 1e-10 * A.data.norm());
  // Truncated: the error is at most the square root of the dropped mode energies' sum.
  const HOSVD small = hosvd(A, {2, 2, 3});
  CHECK(small.core.dims == std::vector<Eigen::Index>{2, 2, 3});
  double dropped = 0;
  for (size_t k = 0; k < 3; ++k) dropped += small.mode_energies[k].tail(A.dims[k] - small.core.dims[k]).sum();
  const double err = (reconstruct(small).data - A.data).norm();
  CHECK(err > 0);
  CHECK(err <= std::sqrt(dropped) + 1e-10);
  // A mode left undecomposed keeps the identity.
  const HOSVD keep = hosvd(A, {-1, -1, -1}, 1.0, {1});
  CHECK((keep.factors[1] - Eigen::MatrixXd::Identity(3, 3)).norm() == 0);
}

TEST_CASE("mode_product and mode_gram agree with the unfolding") {
  DenseTensor A;
  A.dims = {2, 3, 4};
  A.data = Eigen::Map<const Eigen::VectorXd>(gaussian(1, 24, 8).data(), 24);
  const Eigen::MatrixXd G = mode_gram(A, 1);
  // Unfolding along mode 1: 3 x (2 * 4).
  Eigen::MatrixXd U(3, 8);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j)
      for (int l = 0; l < 4; ++l) U(j, 4 * i + l) = A.data(12 * i + 4 * j + l);
  CHECK((G - U * U.transpose()).norm() < 1e-12);
  const Eigen::MatrixXd M = gaussian(5, 3, 9);
  const DenseTensor B = mode_product(A, 1, M);
  CHECK(B.dims == std::vector<Eigen::Index>{2, 5, 4});
  Eigen::MatrixXd UB(5, 8);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 5; ++j)
      for (int l = 0; l < 4; ++l) UB(j, 4 * i + l) = B.data(20 * i + 4 * j + l);
  CHECK((UB - M * U).norm() < 1e-12);
}

TEST_CASE("fit_tensor_expression_model: a complete tensor rebuilds at full rank; a pair separates its expressions") {
  const int subjects = 6, expressions = 3, r = 8;
  const RowMatrixXd identity = gaussian(subjects, r, 10), expression = 4 * gaussian(expressions, r, 11);
  const RowMatrixXd noise = 0.1 * gaussian(subjects * expressions, r, 12);
  RowMatrixXd scores(subjects * expressions, r);
  std::vector<std::vector<int>> cells(2);
  for (int s = 0; s < subjects; ++s)
    for (int e = 0; e < expressions; ++e) {
      const int i = s * expressions + e;
      scores.row(i) = identity.row(s) + expression.row(e) + noise.row(i);
      cells[0].push_back(s);
      cells[1].push_back(e);
    }
  TensorExpressionOptions o;
  o.ranks = {-1, -1};
  o.pairs = {{0, 2}};
  const TensorExpressionModel model = fit_tensor_expression_model(scores, cells, {subjects, expressions}, o);
  CHECK(model.relative_error < 1e-10);
  REQUIRE(model.pairs.size() == 1);
  const PairDirection& p = model.pairs[0];
  CHECK(p.a == 0);
  CHECK(p.b == 2);
  CHECK(p.w.norm() == doctest::Approx(1.0));
  CHECK(p.mean_b > p.mean_a);
  CHECK(p.mean_b - p.mean_a > 3 * std::max(p.sd_a, p.sd_b));
  CHECK(p.n_a == subjects);
  CHECK(p.n_b == subjects);
  // Lower ranks lose some of it.
  o.ranks = {2, 1};
  CHECK(fit_tensor_expression_model(scores, cells, {subjects, expressions}, o).relative_error > 1e-3);
}
