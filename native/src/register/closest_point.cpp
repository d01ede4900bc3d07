#include "facetensor/register/closest_point.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "facetensor/core/checks.h"
#include "facetensor/core/triangle_mesh.h"

namespace facetensor {

Eigen::Vector3d closest_point_barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return closest_point_barycentric_any(p, a, b, c);
}

SurfaceIndex build_surface_index(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T) {
  validate_triangle_mesh(V, T, "the surface");
  SurfaceIndex s;
  s.vertices = V;
  s.triangles = T;
  const Eigen::Index n = V.rows(), m = T.rows();
  s.tree = build_nearest_neighbours(V);
  s.vertex_triangle_offsets.assign(size_t(n) + 1, 0);
  for (Eigen::Index f = 0; f < m; ++f)
    for (int c = 0; c < 3; ++c) ++s.vertex_triangle_offsets[size_t(T(f, c)) + 1];
  for (Eigen::Index v = 0; v < n; ++v) s.vertex_triangle_offsets[size_t(v) + 1] += s.vertex_triangle_offsets[size_t(v)];
  s.vertex_triangles.resize(size_t(s.vertex_triangle_offsets.back()));
  std::vector<int32_t> fill(s.vertex_triangle_offsets.begin(), s.vertex_triangle_offsets.end() - 1);
  for (Eigen::Index f = 0; f < m; ++f)
    for (int c = 0; c < 3; ++c) s.vertex_triangles[size_t(fill[size_t(T(f, c))]++)] = int32_t(f);
  s.boundary.assign(size_t(n), false);
  // Edges used by exactly one triangle, whatever the orientation of their neighbours.
  std::vector<std::pair<int64_t, int64_t>> edges;
  edges.reserve(size_t(3 * m));
  for (Eigen::Index f = 0; f < m; ++f)
    for (int c = 0; c < 3; ++c) {
      const int64_t a = T(f, c), b = T(f, (c + 1) % 3);
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  std::sort(edges.begin(), edges.end());
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j - i == 1) s.boundary[size_t(edges[i].first)] = s.boundary[size_t(edges[i].second)] = true;
    i = j;
  }
  s.normals = vertex_normals(V, T);
  return s;
}

ClosestPoints closest_points(const SurfaceIndex& s, const Eigen::Ref<const RowMatrixXd>& Q, int k, int threads) {
  if (k < 1) throw InputError("closest_points: k must be at least 1");
  const Eigen::Index q = Q.rows();
  const int kk = int(std::min<Eigen::Index>(k, s.tree.size()));
  const Neighbours nn = nearest_neighbours(s.tree, Q, kk, std::numeric_limits<double>::infinity(), threads);
  ClosestPoints out;
  out.resize(q);
  const auto position = [&](int v) -> Eigen::Vector3d { return s.vertices.row(v).transpose(); };
  for (Eigen::Index r = 0; r < q; ++r)
    out.distances(r) = std::sqrt(closest_on_nearby_triangles(s, nn, r, kk, Eigen::Vector3d(Q.row(r).transpose()),
                                                             position, out));
  return out;
}

void check_landmarks(const std::vector<int64_t>& vertices, const Eigen::Ref<const RowMatrixXd>& points,
                     Eigen::Index n, const char* where) {
  const std::string w(where);
  const size_t L = vertices.size();
  if (points.rows() != Eigen::Index(L) || (L > 0 && points.cols() != 3))
    throw InputError(w + ": " + std::to_string(L) + " landmark vertices but " + std::to_string(points.rows()) + " x " +
                     std::to_string(points.cols()) + " landmark points (need L x 3)");
  for (size_t l = 0; l < L; ++l)
    if (vertices[l] < 0 || vertices[l] >= n)
      throw InputError(w + ": landmark " + std::to_string(l) + " is template vertex " + std::to_string(vertices[l]) +
                       ", outside [0, " + std::to_string(n) + ")");
  if (L > 0) require_finite(points, w + ": the landmark points");
}

Eigen::Index find_correspondences(const SurfaceIndex& scan, const Eigen::Ref<const RowMatrixXd>& V,
                                  const Eigen::Ref<const RowMatrixXd>& normals, const CorrespondenceRules& o,
                                  ClosestPoints& cp, std::vector<bool>& keep, std::vector<double>& scratch) {
  cp = closest_points(scan, V, o.neighbours, o.threads);
  return select_correspondences(scan, normals, o, cp, keep, scratch);
}

Eigen::Index select_correspondences(const SurfaceIndex& scan, const Eigen::Ref<const RowMatrixXd>& normals,
                                    const CorrespondenceRules& o, const ClosestPoints& cp, std::vector<bool>& keep,
                                    std::vector<double>& scratch) {
  const Eigen::Index n = cp.points.rows();
  RowMatrixXd scan_normals(n, 3);
  std::vector<bool> on_boundary(size_t(n), false);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int32_t q = cp.nearest_vertex[size_t(i)];
    scan_normals.row(i) = scan.normals.row(q);
    on_boundary[size_t(i)] = scan.boundary[size_t(q)];
  }
  return select_inliers(o, cp.distances, normals, scan_normals, on_boundary, keep, scratch);
}

}  // namespace facetensor
