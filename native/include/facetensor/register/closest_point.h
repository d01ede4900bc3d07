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
};

// queries: q x 3, finite. k >= 1 nearest vertices searched (3 is plenty for scans).
ClosestPoints closest_points(const SurfaceIndex& surface, const Eigen::Ref<const RowMatrixXd>& queries, int k = 3,
                             int threads = 0);

// The same on the triangles of given nearest vertices (nearest: q rows, nearest first, e.g. a search
// with colour; squared_distances(r, 0) must be the spatial one of indices(r, 0), which must be >= 0).
ClosestPoints closest_points(const SurfaceIndex& surface, const Eigen::Ref<const RowMatrixXd>& queries,
                             const Neighbours& nearest);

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

// The same on the triangles of given nearest scan vertices (as closest_points with nearest).
Eigen::Index find_correspondences(const SurfaceIndex& scan, const Eigen::Ref<const RowMatrixXd>& points,
                                  const Neighbours& nearest, const Eigen::Ref<const RowMatrixXd>& normals,
                                  const CorrespondenceRules& rules, ClosestPoints& cp, std::vector<bool>& keep,
                                  std::vector<double>& scratch);

// The closest point of triangle (a, b, c) to p, as barycentric coordinates (Ericson 2005, 5.1.5).
Eigen::Vector3d closest_point_barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace facetensor
