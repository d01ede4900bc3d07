#include "facetensor/register/fit_morphable_model.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <string>

#include "facetensor/core/checks.h"
#include "facetensor/core/triangle_mesh.h"

namespace facetensor {

namespace {

// The model, landmark and option checks, with fit_morphable_model's messages.
void check_fit_inputs(const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const RowMatrixXf>& basis,
                      const Eigen::Ref<const Eigen::VectorXd>& sd, const Eigen::Ref<const TriangleIndices>& F,
                      const std::vector<int64_t>& landmark_vertices, const Eigen::Ref<const RowMatrixXd>& landmark_points,
                      const MorphableModelFitOptions& o) {
  validate_triangle_mesh(mean, F, "fit_morphable_model: the template");
  const Eigen::Index n = mean.rows(), k = basis.rows();
  if (basis.cols() != 3 * n)
    throw InputError("fit_morphable_model: the basis must be k x " + std::to_string(3 * n) + " (3 per vertex), got " +
                     std::to_string(basis.rows()) + " x " + std::to_string(basis.cols()));
  if (sd.size() != k)
    throw InputError("fit_morphable_model: " + std::to_string(sd.size()) + " prior sds for " + std::to_string(k) + " shapes");
  require_finite(basis, "fit_morphable_model: the basis");
  for (Eigen::Index j = 0; j < k; ++j)
    if (!(sd(j) > 0) || !std::isfinite(sd(j)))
      throw InputError("fit_morphable_model: prior sd " + std::to_string(j) + " must be > 0");
  check_landmarks(landmark_vertices, landmark_points, n, "fit_morphable_model");
  if (o.iterations < 1) throw InputError("fit_morphable_model: iterations must be >= 1");
  if (!(o.regularisation_start > 0) || !(o.regularisation_end > 0))
    throw InputError("fit_morphable_model: the regularisation must be > 0");
  if (!(o.landmark_weight >= 0)) throw InputError("fit_morphable_model: the landmark weight must be >= 0");
  if (o.max_points < 1) throw InputError("fit_morphable_model: max_points must be >= 1");
  check_rules(o.rules, "fit_morphable_model");
}

// An even subsample of the n vertices (every stride-th), at most about max_points.
std::vector<Eigen::Index> even_sample(Eigen::Index n, Eigen::Index max_points) {
  const Eigen::Index stride = std::max<Eigen::Index>(1, (n + max_points - 1) / max_points);
  std::vector<Eigen::Index> sample;
  for (Eigen::Index i = 0; i < n; i += stride) sample.push_back(i);
  return sample;
}

// Pairs: the sampled vertices of the posed model Y and their closest scan points, into cp and keep;
// the posed sample into P. Returns the kept count, the RMS of the kept distances into rms.
Eigen::Index sample_pairs(const RowMatrixXd& Y, const Eigen::Ref<const TriangleIndices>& F,
                          const std::vector<Eigen::Index>& sample, const Similarity& pose, const SurfaceIndex& scan,
                          const CorrespondenceRules& rules, int it, RowMatrixXd& P, ClosestPoints& cp,
                          std::vector<bool>& keep, std::vector<double>& scratch, std::vector<double>& rms) {
  const Eigen::Index ns = Eigen::Index(sample.size());
  RowMatrixXd Ys(ns, 3);
  for (Eigen::Index r = 0; r < ns; ++r) Ys.row(r) = Y.row(sample[size_t(r)]);
  const RowMatrixXd normals_all = vertex_normals(Y, F);
  RowMatrixXd normals(ns, 3);
  for (Eigen::Index r = 0; r < ns; ++r) normals.row(r) = (pose.R * normals_all.row(sample[size_t(r)]).transpose()).transpose();
  P = apply(pose, Ys);
  const Eigen::Index count = find_correspondences(scan, P, normals, rules, cp, keep, scratch);
  if (count < 4)
    throw InputError("fit_morphable_model: only " + std::to_string(count) + " pairs survive the rejection at iteration " +
                     std::to_string(it) + "; is the initial pose close enough?");
  double sum = 0;
  for (Eigen::Index r = 0; r < ns; ++r)
    if (keep[size_t(r)]) sum += cp.distances(r) * cp.distances(r);
  rms.push_back(std::sqrt(sum / double(count)));
  return count;
}

// The rows of the Gauss-Newton system, one at a time: unknowns a small rotation w, a relative scale
// change (with_scale), a translation, then the k coefficient changes.
struct GaussNewtonRows {
  const Eigen::Ref<const RowMatrixXf>& basis;
  const Similarity& pose;
  bool with_scale;
  Eigen::Matrix3d sR;
  Eigen::MatrixXd J;
  Eigen::VectorXd res;
  Eigen::Index at = 0;
  static constexpr Eigen::Index q = 7;

  GaussNewtonRows(const Eigen::Ref<const RowMatrixXf>& basis_, const Similarity& pose_, bool with_scale_,
                  Eigen::Index rows)
      : basis(basis_), pose(pose_), with_scale(with_scale_), sR(pose_.s * pose_.R),
        J(Eigen::MatrixXd::Zero(rows, q + basis_.rows())), res(rows) {}

  // d p / d (w, scale, t) at p = sR y + t: [-[sRy]_x, sRy, I]; d p / d c = sR B_v.
  void add(Eigen::Index v, const Eigen::Vector3d& p, const Eigen::Vector3d& dir, double target_offset, double w) {
    const Eigen::Index k = basis.rows();
    const Eigen::Vector3d a = p - pose.t;  // sR y
    J.block<1, 3>(at, 0) = w * a.cross(dir).transpose();
    J(at, 3) = with_scale ? w * a.dot(dir) : 0.0;
    J.block<1, 3>(at, 4) = w * dir.transpose();
    const Eigen::Vector3d g = sR.transpose() * dir;  // basis columns of vertex v, projected on dir
    for (int c = 0; c < 3; ++c)
      if (g(c) != 0) J.block(at, q, 1, k) += w * g(c) * basis.col(3 * v + c).transpose().cast<double>();
    res(at++) = w * (dir.dot(p) - target_offset);
  }
};

// One Gauss-Newton step on pose and coefficients together, applied to out.pose and out.coefficients:
// point-to-plane rows for the pairs (the scan vertex normal at the pair), point-to-point rows for the
// landmarks; the prior, weighted by lambda, on the coefficients.
void gauss_newton_step(const Eigen::Ref<const RowMatrixXf>& basis, const Eigen::VectorXd& prior, double lambda,
                       const RowMatrixXd& Y, const std::vector<Eigen::Index>& sample, const RowMatrixXd& P,
                       const SurfaceIndex& scan, const ClosestPoints& cp, const std::vector<bool>& keep,
                       Eigen::Index count, const std::vector<int64_t>& landmark_vertices,
                       const Eigen::Ref<const RowMatrixXd>& landmark_points, const MorphableModelFitOptions& o,
                       MorphableModelFit& out) {
  const Eigen::Index k = basis.rows(), ns = Eigen::Index(sample.size());
  const size_t L = landmark_vertices.size();
  GaussNewtonRows rows(basis, out.pose, o.with_scale, count + 3 * Eigen::Index(L));
  for (Eigen::Index r = 0; r < ns; ++r)
    if (keep[size_t(r)]) {
      const Eigen::Vector3d nq = scan.normals.row(cp.nearest_vertex[size_t(r)]).transpose();
      rows.add(sample[size_t(r)], P.row(r).transpose(), nq, nq.dot(cp.points.row(r).transpose()), 1.0);
    }
  for (size_t l = 0; l < L; ++l) {
    const Eigen::Vector3d p = rows.sR * Y.row(landmark_vertices[l]).transpose() + out.pose.t;
    for (int c = 0; c < 3; ++c)
      rows.add(landmark_vertices[l], p, Eigen::Vector3d::Unit(c), landmark_points(Eigen::Index(l), c), o.landmark_weight);
  }
  const Eigen::MatrixXd& J = rows.J;
  Eigen::MatrixXd A = J.transpose() * J;
  Eigen::VectorXd g = -(J.transpose() * rows.res);
  A.diagonal().tail(k) += lambda * prior;
  g.tail(k) -= lambda * prior.cwiseProduct(out.coefficients);
  if (!o.with_scale) A(3, 3) += 1;  // the scale column is zero: keep the system regular
  const Eigen::VectorXd step = A.ldlt().solve(g);
  require_finite(step, "fit_morphable_model: the step");
  const Eigen::Vector3d w = step.head<3>();
  const double angle = w.norm();
  const Eigen::Matrix3d dR = angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
  // p' = t + dt + (1 + ds) dR sR y: new R = dR R, s = (1 + ds) s, t = t + dt.
  out.pose.R = Eigen::Quaterniond(dR * out.pose.R).normalized().toRotationMatrix();
  out.pose.s *= 1 + (o.with_scale ? step(3) : 0.0);
  if (!(out.pose.s > 0)) throw InputError("fit_morphable_model: the scale collapsed; is the initial pose close enough?");
  out.pose.t += step.segment<3>(4);
  out.coefficients += step.tail(k);
}

}  // namespace

MorphableModelFit fit_morphable_model(const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const RowMatrixXf>& basis,
                              const Eigen::Ref<const Eigen::VectorXd>& sd,
                              const Eigen::Ref<const TriangleIndices>& F, const SurfaceIndex& scan,
                              const std::vector<int64_t>& landmark_vertices,
                              const Eigen::Ref<const RowMatrixXd>& landmark_points, const Similarity& initial,
                              const MorphableModelFitOptions& o) {
  check_fit_inputs(mean, basis, sd, F, landmark_vertices, landmark_points, o);
  const Eigen::Index n = mean.rows(), k = basis.rows();
  // An even subsample of the vertices, plus the landmarks with their weight.
  const std::vector<Eigen::Index> sample = even_sample(n, o.max_points);

  MorphableModelFit out;
  out.coefficients = Eigen::VectorXd::Zero(k);
  out.pose = initial;
  RowMatrixXd Y = mean;  // model frame
  RowMatrixXd P;
  ClosestPoints cp;
  std::vector<bool> keep;
  std::vector<double> scratch;
  const Eigen::VectorXd prior = sd.cwiseInverse().cwiseAbs2();
  for (int it = 0; it < o.iterations; ++it) {
    const Eigen::Index count = sample_pairs(Y, F, sample, out.pose, scan, o.rules, it, P, cp, keep, scratch, out.rms);
    const double t = o.iterations > 1 ? double(it) / double(o.iterations - 1) : 1.0;
    const double lambda = o.regularisation_start * std::pow(o.regularisation_end / o.regularisation_start, t);
    gauss_newton_step(basis, prior, lambda, Y, sample, P, scan, cp, keep, count, landmark_vertices, landmark_points, o,
                      out);
    const Eigen::VectorXd flat = mean.reshaped<Eigen::RowMajor>() + basis.transpose().cast<double>() * out.coefficients;
    Y = flat.reshaped<Eigen::RowMajor>(n, 3);
    ++out.iterations;
  }
  out.model_vertices = Y;
  out.vertices = apply(out.pose, Y);
  return out;
}

}  // namespace facetensor
