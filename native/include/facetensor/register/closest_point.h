#pragma once
// Closest points on a triangle mesh: for each query, the nearest point of the
// surface (not just the nearest vertex), with its triangle and barycentric
// coordinates.
//
// The search looks at the triangles around the k nearest vertices of a kd-tree
// built once over the mesh's vertices. For meshes without long slivers the
// closest point lies on a triangle of the nearest vertex; k > 1 guards the rest.
#include <cstdint>
#include <limits>
#include <vector>

#include "facetensor/core/correspondence_rules.h"
#include "facetensor/core/triangle_mesh.h"
#include "facetensor/core/types.h"
#include "facetensor/register/nearest_neighbours.h"

namespace facetensor {

// A triangle mesh prepared for closest-point queries: the kd-tree over its vertices, each vertex's
// triangles (compressed rows), its boundary vertices and area-weighted vertex normals.
struct SurfaceIndex {
  RowMatrixXd vertices;
  TriangleIndices triangles;
  NearestNeighbours tree;
  std::vector<int32_t> vertex_triangle_offsets;  // n + 1
  std::vector<int32_t> vertex_triangles;         // the triangles of vertex v: [offsets[v], offsets[v + 1])
  std::vector<bool> boundary;                    // n: on an edge used by one triangle
  RowMatrixXd normals;                           // n x 3 (zero on unreferenced vertices)
};

// vertices n x 3 finite, triangles m x 3 with indices in [0, n), m >= 1; throws InputError otherwise.
SurfaceIndex build_surface_index(const Eigen::Ref<const RowMatrixXd>& vertices,
                                 const Eigen::Ref<const TriangleIndices>& triangles);

struct ClosestPoints {
  RowMatrixXd points;                 // q x 3, on the surface
  Eigen::VectorXd distances;          // q
  std::vector<int32_t> triangle;      // q, the triangle the point lies on
  RowMatrixXd barycentric;            // q x 3, points = sum_k b_k V[T[triangle, k]]
  std::vector<int32_t> nearest_vertex;  // q, the nearest mesh vertex

  void resize(Eigen::Index q) {
    points.resize(q, 3);
    distances.resize(q);
    triangle.assign(size_t(q), -1);
    barycentric.resize(q, 3);
    nearest_vertex.resize(size_t(q));
  }
};

// queries: q x 3, finite. k >= 1 nearest vertices searched (3 is plenty for scans).
ClosestPoints closest_points(const SurfaceIndex& surface, const Eigen::Ref<const RowMatrixXd>& queries, int k = 3,
                             int threads = 0);

// Landmark pairs of a registration: L template vertex indices in [0, n) and L x 3 finite points on
// the scan (L may be 0). Throws InputError naming where and the first bad landmark.
void check_landmarks(const std::vector<int64_t>& vertices, const Eigen::Ref<const RowMatrixXd>& points,
                     Eigen::Index n, const char* where);

// The closest scan points to the rows of points (with their unit normals, n x 3) into cp, and which
// pairs the rules keep (select_inliers, against the nearest scan vertex's normal and boundary flag);
// returns the kept count. scratch: reusable memory.
Eigen::Index find_correspondences(const SurfaceIndex& scan, const Eigen::Ref<const RowMatrixXd>& points,
                                  const Eigen::Ref<const RowMatrixXd>& normals, const CorrespondenceRules& rules,
                                  ClosestPoints& cp, std::vector<bool>& keep, std::vector<double>& scratch);

// find_correspondences' rules on closest points found otherwise (cp: one row per point, with its nearest
// scan vertex, e.g. a search with colour).
Eigen::Index select_correspondences(const SurfaceIndex& scan, const Eigen::Ref<const RowMatrixXd>& normals,
                                    const CorrespondenceRules& rules, const ClosestPoints& cp,
                                    std::vector<bool>& keep, std::vector<double>& scratch);

// The closest point of triangle (a, b, c) to p, as barycentric coordinates (Ericson 2005, 5.1.5).
Eigen::Vector3d closest_point_barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c);

// The same in any dimension (only dot products are used), e.g. position and colour together.
template <class Vector>
Eigen::Vector3d closest_point_barycentric_any(const Vector& p, const Vector& a, const Vector& b, const Vector& c) {
  // Voronoi regions of the vertices, then of the edges, else the face (Ericson, Real-Time Collision Detection).
  // #lizard forgives: CCN 17 from the regions' && tests; one formula, and the innermost loop of every
  // closest-point search (make lint's C++ limit is 15 otherwise).
  const Vector ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Vector bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Vector cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = va + vb + vc;
  if (!(denom > 0)) return {1, 0, 0};  // a degenerate triangle: its first vertex
  const double v = vb / denom, w = vc / denom;
  return {1 - v - w, v, w};
}

// Row r of out: the closest point of the surface's triangles around the query's k nearest vertices
// (row r of nn, its first column the nearest; -1 ends a row) to q, measured in a space where
// lift(vertex index) places each surface vertex (the identity on positions, or position and colour
// together): the point minimising |sum_k b_k lift(T[f, k]) - q|^2, or the nearest vertex itself when
// no triangle does better. out gets the surface point (those b_k on the vertices' positions), its
// triangle, b and the nearest vertex; out.distances is the caller's. Returns the minimised squared
// distance in the lifted space.
template <class Vector, class Lift>
double closest_on_nearby_triangles(const SurfaceIndex& s, const Neighbours& nn, Eigen::Index r, int k,
                                   const Vector& q, const Lift& lift, ClosestPoints& out) {
  const int64_t first = nn.indices(r, 0);
  out.nearest_vertex[size_t(r)] = int32_t(first);
  double best = nn.squared_distances(r, 0);  // the nearest vertex itself, in case it is on no triangle
  Eigen::RowVector3d best_point = s.vertices.row(first);
  Eigen::Vector3d best_bary(1, 0, 0);
  int32_t best_triangle = -1;
  for (int j = 0; j < k; ++j) {
    const int64_t v = nn.indices(r, j);
    if (v < 0) break;
    for (int32_t t = s.vertex_triangle_offsets[size_t(v)]; t < s.vertex_triangle_offsets[size_t(v) + 1]; ++t) {
      const int32_t f = s.vertex_triangles[size_t(t)];
      const int a = s.triangles(f, 0), b = s.triangles(f, 1), c = s.triangles(f, 2);
      const Vector A = lift(a), B = lift(b), C = lift(c);
      const Eigen::Vector3d bary = closest_point_barycentric_any(q, A, B, C);
      const Vector x = bary(0) * A + bary(1) * B + bary(2) * C;
      const double d2 = (x - q).squaredNorm();
      if (d2 < best || (best_triangle < 0 && d2 <= best)) {
        best = d2;
        best_point = bary(0) * s.vertices.row(a) + bary(1) * s.vertices.row(b) + bary(2) * s.vertices.row(c);
        best_bary = bary;
        best_triangle = f;
      }
    }
  }
  out.points.row(r) = best_point;
  out.triangle[size_t(r)] = best_triangle;
  out.barycentric.row(r) = best_bary.transpose();
  return best;
}

}  // namespace facetensor
