#include "facetensor/register/procrustes.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <string>

#include "facetensor/core/checks.h"

namespace facetensor {

ProcrustesFit procrustes(const Eigen::Ref<const RowMatrixXd>& src, const Eigen::Ref<const RowMatrixXd>& dst,
                      bool with_scale) {
  if (src.cols() != 3 || dst.cols() != 3 || src.rows() != dst.rows())
    throw InputError("procrustes: needs two L x 3 point sets of the same size, got " + std::to_string(src.rows()) +
                     " and " + std::to_string(dst.rows()) + " points");
  if (src.rows() < 3) throw InputError("procrustes: needs at least 3 corresponding points");
  require_finite(src, "the source points");
  require_finite(dst, "the target points");
  const Eigen::RowVector3d ms = src.colwise().mean(), md = dst.colwise().mean();
  const RowMatrixXd a = src.rowwise() - ms, b = dst.rowwise() - md;
  const Eigen::Matrix3d cov = b.transpose() * a / double(src.rows());
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  if (sv(1) <= 1e-12 * std::max(sv(0), 1e-300))
    throw InputError("procrustes: the points are collinear (or coincide); the rotation is undefined");
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;  // no reflections
  Similarity out;
  out.R = svd.matrixU() * D * svd.matrixV().transpose();
  const double var_src = a.squaredNorm() / double(src.rows());
  out.s = with_scale ? (sv.asDiagonal() * D).trace() / var_src : 1.0;
  out.t = md.transpose() - out.s * out.R * ms.transpose();
  double sum = 0;
  for (Eigen::Index i = 0; i < src.rows(); ++i)
    sum += (out.apply(src.row(i).transpose()) - dst.row(i).transpose()).squaredNorm();
  return {out, std::sqrt(sum / double(src.rows()))};
}

}  // namespace facetensor
