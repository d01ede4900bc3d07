#include "facetensor/register/rigid_icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "facetensor/core/checks.h"
#include "facetensor/core/correspondence_rules.h"
#include "facetensor/register/nearest_neighbours.h"

namespace facetensor {

namespace {

void check_points(const Eigen::Ref<const RowMatrixXd>& X, const std::string& what) {
  if (X.cols() != 3)
    throw InputError("rigid_icp: " + what + " must be n x 3, got " + std::to_string(X.rows()) + " x " +
                     std::to_string(X.cols()));
  if (X.rows() == 0) throw InputError("rigid_icp: " + what + " are empty");
  require_finite(X, what);
}

// The rules of rigid_icp's options (points have no boundary).
CorrespondenceRules rules_of(const RigidIcpOptions& o) {
  CorrespondenceRules rules;
  rules.reject_distance = o.reject_distance;
  rules.reject_factor = o.reject_factor;
  rules.reject_angle_degrees = o.reject_angle_degrees;
  rules.reject_boundary = false;
  rules.threads = o.threads;
  return rules;
}

// Reusable memory for the pairs' distances and normals.
struct PairScratch {
  Eigen::VectorXd distances;
  RowMatrixXd target_normals, source_normals;
  std::vector<double> values;
};

// The pairs of nn (each source point's nearest target point) that the rules keep, into keep; returns
// their count.
Eigen::Index select_pairs(const Neighbours& nn, const Eigen::Ref<const RowMatrixXd>& target_normals,
                          const Eigen::Ref<const RowMatrixXd>& source_normals, const Similarity& T,
                          const CorrespondenceRules& rules, PairScratch& pair, std::vector<bool>& keep) {
  const Eigen::Index n = nn.indices.rows();
  pair.distances = nn.squared_distances.col(0).cwiseSqrt();  // infinity where no target point is in range
  pair.target_normals.setZero(n, 3);
  for (Eigen::Index i = 0; i < n; ++i)
    if (nn.indices(i, 0) >= 0) pair.target_normals.row(i) = target_normals.row(nn.indices(i, 0));
  const bool angle_test = source_normals.rows() > 0 && rules.reject_angle_degrees < 180;
  pair.source_normals.resize(angle_test ? n : 0, 3);
  if (angle_test)
    for (Eigen::Index i = 0; i < n; ++i)
      pair.source_normals.row(i) = (T.R * source_normals.row(i).transpose()).transpose();
  return select_inliers(rules, pair.distances, pair.source_normals, pair.target_normals, {}, keep, pair.values);
}

// The target normals: one per target point, unit or zero.
void check_target_normals(const Eigen::Ref<const RowMatrixXd>& target, const Eigen::Ref<const RowMatrixXd>& target_normals) {
  if (target_normals.rows() != target.rows() || target_normals.cols() != 3)
    throw InputError("rigid_icp: the target normals must be " + std::to_string(target.rows()) + " x 3 (one per " +
                     "target point), got " + std::to_string(target_normals.rows()) + " x " +
                     std::to_string(target_normals.cols()));
  require_finite(target_normals, "the target normals");
  for (Eigen::Index i = 0; i < target_normals.rows(); ++i) {
    const double len = target_normals.row(i).norm();
    if (len != 0 && std::abs(len - 1) > 1e-3)
      throw InputError("rigid_icp: the target normals must be unit (or zero), row " + std::to_string(i) +
                       " has length " + std::to_string(len));
  }
}

// The source normals (optional), the initial pose and the iteration options.
void check_source_normals_and_start(const Eigen::Ref<const RowMatrixXd>& source,
                                    const Eigen::Ref<const RowMatrixXd>& source_normals, const Similarity& initial,
                                    const RigidIcpOptions& o) {
  if (source_normals.rows() != 0 && (source_normals.rows() != source.rows() || source_normals.cols() != 3))
    throw InputError("rigid_icp: the source normals must be " + std::to_string(source.rows()) + " x 3 or absent, got " +
                     std::to_string(source_normals.rows()) + " x " + std::to_string(source_normals.cols()));
  if (source_normals.rows() != 0) require_finite(source_normals, "the source normals");
  require_finite(initial.R, "the initial rotation");
  require_finite(initial.t, "the initial translation");
  if ((initial.R * initial.R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 || initial.R.determinant() < 0)
    throw InputError("rigid_icp: the initial R is not a rotation (orthonormal, det +1)");
  if (!(initial.s > 0) || !std::isfinite(initial.s)) throw InputError("rigid_icp: the initial scale must be > 0");
  if (o.max_iterations < 0) throw InputError("rigid_icp: max_iterations must be >= 0");
  if (!(o.tolerance >= 0)) throw InputError("rigid_icp: the tolerance must be >= 0");
}

// The linearised point-to-plane system of the kept pairs, about their centroid c (returned in c):
// unknowns a small rotation, a translation and (7th) a relative scale change. Returns the sum of the
// squared point-to-plane residuals.
double point_to_plane_system(const RowMatrixXd& P, const Neighbours& nn, const Eigen::Ref<const RowMatrixXd>& target,
                             const Eigen::Ref<const RowMatrixXd>& target_normals, const std::vector<bool>& keep,
                             Eigen::Index count, Eigen::Vector3d& c, Eigen::Matrix<double, 7, 7>& AtA,
                             Eigen::Matrix<double, 7, 1>& Atb) {
  const Eigen::Index n = P.rows();
  c = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i)
    if (keep[size_t(i)]) c += P.row(i).transpose();
  c /= double(count);
  AtA = Eigen::Matrix<double, 7, 7>::Zero();
  Atb = Eigen::Matrix<double, 7, 1>::Zero();
  double sum = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!keep[size_t(i)]) continue;
    const Eigen::Vector3d p = P.row(i).transpose() - c;
    const Eigen::Vector3d nt = target_normals.row(nn.indices(i, 0)).transpose();
    const double r = (P.row(i) - target.row(nn.indices(i, 0))).dot(nt.transpose());
    Eigen::Matrix<double, 7, 1> a;
    a << p.cross(nt), nt, p.dot(nt);
    AtA.selfadjointView<Eigen::Lower>().rankUpdate(a);
    Atb -= r * a;
    sum += r * r;
  }
  return sum;
}

// Solves the system for one step and returns the pose after it: p' = c + factor dR (p - c) + tau.
Similarity step_pose(const Eigen::Matrix<double, 7, 7>& AtA, const Eigen::Matrix<double, 7, 1>& Atb, int unknowns,
                     const Eigen::Vector3d& c, const Similarity& T, bool with_scale, Eigen::Index count, int it) {
  const Eigen::MatrixXd M = AtA.topLeftCorner(unknowns, unknowns).selfadjointView<Eigen::Lower>();
  Eigen::LDLT<Eigen::MatrixXd> ldlt(M);
  const Eigen::VectorXd D = ldlt.vectorD().cwiseAbs();
  if (ldlt.info() != Eigen::Success || !(D.minCoeff() > 1e-12 * std::max(D.maxCoeff(), 1e-300)))
    throw InputError("rigid_icp: the " + std::to_string(count) + " inlier pairs at iteration " + std::to_string(it) +
                     " do not fix the motion (the matched target is flat, a line or a sphere)");
  const Eigen::VectorXd x = ldlt.solve(Atb.head(unknowns));
  const Eigen::Vector3d w = x.head<3>(), tau = x.segment<3>(3);
  const double factor = with_scale ? 1 + x(6) : 1.0;
  if (!(factor > 0)) throw InputError("rigid_icp: the scale step collapsed the source (scale factor <= 0)");
  const double angle = w.norm();
  const Eigen::Matrix3d dR =
      angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
  // p' = c + factor dR (p - c) + tau, with p = s R x + t.
  Similarity next;
  next.R = dR * T.R;
  next.s = factor * T.s;
  next.t = factor * dR * (T.t - c) + c + tau;
  // Re-orthonormalise R against drift (the polar factor, nearest rotation).
  const Eigen::Quaterniond qR(next.R);
  next.R = qR.normalized().toRotationMatrix();
  return next;
}

// The final evaluation at T: true nearest distances (no radius), then the same rules.
void evaluate_final(const NearestNeighbours& tree, const Eigen::Ref<const RowMatrixXd>& source,
                    const Eigen::Ref<const RowMatrixXd>& target, const Eigen::Ref<const RowMatrixXd>& target_normals,
                    const Eigen::Ref<const RowMatrixXd>& source_normals, const Similarity& T,
                    const CorrespondenceRules& rules, int threads, PairScratch& pair, RigidIcp& out) {
  const Eigen::Index n = source.rows();
  const RowMatrixXd P = apply(T, source);
  const Neighbours nn = nearest_neighbours(tree, P, 1, std::numeric_limits<double>::infinity(), threads);
  out.residuals = nn.squared_distances.col(0).cwiseSqrt();
  out.n_inliers = select_pairs(nn, target_normals, source_normals, T, rules, pair, out.inlier_mask);
  double sum = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    if (out.inlier_mask[size_t(i)]) {
      const double r = (P.row(i) - target.row(nn.indices(i, 0))).dot(target_normals.row(nn.indices(i, 0)));
      sum += r * r;
    }
  out.transform = T;
  out.final_rms = out.n_inliers > 0 ? std::sqrt(sum / double(out.n_inliers)) : 0;
}

}  // namespace

RigidIcp rigid_icp(const Eigen::Ref<const RowMatrixXd>& source, const Eigen::Ref<const RowMatrixXd>& target,
                   const Eigen::Ref<const RowMatrixXd>& target_normals,
                   const Eigen::Ref<const RowMatrixXd>& source_normals, const Similarity& initial,
                   const RigidIcpOptions& o) {
  check_points(source, "the source points");
  check_points(target, "the target points");
  check_target_normals(target, target_normals);
  check_source_normals_and_start(source, source_normals, initial, o);
  const CorrespondenceRules rules = rules_of(o);
  check_rules(rules, "rigid_icp");

  const int unknowns = o.with_scale ? 7 : 6;
  const NearestNeighbours tree = build_nearest_neighbours(target);
  const Eigen::RowVector3d centroid = source.colwise().mean();  // evaluated once, not per row
  const double radius = std::sqrt((source.rowwise() - centroid).rowwise().squaredNorm().mean());
  if (!(radius > 0)) throw InputError("rigid_icp: the source points all coincide");

  RigidIcp out;
  Similarity T = initial;
  PairScratch pair;
  std::vector<bool> keep;
  for (int it = 0; it < o.max_iterations; ++it) {
    const RowMatrixXd P = apply(T, source);
    const Neighbours nn = nearest_neighbours(tree, P, 1, o.reject_distance, o.threads);
    const Eigen::Index count = select_pairs(nn, target_normals, source_normals, T, rules, pair, keep);
    if (count < unknowns)
      throw InputError("rigid_icp: only " + std::to_string(count) + " pairs survive the rejection at iteration " +
                       std::to_string(it) + " (need at least " + std::to_string(unknowns) +
                       "); is the initial transform close enough, or the rejection distance too small?");
    Eigen::Vector3d c;
    Eigen::Matrix<double, 7, 7> AtA;
    Eigen::Matrix<double, 7, 1> Atb;
    const double sum = point_to_plane_system(P, nn, target, target_normals, keep, count, c, AtA, Atb);
    out.rms.push_back(std::sqrt(sum / double(count)));
    const Similarity next = step_pose(AtA, Atb, unknowns, c, T, o.with_scale, count, it);
    const RowMatrixXd Pn = apply(next, source);
    const double change = std::sqrt((Pn - P).rowwise().squaredNorm().mean()) / (radius * T.s);
    T = next;
    out.iterations = it + 1;
    if (change < o.tolerance) {
      out.converged = true;
      break;
    }
  }
  evaluate_final(tree, source, target, target_normals, source_normals, T, rules, o.threads, pair, out);
  return out;
}

}  // namespace facetensor
