#include "facetensor/reconstruct/fit_face.h"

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

Eigen::VectorXd box_quadratic(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                              const Eigen::VectorXd& upper, Eigen::VectorXd x, int* iterations) {
  const Eigen::Index K = g.size();
  if (H.rows() != K || H.cols() != K || lower.size() != K || upper.size() != K || x.size() != K)
    throw InputError("box_quadratic: H must be K x K and g, lower, upper, x of length K");
  x = x.cwiseMax(lower).cwiseMin(upper);
  // fixed[j]: -1 at the lower bound, +1 at the upper, 0 free.
  std::vector<int> fixed(size_t(K), 0);
  for (Eigen::Index j = 0; j < K; ++j)
    fixed[size_t(j)] = x(j) <= lower(j) ? -1 : (x(j) >= upper(j) ? 1 : 0);
  Eigen::Index released = -1;
  int it = 0;
  for (; it < 4 * K + 20; ++it) {
    std::vector<Eigen::Index> free;
    for (Eigen::Index j = 0; j < K; ++j)
      if (!fixed[size_t(j)]) free.push_back(j);
    const Eigen::Index F = Eigen::Index(free.size());
    Eigen::VectorXd target = x;
    if (F) {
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
    }
    // Walk towards the free optimum as far as the box allows; a bound met joins the fixed set.
    double step = 1;
    Eigen::Index blocking = -1;
    for (Eigen::Index j : free) {
      const double d = target(j) - x(j);
      if (d < 0 && target(j) < lower(j)) {
        const double a = (lower(j) - x(j)) / d;
        if (a < step) step = a, blocking = j;
      } else if (d > 0 && target(j) > upper(j)) {
        const double a = (upper(j) - x(j)) / d;
        if (a < step) step = a, blocking = j;
      }
    }
    x += step * (target - x);
    if (blocking >= 0 && blocking == released && step <= 1e-12) break;  // round-off: the KKT point
    released = -1;
    if (blocking >= 0) {
      const bool at_lower = target(blocking) < lower(blocking);
      x(blocking) = at_lower ? lower(blocking) : upper(blocking);
      fixed[size_t(blocking)] = at_lower ? -1 : 1;
      continue;
    }
    // At the free optimum: release the bound variable whose gradient pulls it into the box most
    // (beyond round-off, so that a variable is not released and blocked again for ever).
    const Eigen::VectorXd gradient = H * x - g;
    Eigen::Index release = -1;
    double worst = 1e-10 * (1 + g.cwiseAbs().maxCoeff() + H.diagonal().cwiseAbs().maxCoeff());
    for (Eigen::Index j = 0; j < K; ++j) {
      const double pull = fixed[size_t(j)] == -1 ? -gradient(j) : (fixed[size_t(j)] == 1 ? gradient(j) : 0);
      if (pull > worst) worst = pull, release = j;
    }
    if (release < 0) break;
    fixed[size_t(release)] = 0;
    released = release;
  }
  if (iterations) *iterations = it;
  return x;
}

namespace {

// The model restricted to the vertices a fit uses: their mean (3 per vertex) and basis rows
// (3 per vertex x K coefficients, identity then expression), gathered once.
struct LocalModel {
  std::unordered_map<int64_t, Eigen::Index> slot;
  Eigen::VectorXd mean;
  Eigen::MatrixXd basis;
  Eigen::Vector3d point(int64_t v, const Eigen::VectorXd& x) const {
    const Eigen::Index s = slot.at(v);
    return mean.segment<3>(3 * s) + basis.middleRows<3>(3 * s).lazyProduct(x);  // lazy: no BLAS call per vertex
  }
};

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

// The coefficients' box-constrained least squares with the unbounded identity block eliminated:
// c(e) = Hcc^-1 (gc - Hce e), leaving a small QP in the bounded expression weights alone (the
// Schur complement), solved exactly by box_quadratic.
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

}  // namespace

FaceFit fit_face(const Eigen::Ref<const RowMatrixXd>& points, const std::vector<int64_t>& landmark_vertices,
                 const LandmarkContour& contour, const Eigen::Ref<const RowMatrixXd>& mean,
                 const Eigen::Ref<const RowMatrixXf>& identity, const Eigen::Ref<const RowMatrixXf>& expression,
                 const FaceFitOptions& options) {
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
  const bool sliding_any = !contour.candidates.empty();
  if (sliding_any && (Eigen::Index(contour.candidates.size()) != L || contour.outward.rows() != L ||
                      contour.normals.size() != contour.candidates.size()))
    throw InputError("fit_face: the contour must have a row per landmark");
  if (options.perspective && !(options.focal > 0 && std::isfinite(options.focal)))
    throw InputError("fit_face: a perspective fit needs a focal length > 0 (pixels)");
  if (!(options.identity_regularisation > 0) || !(options.expression_regularisation >= 0))
    throw InputError("fit_face: the identity regularisation must be > 0 and the expression one >= 0");

  std::vector<int64_t> used(landmark_vertices);
  if (sliding_any)
    for (const auto& row : contour.candidates) used.insert(used.end(), row.begin(), row.end());
  for (int64_t v : used)
    if (v < 0 || v >= mean.rows()) throw InputError("fit_face: vertex " + std::to_string(v) + " is not a vertex of the model");

  const Eigen::Index k = options.fit_identity
                             ? (options.n_identity < 0 ? identity.rows() : std::min<Eigen::Index>(options.n_identity, identity.rows()))
                             : 0;
  const Eigen::Index m = options.fit_expression ? expression.rows() : 0;
  const LocalModel local = gather(used, mean, identity, k, expression.topRows(m));
  const Eigen::Index K = k + m;

  Eigen::VectorXd x = Eigen::VectorXd::Zero(K);
  Eigen::VectorXd ridge(K);
  ridge.head(k).setConstant(options.identity_regularisation);
  ridge.tail(m).setConstant(options.expression_regularisation);
  Eigen::VectorXd weight = Eigen::VectorXd::Ones(L);
  for (Eigen::Index l = 0; l < L && sliding_any; ++l)
    if (!contour.candidates[size_t(l)].empty()) weight(l) = options.contour_weight;

  FaceFit fit;
  fit.landmark_vertices = landmark_vertices;
  RowMatrixXd model_points(L, 3);
  auto update_points = [&] {
    for (Eigen::Index l = 0; l < L; ++l) model_points.row(l) = local.point(fit.landmark_vertices[size_t(l)], x).transpose();
  };
  auto camera_rotation = [&]() -> const Eigen::Matrix3d& { return fit.is_perspective ? fit.perspective.R : fit.orthographic.R; };
  // The occluding contour along each row (LandmarkContour): the candidate farthest out among the
  // grazing ones, else among those facing the camera.
  auto slide = [&] {
    const Eigen::Matrix3d& R = camera_rotation();
    for (Eigen::Index l = 0; l < L; ++l) {
      const auto& row = contour.candidates[size_t(l)];
      if (row.empty()) continue;
      Eigen::Vector2d d = (R * contour.outward.row(l).transpose()).head<2>();
      if (d.norm() < 1e-9) continue;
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
      if (grazing >= 0 || facing >= 0) fit.landmark_vertices[size_t(l)] = grazing >= 0 ? grazing : facing;
    }
  };
  auto fit_camera = [&] {
    update_points();
    fit.orthographic = fit_scaled_orthographic(points, model_points);
    if (options.perspective) {
      fit.perspective = refine_perspective(points, model_points, fit.orthographic, options.focal, options.principal_point);
      fit.is_perspective = true;
    }
  };
  auto reprojection_rms = [&] {
    update_points();
    const RowMatrixXd p = fit.is_perspective ? project(fit.perspective, model_points) : project(fit.orthographic, model_points);
    return std::sqrt((p - points).rowwise().squaredNorm().mean());
  };

  fit_camera();
  for (int it = 0; it < options.iterations; ++it) {
    if (sliding_any) {
      slide();
      fit_camera();
    }
    if (K) {
      // A_l = P R B_l, b_l = the landmark mapped back to model units minus P R m_l.
      const Eigen::Matrix3d& R = camera_rotation();
      Eigen::MatrixXd J(2 * L, K);
      Eigen::VectorXd b(2 * L), w(2 * L);
      for (Eigen::Index l = 0; l < L; ++l) {
        const Eigen::Index s = local.slot.at(fit.landmark_vertices[size_t(l)]);
        const Eigen::Matrix<double, 2, 3> PR = R.topRows<2>();
        J.middleRows<2>(2 * l).noalias() = PR.lazyProduct(local.basis.middleRows<3>(3 * s));  // lazy: no BLAS call per landmark
        Eigen::Vector2d bl;
        if (fit.is_perspective) {
          const Eigen::Vector3d c = fit.perspective.R * model_points.row(l).transpose() + fit.perspective.t;
          const double scale = options.focal / c.z();
          bl = (points.row(l).transpose() - fit.perspective.principal_point) / scale - fit.perspective.t.head<2>();
        } else {
          bl = (points.row(l).transpose() - fit.orthographic.t) / fit.orthographic.s;
        }
        b.segment<2>(2 * l) = bl - PR * local.mean.segment<3>(3 * s);
        w.segment<2>(2 * l).setConstant(weight(l));
      }
      // The normal equations by Eigen's own kernels: these products are small, and a (threaded)
      // BLAS call for each costs more than it does, the more so on a busy machine.
      const Eigen::MatrixXd WJ = w.asDiagonal() * J;
      Eigen::MatrixXd H = J.transpose().lazyProduct(WJ);
      H.diagonal() += ridge;
      const Eigen::VectorXd g = WJ.transpose().lazyProduct(b);
      x = solve_coefficients(H, g, k, x);
      fit_camera();
    }
    fit.rms.push_back(reprojection_rms());
    fit.iterations = it + 1;
    if (it > 0 && !sliding_any && std::abs(fit.rms[size_t(it) - 1] - fit.rms.back()) <= 1e-6 * (1 + fit.rms.back())) break;
  }

  fit.identity = Eigen::VectorXd::Zero(identity.rows());
  fit.identity.head(k) = x.head(k);
  fit.expression = Eigen::VectorXd::Zero(expression.rows());
  fit.expression.head(m) = x.tail(m);
  update_points();
  fit.landmark_model_points = model_points;
  fit.projected = fit.is_perspective ? project(fit.perspective, model_points) : project(fit.orthographic, model_points);
  fit.residuals = (fit.projected - points).rowwise().norm();
  if (options.compose) fit.vertices = compose_face(mean, identity, expression, fit.identity, fit.expression);
  return fit;
}

}  // namespace facetensor
