#pragma once
// Binding the vertices of a mesh of any topology (a user's head) to a triangle surface (the
// template fitted onto it), so that a displacement of the surface's vertices carries over:
// each point follows sum_k b_k D[T[triangle, k]], times its weight.
//
// The closest surface point alone flips across narrow openings: a point on the upper lip
// whose nearest template point is on the lower lip. Two rules keep it on its own side:
// - regions: template vertices carry labels (e.g. upper lip 1, lower lip 2; seam_regions makes
//   them from the openings' rims) and each label may have an opposite (opposite[1] = 2). A point
//   takes the label of its closest triangle (Euclidean, whatever its normal: near a seam the
//   point's own normal is the least reliable thing there is), or that of a clear majority (twice
//   its own) of its mesh neighbourhood (rings of its own mesh) when it is not on the surface
//   itself (farther than trust_distance), and is never bound to a triangle with a corner of the
//   opposite label. Where both sides are about as near (the opposite side's triangles within
//   contact_distance of its nearest: lips pressed together, where the fit cannot tell), the point's
//   own mesh may decide: it takes the other side when it has no edge to a point clearly of its
//   nearest side and the other side's clear points are more than 4 times nearer along its mesh's edges
//   (within side_reach; the nearest side's may be out of reach). A head that keeps its lips apart (an artist's) reaches its own lip
//   first; where a scan's mesh joins the lips, both are near and the fit's side stays;
// - normal compatibility: among the triangles it may bind to, one whose normal is more than
//   max_normal_angle_degrees from the point's own normal is passed over while another is found.
// Points far from the surface (hair, eyeballs, accessories) get a smaller weight:
// 1 within near_distance, 0 beyond far_distance, a smoothstep between; and a connected piece of
// the points' mesh (an eyeball, teeth, a hair card) with less than still_piece_fraction of its
// points within near_distance stays still as a whole (weight 0).
#include <cstdint>
#include <vector>

#include "facetensor/core/types.h"
#include "facetensor/register/closest_point.h"

namespace facetensor {

struct SurfaceBindingOptions {
  int neighbours = 8;                     // surface vertices whose triangles are searched per point
  double max_normal_angle_degrees = 80;   // between the point's normal and a candidate triangle's
  int region_rings = 2;                   // rings of the point's own mesh voting for its region
  double trust_distance = 0.05;           // a point this close to its nearest triangle keeps its region
  double contact_distance = 0.05;         // the other side this much farther than the nearest, or less: ambiguous
  double side_reach = 1.0;                // how far along its own mesh an ambiguous point looks for a clear side
  double near_distance = 1.0;             // weight 1 up to here (the data's units) ...
  double far_distance = 2.0;              // ... 0 from here (infinity: every point weight 1)
  double still_piece_fraction = 0.5;      // pieces with fewer points near the surface stay still (0: off)
  int threads = 0;                        // of the searches (0: all this process may use)
};

struct SurfaceBinding {
  std::vector<int32_t> triangle;  // q, into the surface's triangles
  RowMatrixXd barycentric;        // q x 3
  Eigen::VectorXd offset;         // q, signed distance along the bound triangle's normal
  Eigen::VectorXd distance;       // q, to the bound surface point
  Eigen::VectorXd weight;         // q, in [0, 1]
  std::vector<int32_t> region;    // q, the point's region label (0: none)
  std::vector<bool> normal_compatible;  // q, the bound triangle passed the normal rule
  Eigen::Index n_region_constrained = 0;  // points whose best triangle touched the opposite region (re-bound)
  Eigen::Index n_ambiguous = 0;           // points with both sides within contact_distance (side from their mesh)
  Eigen::Index n_side_from_mesh = 0;      // of them, those whose mesh gave the other side than the nearest triangle
  Eigen::Index n_still_pieces = 0;        // pieces of the points' mesh left still as a whole
};

// points q x 3 with their mesh's triangles (point_triangles, indices < q; used for normals and
// rings); vertex_region: one label per surface vertex (or empty: no regions), labels in
// [0, opposite.size()); opposite[r]: the label region r may not bind to, or -1.
// Throws InputError for empty or non-finite points, bad indices or labels, or bad options.
SurfaceBinding bind_to_surface(const SurfaceIndex& surface, const Eigen::Ref<const RowMatrixXd>& points,
                               const Eigen::Ref<const TriangleIndices>& point_triangles,
                               const std::vector<int32_t>& vertex_region, const std::vector<int32_t>& opposite,
                               const SurfaceBindingOptions& options = {});

// The steps of bind_to_surface that stand alone: its seam rules on the points' own mesh.

// The vertex rings of a triangle mesh of n vertices, as compressed rows: vertex v's neighbours
// (each once, ascending) are neighbours[offsets[v] .. offsets[v + 1]).
struct MeshRings {
  std::vector<int32_t> offsets;     // n + 1
  std::vector<int32_t> neighbours;
};
MeshRings mesh_rings(const Eigen::Ref<const TriangleIndices>& triangles, Eigen::Index n);

// How far along the mesh's edges (Dijkstra; lengths from points, q x 3) each point is from the
// nearest point with source[r] != 0, up to reach (infinity beyond it, or with no source reached).
std::vector<double> distance_along_mesh(const Eigen::Ref<const RowMatrixXd>& points, const MeshRings& rings,
                                        const std::vector<char>& source, double reach);

// The side rule for pressed lips: each ambiguous point (both sides about as near the surface; its
// region > 0 with an opposite > 0) takes the opposite side when it has no edge to a clear
// (non-ambiguous) point of its own region and the opposite side's clear points are more than 4 times
// nearer along the mesh than its own side's (distance_along_mesh within side_reach). region (q) is
// updated in place; returns how many points changed side.
Eigen::Index side_from_mesh(const Eigen::Ref<const RowMatrixXd>& points, const MeshRings& rings,
                            const std::vector<char>& ambiguous, const std::vector<int32_t>& opposite, double side_reach,
                            std::vector<int32_t>& region);

// The region vote, repeated rounds times: a point not trusted (not on the surface) takes the label
// (in 1..n_labels-1) of a clear majority (at least twice its own label's votes) of itself and its
// ring; unlabelled (0) neighbours do not vote. region (q) is updated in place.
void vote_regions(const MeshRings& rings, const std::vector<char>& trusted, int32_t n_labels, int rounds,
                  std::vector<int32_t>& region);

// The connected pieces of the points' mesh (triangles, indices < q) with fewer than fraction of their
// points within near_distance (distance, q) stay still: their weight (q) is set to 0. Returns their count.
Eigen::Index still_pieces(const Eigen::Ref<const TriangleIndices>& triangles, const Eigen::Ref<const Eigen::VectorXd>& distance,
                          double near_distance, double fraction, Eigen::Ref<Eigen::VectorXd> weight);

// One opening of a surface (a mouth, an eye): its rim is the boundary loop of the surface nearest
// corner_a and corner_b, split at those two corners into the upper rim (the arc holding the rim
// vertex nearest upper_hint) and the lower rim.
struct SeamOpening {
  int32_t corner_a = -1, corner_b = -1;  // surface vertices at (or near) the opening's corners
  int32_t upper_hint = -1;               // a surface vertex on (or near) the upper rim
  int32_t upper_label = 0, lower_label = 0;
  double radius = 0;                     // reach from the rim, along the surface (the data's units)
};

// Region labels of a surface's vertices around its openings: a vertex within radius of an
// opening's rim, measured along the surface's edges (so the lips are apart however close they
// come in space), takes the label of the rim part nearest it: upper_label, lower_label, or 0 for
// the corner_margin fraction of each rim's length at either corner (where both sides meet).
// Vertices reached from no rim are 0; the nearest rim wins where openings' reaches overlap.
// Throws InputError for bad indices, labels or radii, or an opening without a boundary loop
// within radius of both its corners.
std::vector<int32_t> seam_regions(const Eigen::Ref<const RowMatrixXd>& vertices,
                                  const Eigen::Ref<const TriangleIndices>& triangles,
                                  const std::vector<SeamOpening>& openings, double corner_margin = 0.04);

// The displacement of every bound point for K displacements of the surface vertices:
// corners q x 3 (surface vertex indices, T[triangle]), barycentric q x 3, weight q;
// displacements K x 3n float32 (row k: n x 3 flattened); linear: a 3 x 3 map applied to each
// result (units and frame). out K x 3q float32: linear * weight * sum_c b_c D[corners_c].
// A corner at or beyond n (the model covers fewer vertices than the surface) counts as still.
RowMatrixXf transfer_through_binding(const Eigen::Ref<const TriangleIndices>& corners,
                                     const Eigen::Ref<const RowMatrixXd>& barycentric,
                                     const Eigen::Ref<const Eigen::VectorXd>& weight,
                                     const Eigen::Ref<const RowMatrixXf>& displacements,
                                     const Eigen::Ref<const Eigen::Matrix3d>& linear);

}  // namespace facetensor
