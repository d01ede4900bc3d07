#include "facetensor/reconstruct/fit_face.h"
#include "facetensor/reconstruct/fit_face_steps.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "facetensor/core/checks.h"

namespace facetensor {

LandmarkContour landmark_contour(const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const TriangleIndices>& triangles,
                                 const std::vector<int64_t>& landmark_vertices, const std::vector<bool>& sliding,
                                 const ContourOptions& options) {
  const Eigen::Index L = Eigen::Index(landmark_vertices.size());
  if (sliding.size() != landmark_vertices.size())
    throw InputError("landmark_contour: one sliding flag per landmark vertex");
  if (mean.cols() != 3) throw InputError("landmark_contour: the mean must be n x 3");
  for (int64_t v : landmark_vertices)
    if (v < 0 || v >= mean.rows()) throw InputError("landmark_contour: landmark vertex " + std::to_string(v) + " is not a vertex of the mean");
  const RowMatrixXd normals = vertex_normals(mean, triangles);
  const Eigen::Index n = std::min<Eigen::Index>(mean.rows(), std::max<int64_t>(options.max_vertex, 0));
  LandmarkContour out;
  out.candidates.resize(size_t(L));
  out.normals.resize(size_t(L), RowMatrixXd(0, 3));
  out.outward = RowMatrixXd::Zero(L, 3);
  out.grazing_cosine = options.grazing_cosine;
  for (Eigen::Index l = 0; l < L; ++l) {
    if (!sliding[size_t(l)]) continue;
    const int64_t v = landmark_vertices[size_t(l)];
    const Eigen::Vector3d p = mean.row(v).transpose();
    Eigen::Vector3d o(normals(v, 0), normals(v, 1), 0);
    if (o.norm() < 1e-6) continue;  // faces the viewer: no outline here, keep it fixed
    o.normalize();
    const Eigen::Vector3d plane_normal = o.cross(Eigen::Vector3d::UnitZ());
    auto& row = out.candidates[size_t(l)];
    for (Eigen::Index j = 0; j < n; ++j) {
      const Eigen::Vector3d d = mean.row(j).transpose() - p;
      if (std::abs(plane_normal.dot(d)) <= options.half_width && d.norm() <= options.radius && o.dot(d) >= -options.inward)
        row.push_back(j);
    }
    if (std::find(row.begin(), row.end(), v) == row.end()) row.push_back(v);
    out.normals[size_t(l)].resize(Eigen::Index(row.size()), 3);
    for (size_t j = 0; j < row.size(); ++j) out.normals[size_t(l)].row(Eigen::Index(j)) = normals.row(row[j]);
    out.outward.row(l) = o.transpose();
  }
  return out;
}

RowMatrixXd compose_face(const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const RowMatrixXf>& identity,
                         const Eigen::Ref<const RowMatrixXf>& expression, const Eigen::Ref<const Eigen::VectorXd>& c,
                         const Eigen::Ref<const Eigen::VectorXd>& e) {
  const Eigen::Index n3 = mean.size();
  if (identity.cols() != n3 || expression.cols() != n3 || c.size() > identity.rows() || e.size() != expression.rows())
    throw InputError("compose_face: the bases must be k x 3n and m x 3n, with k >= len(c) and m = len(e)");
  Eigen::VectorXf sum = Eigen::VectorXf::Zero(n3);
  if (c.size()) sum.noalias() += identity.topRows(c.size()).transpose() * c.cast<float>();
  if (e.size()) sum.noalias() += expression.transpose() * e.cast<float>();
  RowMatrixXd out = mean;
  Eigen::Map<Eigen::VectorXd>(out.data(), n3) += sum.cast<double>();
  return out;
}

namespace {

void check_box_problem(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                       const Eigen::VectorXd& upper, const Eigen::VectorXd& x) {
  const Eigen::Index K = g.size();
  if (H.rows() != K || H.cols() != K || lower.size() != K || upper.size() != K || x.size() != K)
    throw InputError("box_quadratic: H must be K x K and g, lower, upper, x of length K");
}

// Per variable: -1 at its lower bound, +1 at its upper, 0 free.
std::vector<int> bounds_met(const Eigen::VectorXd& x, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  std::vector<int> fixed(size_t(x.size()), 0);
  for (Eigen::Index j = 0; j < x.size(); ++j) fixed[size_t(j)] = x(j) <= lower(j) ? -1 : (x(j) >= upper(j) ? 1 : 0);
  return fixed;
}

// x with its free variables moved to the optimum over them, the fixed ones held.
Eigen::VectorXd free_optimum(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::VectorXd& x,
                             const std::vector<int>& fixed, const std::vector<Eigen::Index>& free) {
  const Eigen::Index F = Eigen::Index(free.size()), K = g.size();
  Eigen::VectorXd target = x;
  if (!F) return target;
  Eigen::MatrixXd HF(F, F);
  Eigen::VectorXd rhs(F);
  for (Eigen::Index a = 0; a < F; ++a) {
    rhs(a) = g(free[a]);
    for (Eigen::Index b = 0; b < K; ++b)
      if (fixed[size_t(b)]) rhs(a) -= H(free[a], b) * x(b);
    for (Eigen::Index b = 0; b < F; ++b) HF(a, b) = H(free[a], free[b]);
  }
  const Eigen::VectorXd xF = HF.llt().solve(rhs);
  for (Eigen::Index a = 0; a < F; ++a) target(free[a]) = xF(a);
  return target;
}

// The share (<= 1) of the way from x to target that stays in the box, and the variable whose bound
// stops it (-1: none).
double step_in_box(const Eigen::VectorXd& x, const Eigen::VectorXd& target, const Eigen::VectorXd& lower,
                   const Eigen::VectorXd& upper, const std::vector<Eigen::Index>& free, Eigen::Index& blocking) {
  double step = 1;
  blocking = -1;
  for (Eigen::Index j : free) {
    const double d = target(j) - x(j);
    const bool below = d < 0 && target(j) < lower(j), above = !below && d > 0 && target(j) > upper(j);
    if (!below && !above) continue;
    const double a = ((below ? lower(j) : upper(j)) - x(j)) / d;
    if (a < step) step = a, blocking = j;
  }
  return step;
}

// At the free optimum: the bound variable whose gradient pulls it into the box most (beyond
// round-off, so that a variable is not released and blocked again for ever), or -1.
Eigen::Index to_release(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::VectorXd& x,
                        const std::vector<int>& fixed) {
  const Eigen::VectorXd gradient = H * x - g;
  Eigen::Index release = -1;
  double worst = 1e-10 * (1 + g.cwiseAbs().maxCoeff() + H.diagonal().cwiseAbs().maxCoeff());
  for (Eigen::Index j = 0; j < x.size(); ++j) {
    const double pull = fixed[size_t(j)] == -1 ? -gradient(j) : (fixed[size_t(j)] == 1 ? gradient(j) : 0);
    if (pull > worst) worst = pull, release = j;
  }
  return release;
}

}  // namespace

Eigen::VectorXd box_quadratic(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                              const Eigen::VectorXd& upper, Eigen::VectorXd x, int* iterations) {
  const Eigen::Index K = g.size();
  check_box_problem(H, g, lower, upper, x);
  x = x.cwiseMax(lower).cwiseMin(upper);
  std::vector<int> fixed = bounds_met(x, lower, upper);
  Eigen::Index released = -1;
  int it = 0;
  for (; it < 4 * K + 20; ++it) {
    std::vector<Eigen::Index> free;
    for (Eigen::Index j = 0; j < K; ++j)
      if (!fixed[size_t(j)]) free.push_back(j);
    const Eigen::VectorXd target = free_optimum(H, g, x, fixed, free);
    // Walk towards the free optimum as far as the box allows; a bound met joins the fixed set.
    Eigen::Index blocking = -1;
    const double step = step_in_box(x, target, lower, upper, free, blocking);
    x += step * (target - x);
    if (blocking >= 0 && blocking == released && step <= 1e-12) break;  // round-off: the KKT point
    released = -1;
    if (blocking >= 0) {
      const bool at_lower = target(blocking) < lower(blocking);
      x(blocking) = at_lower ? lower(blocking) : upper(blocking);
      fixed[size_t(blocking)] = at_lower ? -1 : 1;
      continue;
    }
    const Eigen::Index release = to_release(H, g, x, fixed);
    if (release < 0) break;
    fixed[size_t(release)] = 0;
    released = release;
  }
  if (iterations) *iterations = it;
  return x;
}

namespace fit_face_steps {

namespace {

void check_shapes(const Eigen::Ref<const RowMatrixXd>& points, const std::vector<int64_t>& landmark_vertices,
                  const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const RowMatrixXf>& identity,
                  const Eigen::Ref<const RowMatrixXf>& expression) {
  const Eigen::Index L = points.rows();
  if (points.cols() != 2) throw InputError("fit_face: the landmark points must be L x 2 pixels");
  if (Eigen::Index(landmark_vertices.size()) != L)
    throw InputError("fit_face: " + std::to_string(landmark_vertices.size()) + " landmark vertices for " +
                     std::to_string(L) + " points");
  if (L < 6) throw InputError("fit_face: needs at least 6 landmarks, got " + std::to_string(L));
  require_finite(points, "the landmark points");
  if (mean.cols() != 3) throw InputError("fit_face: the mean must be n x 3");
  const Eigen::Index n3 = mean.size();
  if (identity.cols() != n3 || expression.cols() != n3)
    throw InputError("fit_face: the identity and expression bases must be k x 3n and m x 3n, n = the mean's vertices");
}

}  // namespace

void check_inputs(const Eigen::Ref<const RowMatrixXd>& points, const std::vector<int64_t>& landmark_vertices,
                  const LandmarkContour& contour, const Eigen::Ref<const RowMatrixXd>& mean,
                  const Eigen::Ref<const RowMatrixXf>& identity, const Eigen::Ref<const RowMatrixXf>& expression,
                  const FaceFitOptions& options) {
  check_shapes(points, landmark_vertices, mean, identity, expression);
  const Eigen::Index L = points.rows();
  if (!contour.candidates.empty() && (Eigen::Index(contour.candidates.size()) != L || contour.outward.rows() != L ||
                                      contour.normals.size() != contour.candidates.size()))
    throw InputError("fit_face: the contour must have a row per landmark");
  if (options.perspective && !(options.focal > 0 && std::isfinite(options.focal)))
    throw InputError("fit_face: a perspective fit needs a focal length > 0 (pixels)");
  if (!(options.identity_regularisation > 0) || !(options.expression_regularisation >= 0))
    throw InputError("fit_face: the identity regularisation must be > 0 and the expression one >= 0");
}

std::vector<int64_t> used_vertices(const std::vector<int64_t>& landmark_vertices, const LandmarkContour& contour,
                                   Eigen::Index n_vertices) {
  std::vector<int64_t> used(landmark_vertices);
  for (const auto& row : contour.candidates) used.insert(used.end(), row.begin(), row.end());
  for (int64_t v : used)
    if (v < 0 || v >= n_vertices) throw InputError("fit_face: vertex " + std::to_string(v) + " is not a vertex of the model");
  return used;
}

LocalModel gather(const std::vector<int64_t>& vertices, const Eigen::Ref<const RowMatrixXd>& mean,
                  const Eigen::Ref<const RowMatrixXf>& identity, Eigen::Index k,
                  const Eigen::Ref<const RowMatrixXf>& expression) {
  LocalModel m;
  std::vector<int64_t> sorted(vertices);
  std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  for (int64_t v : sorted) m.slot.emplace(v, Eigen::Index(m.slot.size()));
  const Eigen::Index V = Eigen::Index(sorted.size()), K = k + expression.rows();
  m.mean.resize(3 * V);
  m.basis.resize(3 * V, K);
  for (Eigen::Index s = 0; s < V; ++s) m.mean.segment<3>(3 * s) = mean.row(sorted[size_t(s)]).transpose();
  // Basis row by basis row, vertices in increasing order: the reads walk each row forwards.
  for (Eigen::Index j = 0; j < K; ++j) {
    const float* row = j < k ? identity.row(j).data() : expression.row(j - k).data();
    for (Eigen::Index s = 0; s < V; ++s)
      for (int d = 0; d < 3; ++d) m.basis(3 * s + d, j) = row[3 * sorted[size_t(s)] + d];
  }
  return m;
}

RowMatrixXd landmark_points(const LocalModel& local, const std::vector<int64_t>& landmark_vertices,
                            const Eigen::VectorXd& x) {
  RowMatrixXd out(Eigen::Index(landmark_vertices.size()), 3);
  for (Eigen::Index l = 0; l < out.rows(); ++l) out.row(l) = local.point(landmark_vertices[size_t(l)], x).transpose();
  return out;
}

int64_t outline_vertex(const LandmarkContour& contour, Eigen::Index l, const LocalModel& local,
                       const Eigen::VectorXd& x, const Eigen::Matrix3d& R) {
  const auto& row = contour.candidates[size_t(l)];
  if (row.empty()) return -1;
  Eigen::Vector2d d = (R * contour.outward.row(l).transpose()).head<2>();
  if (d.norm() < 1e-9) return -1;
  d.normalize();
  double best_grazing = -std::numeric_limits<double>::infinity(), best_facing = best_grazing;
  int64_t grazing = -1, facing = -1;
  for (size_t j = 0; j < row.size(); ++j) {
    const double view = R.row(2).dot(contour.normals[size_t(l)].row(Eigen::Index(j)));  // < 0: faces the camera
    const double reach = d.dot((R * local.point(row[j], x)).head<2>());
    if (std::abs(view) <= contour.grazing_cosine) {
      if (reach > best_grazing) best_grazing = reach, grazing = row[j];
    } else if (view < 0 && reach > best_facing) {
      best_facing = reach, facing = row[j];
    }
  }
  return grazing >= 0 ? grazing : facing;
}

void slide(const LandmarkContour& contour, const LocalModel& local, const Eigen::VectorXd& x, const Eigen::Matrix3d& R,
           std::vector<int64_t>& landmark_vertices) {
  for (Eigen::Index l = 0; l < Eigen::Index(contour.candidates.size()); ++l) {
    const int64_t v = outline_vertex(contour, l, local, x, R);
    if (v >= 0) landmark_vertices[size_t(l)] = v;
  }
}

void fit_camera(const Eigen::Ref<const RowMatrixXd>& points, const RowMatrixXd& model_points,
                const FaceFitOptions& options, FaceFit& fit) {
  fit.orthographic = fit_scaled_orthographic(points, model_points);
  fit.camera = options.perspective
                   ? refine_perspective(points, model_points, fit.orthographic, options.focal, options.principal_point)
                   : fit.orthographic;
}

const Eigen::Matrix3d& camera_rotation(const FaceFit& fit) {
  return fit.camera.R;
}

RowMatrixXd project_landmarks(const FaceFit& fit, const RowMatrixXd& model_points) {
  return project(fit.camera, model_points);
}

void coefficient_system(const Eigen::Ref<const RowMatrixXd>& points, const RowMatrixXd& model_points,
                        const LocalModel& local, const FaceFit& fit, const Eigen::VectorXd& weight,
                        const Eigen::VectorXd& ridge, double focal, Eigen::MatrixXd& H, Eigen::VectorXd& g) {
  const Eigen::Index L = points.rows(), K = ridge.size();
  const Eigen::Matrix3d& R = camera_rotation(fit);
  Eigen::MatrixXd J(2 * L, K);
  Eigen::VectorXd b(2 * L), w(2 * L);
  for (Eigen::Index l = 0; l < L; ++l) {
    const Eigen::Index s = local.slot.at(fit.landmark_vertices[size_t(l)]);
    const Eigen::Matrix<double, 2, 3> PR = R.topRows<2>();
    J.middleRows<2>(2 * l).noalias() = PR.lazyProduct(local.basis.middleRows<3>(3 * s));  // lazy: no BLAS call per landmark
    Eigen::Vector2d bl;
    const Camera& cam = fit.camera;
    if (cam.perspective) {
      const Eigen::Vector3d c = cam.R * model_points.row(l).transpose() + cam.t;
      const double scale = focal / c.z();
      bl = (points.row(l).transpose() - cam.principal_point) / scale - cam.t.head<2>();
    } else {
      bl = (points.row(l).transpose() - cam.t.head<2>()) / cam.s;
    }
    b.segment<2>(2 * l) = bl - PR * local.mean.segment<3>(3 * s);
    w.segment<2>(2 * l).setConstant(weight(l));
  }
  // The normal equations by Eigen's own kernels: these products are small, and a (threaded)
  // BLAS call for each costs more than it does, the more so on a busy machine.
  const Eigen::MatrixXd WJ = w.asDiagonal() * J;
  H = J.transpose().lazyProduct(WJ);
  H.diagonal() += ridge;
  g = WJ.transpose().lazyProduct(b);
}

Eigen::VectorXd solve_coefficients(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, Eigen::Index k,
                                   const Eigen::VectorXd& start) {
  const Eigen::Index K = g.size(), m = K - k;
  Eigen::VectorXd x(K);
  if (m == 0) return H.llt().solve(g);
  Eigen::MatrixXd S = H.bottomRightCorner(m, m);
  Eigen::VectorXd r = g.tail(m);
  Eigen::LLT<Eigen::MatrixXd> Hcc;
  Eigen::MatrixXd HccInvHce;
  Eigen::VectorXd HccInvGc;
  if (k) {
    Hcc.compute(H.topLeftCorner(k, k));
    HccInvHce = Hcc.solve(H.topRightCorner(k, m));
    HccInvGc = Hcc.solve(g.head(k));
    S.noalias() -= H.bottomLeftCorner(m, k).lazyProduct(HccInvHce);
    r.noalias() -= H.bottomLeftCorner(m, k).lazyProduct(HccInvGc);
  }
  const Eigen::VectorXd e = box_quadratic(S, r, Eigen::VectorXd::Zero(m), Eigen::VectorXd::Ones(m), start.tail(m));
  x.tail(m) = e;
  if (k) x.head(k) = HccInvGc - HccInvHce * e;
  return x;
}

double reprojection_rms(const Eigen::Ref<const RowMatrixXd>& points, const RowMatrixXd& projected) {
  return std::sqrt((projected - points).rowwise().squaredNorm().mean());
}

}  // namespace fit_face_steps

namespace {

// Per landmark: the contour weight where it slides, 1 where fixed.
Eigen::VectorXd landmark_weights(const LandmarkContour& contour, Eigen::Index L, double contour_weight) {
  Eigen::VectorXd weight = Eigen::VectorXd::Ones(L);
  for (Eigen::Index l = 0; l < L && !contour.candidates.empty(); ++l)
    if (!contour.candidates[size_t(l)].empty()) weight(l) = contour_weight;
  return weight;
}

// The fit's result fields from the coefficients x (k identity, m expression weights).
void finish(const Eigen::Ref<const RowMatrixXd>& points, const fit_face_steps::LocalModel& local,
            const Eigen::Ref<const RowMatrixXd>& mean, const Eigen::Ref<const RowMatrixXf>& identity,
            const Eigen::Ref<const RowMatrixXf>& expression, const Eigen::VectorXd& x, Eigen::Index k, Eigen::Index m,
            bool compose, FaceFit& fit) {
  fit.identity = Eigen::VectorXd::Zero(identity.rows());
  fit.identity.head(k) = x.head(k);
  fit.expression = Eigen::VectorXd::Zero(expression.rows());
  fit.expression.head(m) = x.tail(m);
  fit.landmark_model_points = fit_face_steps::landmark_points(local, fit.landmark_vertices, x);
  fit.projected = fit_face_steps::project_landmarks(fit, fit.landmark_model_points);
  fit.residuals = (fit.projected - points).rowwise().norm();
  if (compose) fit.vertices = compose_face(mean, identity, expression, fit.identity, fit.expression);
}

}  // namespace

FaceFit fit_face(const Eigen::Ref<const RowMatrixXd>& points, const std::vector<int64_t>& landmark_vertices,
                 const LandmarkContour& contour, const Eigen::Ref<const RowMatrixXd>& mean,
                 const Eigen::Ref<const RowMatrixXf>& identity, const Eigen::Ref<const RowMatrixXf>& expression,
                 const FaceFitOptions& options) {
  using namespace fit_face_steps;
  check_inputs(points, landmark_vertices, contour, mean, identity, expression, options);
  const Eigen::Index L = points.rows();
  const bool sliding_any = !contour.candidates.empty();
  const Eigen::Index k = options.fit_identity
                             ? (options.n_identity < 0 ? identity.rows() : std::min<Eigen::Index>(options.n_identity, identity.rows()))
                             : 0;
  const Eigen::Index m = options.fit_expression ? expression.rows() : 0;
  const LocalModel local = gather(used_vertices(landmark_vertices, contour, mean.rows()), mean, identity, k,
                                  expression.topRows(m));
  const Eigen::Index K = k + m;

  Eigen::VectorXd x = Eigen::VectorXd::Zero(K);
  Eigen::VectorXd ridge(K);
  ridge.head(k).setConstant(options.identity_regularisation);
  ridge.tail(m).setConstant(options.expression_regularisation);
  const Eigen::VectorXd weight = landmark_weights(contour, L, options.contour_weight);

  FaceFit fit;
  fit.landmark_vertices = landmark_vertices;
  RowMatrixXd model_points = landmark_points(local, fit.landmark_vertices, x);
  fit_camera(points, model_points, options, fit);
  for (int it = 0; it < options.iterations; ++it) {
    if (sliding_any) {  // (1) the outline, then (2) the camera for it
      slide(contour, local, x, camera_rotation(fit), fit.landmark_vertices);
      model_points = landmark_points(local, fit.landmark_vertices, x);
      fit_camera(points, model_points, options, fit);
    }
    if (K) {  // (3) the coefficients, then the camera for the new shape
      Eigen::MatrixXd H;
      Eigen::VectorXd g;
      coefficient_system(points, model_points, local, fit, weight, ridge, options.focal, H, g);
      x = solve_coefficients(H, g, k, x);
      model_points = landmark_points(local, fit.landmark_vertices, x);
      fit_camera(points, model_points, options, fit);
    }
    model_points = landmark_points(local, fit.landmark_vertices, x);
    fit.rms.push_back(reprojection_rms(points, project_landmarks(fit, model_points)));
    fit.iterations = it + 1;
    if (it > 0 && !sliding_any && std::abs(fit.rms[size_t(it) - 1] - fit.rms.back()) <= 1e-6 * (1 + fit.rms.back())) break;
  }
  finish(points, local, mean, identity, expression, x, k, m, options.compose, fit);
  return fit;
}

}  // namespace facetensor
