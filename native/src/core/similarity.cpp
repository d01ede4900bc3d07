#include "facetensor/core/similarity.h"

#include <Eigen/LU>
#include <cmath>
#include <string>

#include "facetensor/core/checks.h"
#include "facetensor/core/errors.h"

namespace facetensor {

Similarity Similarity::inverse() const {
  Similarity out;
  out.R = R.transpose();
  out.s = 1 / s;
  out.t = -(out.R * t) / s;
  return out;
}

Similarity Similarity::compose(const Similarity& first) const {
  Similarity out;
  out.R = R * first.R;
  out.s = s * first.s;
  out.t = s * (R * first.t) + t;
  return out;
}

RowMatrixXd apply(const Similarity& T, const Eigen::Ref<const RowMatrixXd>& X) {
  if (X.cols() != 3) throw InputError("apply: the points must be n x 3, got " + std::to_string(X.cols()) + " columns");
  // A plain loop: an n x 3 by 3 x 3 product is not worth a BLAS call (nor its threads).
  const Eigen::Matrix3d A = T.s * T.R;
  RowMatrixXd P(X.rows(), 3);
  for (Eigen::Index i = 0; i < X.rows(); ++i) P.row(i) = (A * X.row(i).transpose() + T.t).transpose();
  return P;
}

void check_similarity(const Similarity& T, const char* where) {
  const std::string w(where);
  require_finite(T.R, w + ": R");
  require_finite(T.t, w + ": t");
  if ((T.R * T.R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 || T.R.determinant() < 0)
    throw InputError(w + ": R is not a rotation (orthonormal, det +1)");
  if (!(T.s > 0) || !std::isfinite(T.s)) throw InputError(w + ": the scale must be > 0");
}

}  // namespace facetensor
