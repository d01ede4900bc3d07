#include "facetensor/synthesise/thin_plate_spline.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <string>

#include "facetensor/core/checks.h"

namespace facetensor {

namespace {

void check_tps_inputs(const Eigen::Ref<const RowMatrixXd>& C, const Eigen::Ref<const RowMatrixXd>& Q,
                      double regularisation) {
  const Eigen::Index L = C.rows();
  if (C.cols() != 3 || Q.cols() != 3) throw InputError("thin-plate spline: points must be k x 3");
  if (L < 4) throw InputError("thin-plate spline: needs at least 4 landmarks, got " + std::to_string(L));
  if (!(regularisation >= 0)) throw InputError("thin-plate spline: regularisation must be >= 0");
  require_finite(C, "the landmarks");
  require_finite(Q, "the points to interpolate at");
}

// No two landmarks within 1e-9 x their spread (scale) of each other, and the centred landmarks Cc not
// on a line or a plane.
void check_landmark_spread(const Eigen::Ref<const RowMatrixXd>& C, const RowMatrixXd& Cc, double scale) {
  const Eigen::Index L = C.rows();
  for (Eigen::Index i = 0; i < L; ++i)
    for (Eigen::Index j = i + 1; j < L; ++j)
      if ((C.row(i) - C.row(j)).norm() <= 1e-9 * scale)
        throw InputError("thin-plate spline: landmarks " + std::to_string(i) + " and " + std::to_string(j) +
                         " are at the same place");
  Eigen::JacobiSVD<RowMatrixXd> spread(Cc);
  const Eigen::Vector3d sv = spread.singularValues();
  if (sv(2) <= 1e-3 * sv(0))
    throw InputError(std::string("thin-plate spline: the landmarks are ") +
                     (sv(1) <= 1e-3 * sv(0) ? "collinear" : "coplanar") +
                     "; the affine part is undetermined (spread them over the face)");
}

// [K + lambda I, P; P^T, 0], in units of the landmark spread for conditioning.
Eigen::MatrixXd spline_system(const RowMatrixXd& Cc, double scale, double regularisation) {
  const Eigen::Index L = Cc.rows();
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(L + 4, L + 4);
  for (Eigen::Index i = 0; i < L; ++i) {
    for (Eigen::Index j = 0; j < L; ++j) S(i, j) = (Cc.row(i) - Cc.row(j)).norm() / scale;
    S(i, i) += regularisation;
    S(i, L) = S(L, i) = 1;
    for (int c = 0; c < 3; ++c) S(i, L + 1 + c) = S(L + 1 + c, i) = Cc(i, c) / scale;
  }
  return S;
}

// The kernel and affine terms at every query, in the same units.
RowMatrixXd query_terms(const Eigen::Ref<const RowMatrixXd>& Q, const Eigen::RowVector3d& centre, const RowMatrixXd& Cc,
                        double scale) {
  const Eigen::Index L = Cc.rows(), n = Q.rows();
  RowMatrixXd E(n, L + 4);
  for (Eigen::Index q = 0; q < n; ++q) {
    const Eigen::RowVector3d p = (Q.row(q) - centre) / scale;
    for (Eigen::Index j = 0; j < L; ++j) E(q, j) = (p - Cc.row(j) / scale).norm();
    E(q, L) = 1;
    E.block(q, L + 1, 1, 3) = p;
  }
  return E;
}

}  // namespace

ThinPlateSpline fit_thin_plate_spline(const Eigen::Ref<const RowMatrixXd>& C, const Eigen::Ref<const RowMatrixXd>& Q,
                                      double regularisation) {
  check_tps_inputs(C, Q, regularisation);
  const Eigen::Index L = C.rows();
  const Eigen::RowVector3d centre = C.colwise().mean();
  const RowMatrixXd Cc = C.rowwise() - centre;
  const double scale = std::sqrt(Cc.squaredNorm() / double(L));
  if (!(scale > 0)) throw InputError("thin-plate spline: all landmarks coincide");
  check_landmark_spread(C, Cc, scale);

  const Eigen::MatrixXd S = spline_system(Cc, scale, regularisation);
  Eigen::JacobiSVD<Eigen::MatrixXd> ssv(S);
  const double smax = ssv.singularValues()(0), smin = ssv.singularValues()(L + 3);
  ThinPlateSpline tps;
  tps.condition = smin > 0 ? smax / smin : INFINITY;
  if (!(tps.condition < 1e12))
    throw InputError("thin-plate spline: the landmark system is singular (condition " +
                     std::to_string(tps.condition) + "); check for near-duplicate landmarks");
  // Only the first L columns of S^-1 matter: the right-hand side is [values; 0].
  const Eigen::MatrixXd Sinv = Eigen::PartialPivLU<Eigen::MatrixXd>(S).inverse().leftCols(L);
  const RowMatrixXd E = query_terms(Q, centre, Cc, scale);
  tps.weights.noalias() = E * Sinv;
  return tps;
}

RowMatrixXf apply_thin_plate_spline(const ThinPlateSpline& tps, const Eigen::Ref<const RowMatrixXd>& values,
                                    double scale) {
  if (values.rows() != tps.weights.cols() || values.cols() != 3)
    throw InputError("thin-plate spline: got " + std::to_string(values.rows()) + " values for " +
                     std::to_string(tps.weights.cols()) + " landmarks");
  require_finite(values, "the landmark values");
  return (tps.weights * (values * scale)).cast<float>();
}

}  // namespace facetensor
