#include "facetensor/reconstruct/photo_camera.h"

#include <cmath>
#include <string>

#include <Eigen/Dense>

#include "facetensor/core/errors.h"

namespace facetensor {

void check_camera(const Camera& c) {
  if (!c.rotation.allFinite() || !c.translation.allFinite() || !std::isfinite(c.scale) || !std::isfinite(c.focal) ||
      !c.principal.allFinite())
    throw InputError("camera: its numbers must be finite");
  const double orthogonality = (c.rotation * c.rotation.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-6 || c.rotation.determinant() < 0)
    throw InputError("camera: rotation is not a rotation (|R R^T - I| = " + std::to_string(orthogonality) +
                     ", det = " + std::to_string(c.rotation.determinant()) + ")");
  if (c.perspective && !(c.focal > 0)) throw InputError("camera: a perspective camera needs a focal length > 0");
  if (!c.perspective && !(c.scale > 0)) throw InputError("camera: a scaled-orthographic camera needs a scale > 0");
}

void project(const Camera& c, const Eigen::Ref<const RowMatrixXd>& points, RowMatrixXd& pixels,
             Eigen::VectorXd& depths) {
  check_camera(c);
  const Eigen::Index n = points.rows();
  pixels.resize(n, 2);
  depths.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d x = c.rotation * points.row(i).transpose();
    if (c.perspective) {
      const Eigen::Vector3d xc = x + c.translation;
      if (!(xc.z() > 0)) throw InputError("camera: point " + std::to_string(i) + " is behind the perspective camera");
      pixels.row(i) = (c.focal * xc.head<2>() / xc.z() + c.principal).transpose();
      depths[i] = xc.z();
    } else {
      pixels.row(i) = (c.scale * x.head<2>() + c.translation.head<2>()).transpose();
      depths[i] = x.z();
    }
  }
}

RowMatrixXd directions_to_camera(const Camera& c, const Eigen::Ref<const RowMatrixXd>& points) {
  RowMatrixXd out(points.rows(), 3);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (c.perspective) {
      const Eigen::Vector3d xc = c.rotation * points.row(i).transpose() + c.translation;
      out.row(i) = (-xc.normalized()).transpose();
    } else {
      out.row(i) << 0, 0, -1;
    }
  }
  return out;
}

}  // namespace facetensor
