#include "facetensor/reconstruct/camera.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>

#include "facetensor/core/checks.h"

namespace facetensor {

RowMatrixXd project(const Camera& camera, const Eigen::Ref<const RowMatrixXd>& X) {
  RowMatrixXd out(X.rows(), 2);
  for (Eigen::Index i = 0; i < X.rows(); ++i) out.row(i) = camera.project(X.row(i).transpose()).transpose();
  return out;
}

void check_camera(const Camera& c) {
  if (!c.R.allFinite() || !c.t.allFinite() || !std::isfinite(c.s) || !std::isfinite(c.focal) ||
      !c.principal_point.allFinite())
    throw InputError("camera: its numbers must be finite");
  const double orthogonality = (c.R * c.R.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-6 || c.R.determinant() < 0)
    throw InputError("camera: R is not a rotation (|R R^T - I| = " + std::to_string(orthogonality) +
                     ", det = " + std::to_string(c.R.determinant()) + ")");
  if (c.perspective && !(c.focal > 0)) throw InputError("camera: a perspective camera needs a focal length > 0");
  if (!c.perspective && !(c.s > 0)) throw InputError("camera: a scaled-orthographic camera needs a scale s > 0");
}

void project(const Camera& c, const Eigen::Ref<const RowMatrixXd>& points, RowMatrixXd& pixels,
             Eigen::VectorXd& depths) {
  check_camera(c);
  const Eigen::Index n = points.rows();
  pixels.resize(n, 2);
  depths.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d x = c.R * points.row(i).transpose();
    if (c.perspective) {
      const Eigen::Vector3d xc = x + c.t;
      if (!(xc.z() > 0)) throw InputError("camera: point " + std::to_string(i) + " is behind the perspective camera");
      pixels.row(i) = (c.focal * xc.head<2>() / xc.z() + c.principal_point).transpose();
      depths[i] = xc.z();
    } else {
      pixels.row(i) = (c.s * x.head<2>() + c.t.head<2>()).transpose();
      depths[i] = x.z();
    }
  }
}

RowMatrixXd directions_to_camera(const Camera& c, const Eigen::Ref<const RowMatrixXd>& points) {
  RowMatrixXd out(points.rows(), 3);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (c.perspective) {
      const Eigen::Vector3d xc = c.R * points.row(i).transpose() + c.t;
      out.row(i) = (-xc.normalized()).transpose();
    } else {
      out.row(i) << 0, 0, -1;
    }
  }
  return out;
}

void nearest_scaled_rotation(const Eigen::Matrix<double, 2, 3>& A, Eigen::Matrix3d& R, double& s) {
  Eigen::JacobiSVD<Eigen::Matrix<double, 2, 3>> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector2d sv = svd.singularValues();
  if (!(sv(1) > 1e-9 * std::max(sv(0), 1e-300)))
    throw InputError("the camera is degenerate: the landmarks do not determine two image axes");
  const Eigen::Matrix<double, 2, 3> rows = svd.matrixU() * svd.matrixV().leftCols<2>().transpose();
  R.row(0) = rows.row(0);
  R.row(1) = rows.row(1);
  R.row(2) = rows.row(0).cross(rows.row(1));
  s = sv.mean();
}

Camera fit_scaled_orthographic(const Eigen::Ref<const RowMatrixXd>& points, const Eigen::Ref<const RowMatrixXd>& model) {
  const Eigen::Index L = points.rows();
  if (points.cols() != 2 || model.cols() != 3 || model.rows() != L)
    throw InputError("fit_scaled_orthographic: points must be L x 2 and model L x 3, the same L");
  if (L < 4) throw InputError("fit_scaled_orthographic: needs at least 4 point pairs, got " + std::to_string(L));
  require_finite(points, "the image points");
  require_finite(model, "the model points");
  // Centre both sides: the affine camera's translation drops out, and the 2 x 3 part is the least
  // squares solution of Xc A^T = xc.
  const Eigen::RowVector3d mc = model.colwise().mean();
  const Eigen::RowVector2d pc = points.colwise().mean();
  const RowMatrixXd X = model.rowwise() - mc;
  const RowMatrixXd x = points.rowwise() - pc;
  Eigen::JacobiSVD<RowMatrixXd> shape(X);
  const Eigen::Vector3d sv = shape.singularValues();
  if (!(sv(1) > 1e-6 * sv(0)))
    throw InputError("the landmarks' model points are collinear: they do not determine a camera");
  const Eigen::Matrix3d XtX = X.transpose() * X;
  const Eigen::Matrix<double, 3, 2> Xtx = X.transpose() * x;
  // Planar landmark sets (rank 2) still determine the camera's rows up to the plane's normal
  // component; a tiny ridge keeps the solve defined and the rotation projection fills in the rest.
  const Eigen::Matrix3d reg = XtX + 1e-12 * XtX.trace() * Eigen::Matrix3d::Identity();
  const Eigen::Matrix<double, 2, 3> A = reg.ldlt().solve(Xtx).transpose();
  Camera cam;
  nearest_scaled_rotation(A, cam.R, cam.s);
  cam.t.head<2>() = pc.transpose() - cam.s * (cam.R.topRows<2>() * mc.transpose());
  return cam;
}

double default_focal_length(double width, double height) { return 50.0 / 36.0 * std::max(width, height); }

double focal_length_from_35mm(double focal_35mm, double width, double height) {
  return focal_35mm / 36.0 * std::max(width, height);
}

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d K;
  K << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return K;
}

Eigen::Matrix3d exp_rotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity() + skew(w);
  const Eigen::Matrix3d K = skew(w / a);
  return Eigen::Matrix3d::Identity() + std::sin(a) * K + (1 - std::cos(a)) * K * K;
}

double squared_error(const Camera& cam, const Eigen::Ref<const RowMatrixXd>& points,
                     const Eigen::Ref<const RowMatrixXd>& model) {
  double e = 0;
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    e += (cam.project(model.row(i).transpose()) - points.row(i).transpose()).squaredNorm();
  return e;
}

}  // namespace

Camera refine_perspective(const Eigen::Ref<const RowMatrixXd>& points, const Eigen::Ref<const RowMatrixXd>& model,
                          const Camera& initial, double focal, const Eigen::Vector2d& principal_point,
                          const PerspectiveRefinementOptions& options, double* rms) {
  const Eigen::Index L = points.rows();
  if (points.cols() != 2 || model.cols() != 3 || model.rows() != L || L < 4)
    throw InputError("refine_perspective: points must be L x 2 and model L x 3, L >= 4");
  if (!(focal > 0) || !std::isfinite(focal)) throw InputError("refine_perspective: the focal length must be > 0");
  require_finite(points, "the image points");
  require_finite(model, "the model points");
  if (initial.perspective) throw InputError("refine_perspective: the initial camera must be scaled orthographic");
  Camera cam;
  cam.perspective = true;
  cam.R = initial.R;
  cam.focal = focal;
  cam.principal_point = principal_point;
  // The orthographic camera is the perspective one seen from far away: put the model's centroid
  // at the depth where f / z equals the orthographic scale, and keep its image position.
  const Eigen::Vector3d centroid = model.colwise().mean().transpose();
  const double depth = focal / initial.s;
  const Eigen::Vector2d image_centroid = initial.project(centroid);
  const Eigen::Vector3d c_cam(depth * (image_centroid.x() - principal_point.x()) / focal,
                              depth * (image_centroid.y() - principal_point.y()) / focal, depth);
  cam.t = c_cam - cam.R * centroid;
  double error = squared_error(cam, points, model);
  for (int it = 0; it < options.iterations; ++it) {
    Eigen::Matrix<double, 6, 6> JtJ = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> Jtr = Eigen::Matrix<double, 6, 1>::Zero();
    for (Eigen::Index i = 0; i < L; ++i) {
      const Eigen::Vector3d RX = cam.R * model.row(i).transpose();
      const Eigen::Vector3d c = RX + cam.t;
      const double iz = 1.0 / c.z();
      Eigen::Matrix<double, 2, 3> dproj;  // d(f c_xy / c_z) / dc
      dproj << focal * iz, 0, -focal * c.x() * iz * iz, 0, focal * iz, -focal * c.y() * iz * iz;
      Eigen::Matrix<double, 2, 6> J;
      J.leftCols<3>() = -dproj * skew(RX);  // R <- exp(w) R: dc/dw = -[RX]x
      J.rightCols<3>() = dproj;
      const Eigen::Vector2d r = focal * c.head<2>() * iz + principal_point - points.row(i).transpose();
      JtJ += J.transpose() * J;
      Jtr += J.transpose() * r;
    }
    const Eigen::Matrix<double, 6, 1> step = -(JtJ + 1e-9 * JtJ.trace() * Eigen::Matrix<double, 6, 6>::Identity()).ldlt().solve(Jtr);
    Camera next = cam;
    next.R = exp_rotation(step.head<3>()) * cam.R;
    next.t = cam.t + step.tail<3>();
    const double next_error = squared_error(next, points, model);
    if (!(next_error <= error)) break;  // Gauss-Newton overshot; the previous camera stands
    const bool small = error - next_error <= options.tolerance * error;
    cam = next;
    error = next_error;
    if (small) break;
  }
  if (rms) *rms = std::sqrt(error / double(L));
  return cam;
}

Eigen::Vector3d head_angles(const Eigen::Matrix3d& R) {
  // R = F H with F the frontal view diag(1, -1, -1); H = Rz(roll) Ry(yaw) Rx(pitch).
  const Eigen::Matrix3d H = Eigen::Vector3d(1, -1, -1).asDiagonal() * R;
  const double to_deg = 180.0 / M_PI;
  const double yaw = std::asin(std::clamp(-H(2, 0), -1.0, 1.0));
  const double pitch = std::atan2(H(2, 1), H(2, 2));
  const double roll = std::atan2(H(1, 0), H(0, 0));
  return Eigen::Vector3d(yaw, pitch, roll) * to_deg;
}

}  // namespace facetensor
