#include "facetensor/synthesise/surface_binding.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <string>
#include <thread>
#include <utility>

#include <Eigen/Geometry>

#include "facetensor/core/checks.h"
#include "facetensor/core/errors.h"
#include "facetensor/core/threads.h"
#include "facetensor/preprocess/clean_mesh.h"  // boundary_loops, keep_faces
#include "facetensor/register/nearest_neighbours.h"
#include "facetensor/register/rigid_icp.h"  // vertex_normals

namespace facetensor {

namespace {

struct Candidate {
  int32_t triangle = -1;
  Eigen::Vector3d barycentric{1, 0, 0};
  double squared_distance = std::numeric_limits<double>::infinity();
  int32_t region = 0;  // the label of the triangle's labelled corner nearest the point
};

// The label of a triangle seen from a point: that of its labelled corner with the largest weight
// (0 if no corner with a weight is labelled), so a triangle at the edge of a region still tells the
// point its side; a point on the triangle's unlabelled corner or edge has none (where sides meet).
int32_t corner_region(const std::vector<int32_t>& vertex_region, const SurfaceIndex& s, int32_t f,
                      const Eigen::Vector3d& bary) {
  if (vertex_region.empty()) return 0;
  int32_t label = 0;
  double best = 0;
  for (int c = 0; c < 3; ++c) {
    const int32_t l = vertex_region[size_t(s.triangles(f, c))];
    if (l != 0 && bary(c) > best) best = bary(c), label = l;
  }
  return label;
}

// Whether a triangle has a corner of the given label.
bool touches_region(const std::vector<int32_t>& vertex_region, const SurfaceIndex& s, int32_t f, int32_t label) {
  for (int c = 0; c < 3; ++c)
    if (vertex_region[size_t(s.triangles(f, c))] == label) return true;
  return false;
}

// The distance from each of P's given rows to the nearest of the surface's triangles with a corner of
// the given label (infinity when it has none): closest points on those triangles alone, searched
// around each row's k nearest of their vertices.
Eigen::VectorXd distance_to_triangles_of(const SurfaceIndex& s, const std::vector<int32_t>& vertex_region,
                                         int32_t label, const Eigen::Ref<const RowMatrixXd>& P,
                                         const std::vector<Eigen::Index>& rows, int k, int threads) {
  Eigen::VectorXd out = Eigen::VectorXd::Constant(Eigen::Index(rows.size()), std::numeric_limits<double>::infinity());
  std::vector<char> keep(size_t(s.triangles.rows()), 0);
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f)
    keep[size_t(f)] = touches_region(vertex_region, s, int32_t(f), label);
  if (std::find(keep.begin(), keep.end(), 1) == keep.end()) return out;
  const CleanedMesh side = keep_faces(s.vertices, s.triangles, keep, true);  // preprocess/clean_mesh
  RowMatrixXd Q(Eigen::Index(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i) Q.row(Eigen::Index(i)) = P.row(rows[i]);
  return closest_points(build_surface_index(side.vertices, side.triangles), Q, k, threads).distances;
}

// How much nearer along a point's mesh the other side's clear points must be than its nearest side's
// for the mesh to overrule the fit. Measured on simulated heads (docs/own-head.md): 2 relabels
// wrongly where a dense scan joins the lips (6 flips on 8 heads of 20,000-50,000 vertices, 1 without
// the rule); 4 keeps those at 1 and the coarse scans' at 13 on 24, and on the subdivided face heads of
// seeds 0-2 (lips apart in the mesh) leaves 1 flip among the pressed-together vertices (13 without the
// rule, 0 with 2).
constexpr double kSideRatio = 4.0;

double smoothstep_weight(double d, double near, double far) {
  if (!(d > near)) return 1.0;
  if (!(d < far)) return 0.0;
  const double x = (d - near) / (far - near);
  return 1.0 - x * x * (3.0 - 2.0 * x);
}


// The checks of bind_to_surface's arguments, in the order it makes them.
void check_points(const Eigen::Ref<const RowMatrixXd>& P, const Eigen::Ref<const TriangleIndices>& PT) {
  const Eigen::Index q = P.rows();
  if (q == 0 || P.cols() != 3) throw InputError("bind_to_surface: the points must be q x 3 with q >= 1");
  if (!P.allFinite()) throw InputError("bind_to_surface: the points have NaN or infinite coordinates");
  if (PT.rows() == 0) throw InputError("bind_to_surface: the points' mesh has no triangles");
  if (PT.minCoeff() < 0 || PT.maxCoeff() >= q)
    throw InputError("bind_to_surface: the points' triangles index outside 0.." + std::to_string(q - 1));
}

void check_options(const SurfaceBindingOptions& o) {
  if (o.neighbours < 1) throw InputError("bind_to_surface: neighbours must be >= 1");
  if (o.region_rings < 0) throw InputError("bind_to_surface: region_rings must be >= 0");
  if (!(o.max_normal_angle_degrees > 0)) throw InputError("bind_to_surface: max_normal_angle_degrees must be > 0");
  if (!(o.trust_distance >= 0)) throw InputError("bind_to_surface: trust_distance must be >= 0");
  if (!(o.contact_distance >= 0)) throw InputError("bind_to_surface: contact_distance must be >= 0");
  if (!(o.side_reach >= 0)) throw InputError("bind_to_surface: side_reach must be >= 0");
  if (!(o.near_distance >= 0) || !(o.far_distance > o.near_distance))
    throw InputError("bind_to_surface: need 0 <= near_distance < far_distance");
}

void check_regions(const SurfaceIndex& s, const std::vector<int32_t>& vertex_region, const std::vector<int32_t>& opposite) {
  if (vertex_region.empty()) return;
  const int32_t n_labels = int32_t(opposite.size());
  if (Eigen::Index(vertex_region.size()) != s.vertices.rows())
    throw InputError("bind_to_surface: " + std::to_string(vertex_region.size()) + " region labels for " +
                     std::to_string(s.vertices.rows()) + " surface vertices");
  for (int32_t r : vertex_region)
    if (r < 0 || r >= n_labels) throw InputError("bind_to_surface: a region label is outside 0..opposite.size()-1");
  for (int32_t r : opposite)
    if (r < -1 || r >= n_labels) throw InputError("bind_to_surface: an opposite label is outside -1..opposite.size()-1");
}

// Unit normals of the surface's triangles (zero for a degenerate one).
RowMatrixXd triangle_normals(const SurfaceIndex& s) {
  RowMatrixXd TN(s.triangles.rows(), 3);
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f) {
    const Eigen::Vector3d a = s.vertices.row(s.triangles(f, 0)), b = s.vertices.row(s.triangles(f, 1)),
                          c = s.vertices.row(s.triangles(f, 2));
    Eigen::Vector3d nf = (b - a).cross(c - a);
    const double len = nf.norm();
    TN.row(f) = len > 0 ? Eigen::RowVector3d(nf.transpose() / len) : Eigen::RowVector3d::Zero();
  }
  return TN;
}

// The search for one point's triangle among those around its k nearest surface vertices.
struct CandidateSearch {
  const SurfaceIndex& s;
  const Eigen::Ref<const RowMatrixXd>& P;
  const RowMatrixXd& PN;          // the points' normals
  const RowMatrixXd& TN;          // the surface's triangle normals
  const Neighbours& nn;           // the points' k nearest surface vertices
  int k;
  double cos_max;                 // of the normal rule's angle
  const std::vector<int32_t>& vertex_region;

  // The best candidate of point r: normal-compatible first, then any; forbidden: a region whose
  // triangles (any corner) are passed over (-1: none); nearest: the closest candidate, normals aside.
  Candidate best(Eigen::Index r, int32_t forbidden, bool& compatible, Candidate* nearest) const {
    const Eigen::Vector3d p = P.row(r).transpose(), pn = PN.row(r).transpose();
    Candidate good, any, closest;
    for (int j = 0; j < k; ++j) {
      const int64_t v = nn.indices(r, j);
      if (v < 0) break;
      for (int32_t t = s.vertex_triangle_offsets[size_t(v)]; t < s.vertex_triangle_offsets[size_t(v) + 1]; ++t) {
        const int32_t f = s.vertex_triangles[size_t(t)];
        const Eigen::Vector3d a = s.vertices.row(s.triangles(f, 0)), b = s.vertices.row(s.triangles(f, 1)),
                              c = s.vertices.row(s.triangles(f, 2));
        const Eigen::Vector3d bary = closest_point_barycentric(p, a, b, c);
        if (forbidden >= 0 && touches_region(vertex_region, s, f, forbidden)) continue;
        const int32_t region = corner_region(vertex_region, s, f, bary);
        const double d2 = (bary(0) * a + bary(1) * b + bary(2) * c - p).squaredNorm();
        const bool ok = pn.squaredNorm() == 0 || pn.dot(TN.row(f).transpose()) >= cos_max;
        Candidate& slot = ok ? good : any;
        if (d2 < slot.squared_distance) slot = {f, bary, d2, region};
        if (d2 < closest.squared_distance) closest = {f, bary, d2, region};
      }
    }
    if (nearest) *nearest = closest;
    compatible = good.triangle >= 0;
    return compatible ? good : any;
  }
};

// Pass 1: each point's own best, whether it passed the normal rule, and its nearest triangle
// (which gives its region).
struct FirstPass {
  std::vector<Candidate> best, nearest;
  std::vector<bool> compatible;
};

FirstPass first_pass(const CandidateSearch& search, Eigen::Index q, int threads) {
  FirstPass out;
  out.best.resize(size_t(q));
  out.nearest.resize(size_t(q));
  out.compatible.resize(size_t(q));
  // each point on its own: shared out in blocks, the same result for any thread count
  std::vector<char> ok(static_cast<size_t>(q), 0);
  auto run = [&](Eigen::Index begin, Eigen::Index end) {
    for (Eigen::Index r = begin; r < end; ++r) {
      bool good = false;
      out.best[size_t(r)] = search.best(r, -1, good, &out.nearest[size_t(r)]);
      ok[size_t(r)] = good;
    }
  };
  const Eigen::Index per_thread = 2048;
  const int used = int(std::max<Eigen::Index>(1, std::min<Eigen::Index>(threads, q / per_thread)));
  if (used == 1) {
    run(0, q);
  } else {
    std::vector<std::thread> pool;
    const Eigen::Index block = (q + used - 1) / used;
    for (int t = 0; t < used; ++t) pool.emplace_back(run, t * block, std::min(q, (t + 1) * block));
    for (auto& th : pool) th.join();
  }
  for (Eigen::Index r = 0; r < q; ++r) out.compatible[size_t(r)] = ok[size_t(r)] != 0;
  return out;
}

// The points whose nearest side's opposite is also about as near (lips pressed together: the
// opposite side's triangles within contact_distance of the nearest), counted in n_ambiguous.
std::vector<char> ambiguous_points(const SurfaceIndex& s, const std::vector<int32_t>& vertex_region,
                                   const std::vector<int32_t>& opposite, const Eigen::Ref<const RowMatrixXd>& P,
                                   const std::vector<int32_t>& region, const std::vector<Candidate>& nearest,
                                   const SurfaceBindingOptions& o, int threads, Eigen::Index& n_ambiguous) {
  const Eigen::Index q = P.rows();
  std::vector<char> ambiguous(static_cast<size_t>(q), 0);
  for (int32_t other = 1; other < int32_t(opposite.size()); ++other) {
    std::vector<Eigen::Index> rows;  // the points whose opposite side is `other`
    for (Eigen::Index r = 0; r < q; ++r) {
      const int32_t own = region[size_t(r)];
      if (own > 0 && opposite[size_t(own)] == other) rows.push_back(r);
    }
    if (rows.empty()) continue;
    const Eigen::VectorXd d = distance_to_triangles_of(s, vertex_region, other, P, rows, o.neighbours, threads);
    for (size_t i = 0; i < rows.size(); ++i)
      if (d(Eigen::Index(i)) <= std::sqrt(nearest[size_t(rows[i])].squared_distance) + o.contact_distance)
        ambiguous[size_t(rows[i])] = 1, ++n_ambiguous;
  }
  return ambiguous;
}

// Pass 2: each point bound to its best triangle; one whose best touches the region opposite its own
// searches again without it. Fills out's triangle, barycentric, offset, distance, weight, normal_compatible.
void bind_points(const CandidateSearch& search, const FirstPass& pass, const std::vector<int32_t>& opposite,
                 const SurfaceBindingOptions& o, SurfaceBinding& out) {
  const SurfaceIndex& s = search.s;
  const std::vector<int32_t>& vertex_region = search.vertex_region;
  const Eigen::Index q = search.P.rows();
  out.triangle.resize(size_t(q));
  out.barycentric.resize(q, 3);
  out.offset.resize(q);
  out.distance.resize(q);
  out.weight.resize(q);
  out.normal_compatible = pass.compatible;
  for (Eigen::Index r = 0; r < q; ++r) {
    Candidate c = pass.best[size_t(r)];
    const int32_t own = out.region[size_t(r)];
    const int32_t forbidden = (!vertex_region.empty() && own > 0) ? opposite[size_t(own)] : -1;
    double weight_factor = 1.0;
    if (forbidden >= 0 && c.triangle >= 0 && touches_region(vertex_region, s, c.triangle, forbidden)) {
      ++out.n_region_constrained;
      bool ok = false;
      const Candidate again = search.best(r, forbidden, ok, nullptr);
      if (again.triangle >= 0) {
        c = again;
        out.normal_compatible[size_t(r)] = ok;
      } else {
        weight_factor = 0.0;  // nothing allowed nearby: the point stays still rather than follow the other side
      }
    }
    if (c.triangle < 0) throw InputError("bind_to_surface: a point found no surface triangle (is the surface empty?)");
    const Eigen::Vector3d a = s.vertices.row(s.triangles(c.triangle, 0)), b = s.vertices.row(s.triangles(c.triangle, 1)),
                          cc = s.vertices.row(s.triangles(c.triangle, 2));
    const Eigen::Vector3d x = c.barycentric(0) * a + c.barycentric(1) * b + c.barycentric(2) * cc;
    const Eigen::Vector3d p = search.P.row(r).transpose();
    out.triangle[size_t(r)] = c.triangle;
    out.barycentric.row(r) = c.barycentric.transpose();
    out.offset(r) = (p - x).dot(search.TN.row(c.triangle).transpose());
    out.distance(r) = (p - x).norm();
    out.weight(r) = weight_factor * smoothstep_weight(out.distance(r), o.near_distance, o.far_distance);
  }
}

// The root of v's set in a union-find forest, halving the path on the way.
int32_t root_of(std::vector<int32_t>& parent, int32_t v) {
  while (parent[size_t(v)] != v) v = parent[size_t(v)] = parent[size_t(parent[size_t(v)])];
  return v;
}

}  // namespace


MeshRings mesh_rings(const Eigen::Ref<const TriangleIndices>& T, Eigen::Index n) {
  std::vector<std::pair<int32_t, int32_t>> edges;
  edges.reserve(size_t(6 * T.rows()));
  for (Eigen::Index f = 0; f < T.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int32_t a = T(f, c), b = T(f, (c + 1) % 3);
      edges.emplace_back(a, b);
      edges.emplace_back(b, a);
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  MeshRings rings;
  rings.offsets.assign(size_t(n) + 1, 0);
  rings.neighbours.resize(edges.size());
  for (size_t e = 0; e < edges.size(); ++e) {
    ++rings.offsets[size_t(edges[e].first) + 1];
    rings.neighbours[e] = edges[e].second;
  }
  for (Eigen::Index v = 0; v < n; ++v) rings.offsets[size_t(v) + 1] += rings.offsets[size_t(v)];
  return rings;
}

std::vector<double> distance_along_mesh(const Eigen::Ref<const RowMatrixXd>& P, const MeshRings& rings,
                                        const std::vector<char>& source, double reach) {
  using Item = std::pair<double, int32_t>;
  std::vector<double> dist(size_t(P.rows()), std::numeric_limits<double>::infinity());
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
  for (Eigen::Index r = 0; r < P.rows(); ++r)
    if (source[size_t(r)]) dist[size_t(r)] = 0, heap.emplace(0.0, int32_t(r));
  while (!heap.empty()) {
    const auto [d, v] = heap.top();
    heap.pop();
    if (d > dist[size_t(v)]) continue;
    for (int32_t i = rings.offsets[size_t(v)]; i < rings.offsets[size_t(v) + 1]; ++i) {
      const int32_t w = rings.neighbours[size_t(i)];
      const double dw = d + (P.row(v) - P.row(w)).norm();
      if (dw < dist[size_t(w)] && dw <= reach) dist[size_t(w)] = dw, heap.emplace(dw, w);
    }
  }
  return dist;
}

Eigen::Index side_from_mesh(const Eigen::Ref<const RowMatrixXd>& P, const MeshRings& rings,
                            const std::vector<char>& ambiguous, const std::vector<int32_t>& opposite, double side_reach,
                            std::vector<int32_t>& region) {
  const Eigen::Index q = P.rows();
  const int32_t n_labels = int32_t(opposite.size());
  // along[l][r]: how far along the mesh point r is from the nearest point whose side is clearly l.
  std::vector<std::vector<double>> along(static_cast<size_t>(n_labels));
  for (int32_t l = 1; l < n_labels; ++l) {
    std::vector<char> clear(static_cast<size_t>(q), 0);
    for (Eigen::Index r = 0; r < q; ++r) clear[size_t(r)] = region[size_t(r)] == l && !ambiguous[size_t(r)];
    along[size_t(l)] = distance_along_mesh(P, rings, clear, side_reach);
  }
  // The other side only where the mesh keeps the sides apart: the point has no edge to a point
  // clearly of its nearest side, and the other side's clear points are more than kSideRatio times nearer
  // along the mesh (an artist's pressed lips: its own lip is near along the mesh, the lip the
  // fit put it on is around the mouth's corner or inside). Where a scan joins the lips both are
  // near, and the fit's side stays.
  Eigen::Index changed = 0;
  for (Eigen::Index r = 0; r < q; ++r) {
    if (!ambiguous[size_t(r)]) continue;
    const int32_t own = region[size_t(r)], other = opposite[size_t(own)];
    bool joined = false;
    for (int32_t i = rings.offsets[size_t(r)]; i < rings.offsets[size_t(r) + 1]; ++i) {
      const int32_t w = rings.neighbours[size_t(i)];
      joined = joined || (!ambiguous[size_t(w)] && region[size_t(w)] == own);
    }
    const double d_own = along[size_t(own)][size_t(r)], d_other = along[size_t(other)][size_t(r)];
    if (!joined && d_other < std::numeric_limits<double>::infinity() && kSideRatio * d_other < d_own) {
      region[size_t(r)] = other;
      ++changed;
    }
  }
  return changed;
}

void vote_regions(const MeshRings& rings, const std::vector<char>& trusted, int32_t n_labels, int rounds,
                  std::vector<int32_t>& region) {
  const Eigen::Index q = Eigen::Index(region.size());
  std::vector<int32_t> votes(static_cast<size_t>(n_labels));
  for (int ring = 0; ring < rounds; ++ring) {
    std::vector<int32_t> next = region;
    for (Eigen::Index r = 0; r < q; ++r) {
      std::fill(votes.begin(), votes.end(), 0);
      votes[size_t(region[size_t(r)])] += 1;
      for (int32_t i = rings.offsets[size_t(r)]; i < rings.offsets[size_t(r) + 1]; ++i)
        votes[size_t(region[size_t(rings.neighbours[size_t(i)])])] += 1;
      votes[0] = 0;  // unlabelled neighbours do not vote
      const int32_t own = region[size_t(r)];
      int32_t best = own;
      for (int32_t l = 1; l < n_labels; ++l)
        if (votes[size_t(l)] > votes[size_t(best)]) best = l;
      // Only a clear majority relabels (twice the point's own side): where the mesh itself
      // bridges the opening (closed lips of a scan) the rings are split and nothing changes.
      if (!trusted[size_t(r)] && best != 0 && votes[size_t(best)] > 0 &&
          (own == 0 || votes[size_t(best)] >= 2 * votes[size_t(own)]))
        next[size_t(r)] = best;
    }
    region.swap(next);
  }
}

Eigen::Index still_pieces(const Eigen::Ref<const TriangleIndices>& PT, const Eigen::Ref<const Eigen::VectorXd>& distance,
                          double near_distance, double fraction, Eigen::Ref<Eigen::VectorXd> weight) {
  const Eigen::Index q = distance.size();
  std::vector<int32_t> parent(static_cast<size_t>(q));
  for (Eigen::Index r = 0; r < q; ++r) parent[size_t(r)] = int32_t(r);
  for (Eigen::Index f = 0; f < PT.rows(); ++f)
    for (int c = 1; c < 3; ++c) {
      const int32_t a = root_of(parent, PT(f, 0)), b = root_of(parent, PT(f, c));
      if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
    }
  std::vector<int32_t> size(static_cast<size_t>(q), 0), near(static_cast<size_t>(q), 0);
  for (Eigen::Index r = 0; r < q; ++r) {
    const int32_t g = root_of(parent, int32_t(r));
    ++size[size_t(g)];
    if (distance(r) <= near_distance) ++near[size_t(g)];
  }
  for (Eigen::Index r = 0; r < q; ++r) {
    const int32_t g = root_of(parent, int32_t(r));
    if (near[size_t(g)] < fraction * size[size_t(g)]) weight(r) = 0;
  }
  Eigen::Index pieces = 0;
  for (Eigen::Index r = 0; r < q; ++r)
    if (root_of(parent, int32_t(r)) == r && near[size_t(r)] < fraction * size[size_t(r)]) ++pieces;
  return pieces;
}

SurfaceBinding bind_to_surface(const SurfaceIndex& s, const Eigen::Ref<const RowMatrixXd>& P,
                               const Eigen::Ref<const TriangleIndices>& PT, const std::vector<int32_t>& vertex_region,
                               const std::vector<int32_t>& opposite, const SurfaceBindingOptions& o) {
  check_points(P, PT);
  check_options(o);
  check_regions(s, vertex_region, opposite);
  const Eigen::Index q = P.rows();
  const int32_t n_labels = int32_t(opposite.size());
  const int threads = resolve_threads(o.threads, "bind_to_surface");

  const RowMatrixXd PN = vertex_normals(P, PT);
  const double cos_max = std::cos(o.max_normal_angle_degrees * M_PI / 180.0);
  const int k = int(std::min<Eigen::Index>(o.neighbours, s.tree.size()));
  const Neighbours nn = nearest_neighbours(s.tree, P, k, std::numeric_limits<double>::infinity(), threads);
  const RowMatrixXd TN = triangle_normals(s);
  const CandidateSearch search{s, P, PN, TN, nn, k, cos_max, vertex_region};
  const FirstPass pass = first_pass(search, q, threads);

  SurfaceBinding out;
  out.region.assign(size_t(q), 0);
  // The side of a seam is the Euclidean nearest triangle's: the normal rule must not choose it
  // (at a lip the point's normal, averaged over its mesh's faces, may point across the opening).
  for (Eigen::Index r = 0; r < q; ++r) out.region[size_t(r)] = pass.nearest[size_t(r)].region;
  const bool seams = !vertex_region.empty() && n_labels > 1;
  const MeshRings rings = seams ? mesh_rings(PT, q) : MeshRings{};  // the points' own mesh, for the rules below

  // Both sides about as near (lips pressed together): the point's own mesh may tell (side_from_mesh).
  if (seams && o.side_reach > 0) {
    const std::vector<char> ambiguous =
        ambiguous_points(s, vertex_region, opposite, P, out.region, pass.nearest, o, threads, out.n_ambiguous);
    if (out.n_ambiguous > 0) out.n_side_from_mesh = side_from_mesh(P, rings, ambiguous, opposite, o.side_reach, out.region);
  }
  // The region vote over rings of the point's own mesh, for points not on the surface (vote_regions).
  if (seams && o.region_rings > 0) {
    std::vector<char> trusted(static_cast<size_t>(q));
    for (Eigen::Index r = 0; r < q; ++r)
      trusted[size_t(r)] = pass.nearest[size_t(r)].squared_distance <= o.trust_distance * o.trust_distance;
    vote_regions(rings, trusted, n_labels, o.region_rings, out.region);
  }
  bind_points(search, pass, opposite, o, out);
  if (o.still_piece_fraction > 0)  // pieces of the points' mesh mostly off the surface stay still
    out.n_still_pieces = still_pieces(PT, out.distance, o.near_distance, o.still_piece_fraction, out.weight);
  return out;
}

namespace {

double dist2(const Eigen::Ref<const RowMatrixXd>& V, int32_t a, int32_t b) { return (V.row(a) - V.row(b)).squaredNorm(); }

// The position in a loop of surface vertex v, or of the rim vertex nearest it (v off the rim).
size_t nearest_on(const Eigen::Ref<const RowMatrixXd>& V, const std::vector<int32_t>& loop, int32_t v) {
  size_t best = 0;
  for (size_t i = 0; i < loop.size(); ++i) {
    if (loop[i] == v) return i;  // on the rim: itself, not a coincident vertex of the other side
    if (dist2(V, loop[i], v) < dist2(V, loop[best], v)) best = i;
  }
  return best;
}

void check_opening(const SeamOpening& op, Eigen::Index n, const std::string& which, bool no_loops) {
  for (int32_t v : {op.corner_a, op.corner_b, op.upper_hint})
    if (v < 0 || v >= n) throw InputError(which + "a corner or hint vertex is outside 0.." + std::to_string(n - 1));
  if (op.upper_label <= 0 || op.lower_label <= 0 || op.upper_label == op.lower_label)
    throw InputError(which + "the upper and lower labels must be two different labels > 0");
  if (!(op.radius > 0)) throw InputError(which + "radius must be > 0");
  if (no_loops) throw InputError(which + "the surface has no boundary loop (no opening)");
}

// The loop passing nearest both corners.
const std::vector<int32_t>& opening_loop(const Eigen::Ref<const RowMatrixXd>& V,
                                         const std::vector<std::vector<int32_t>>& loops, const SeamOpening& op) {
  size_t li = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < loops.size(); ++i) {
    const double d = dist2(V, loops[i][nearest_on(V, loops[i], op.corner_a)], op.corner_a) +
                     dist2(V, loops[i][nearest_on(V, loops[i], op.corner_b)], op.corner_b);
    if (d < best) best = d, li = i;
  }
  return loops[li];
}

// The flood's sources: every rim vertex with its label (-1: not a source) and its opening's reach.
using SeamItem = std::pair<double, int32_t>;  // (distance, vertex)
struct SeamSources {
  std::vector<int32_t> label;
  std::vector<double> reach, distance;
  std::vector<SeamItem> heap;
};

// One arc of a rim, corner to corner: side, but 0 within corner_margin of its length of either corner.
void add_arc(const Eigen::Ref<const RowMatrixXd>& V, const std::vector<int32_t>& arc, int32_t side, double radius,
             double corner_margin, SeamSources& out) {
  std::vector<double> along(arc.size(), 0.0);
  for (size_t i = 1; i < arc.size(); ++i) along[i] = along[i - 1] + std::sqrt(dist2(V, arc[i - 1], arc[i]));
  const double length = along.back();
  for (size_t i = 0; i < arc.size(); ++i) {
    const double t = length > 0 ? along[i] / length : 0.5;
    const int32_t v = arc[i];
    out.label[size_t(v)] = (t > corner_margin && t < 1 - corner_margin) ? side : 0;
    out.distance[size_t(v)] = 0;
    out.reach[size_t(v)] = radius;
    out.heap.emplace_back(0.0, v);
  }
}

// An opening's rim split at its corners into the two arcs, forwards and backwards round the loop; the
// arc holding the upper hint is the upper side.
void add_rim(const Eigen::Ref<const RowMatrixXd>& V, const std::vector<int32_t>& loop, const SeamOpening& op,
             double corner_margin, const std::string& which, SeamSources& out) {
  const size_t m = loop.size(), ia = nearest_on(V, loop, op.corner_a), ib = nearest_on(V, loop, op.corner_b),
               iu = nearest_on(V, loop, op.upper_hint);
  if (dist2(V, loop[ia], op.corner_a) > op.radius * op.radius || dist2(V, loop[ib], op.corner_b) > op.radius * op.radius)
    throw InputError(which + "no boundary loop passes within radius of both corners (is the opening closed?)");
  if (m < 4 || ia == ib) throw InputError(which + "the corners fall on one rim vertex (or the rim is too short)");
  if (iu == ia || iu == ib) throw InputError(which + "the upper hint falls on a corner of the rim");
  for (int dir : {+1, -1}) {
    std::vector<int32_t> arc;
    bool has_hint = false;
    for (size_t i = ia;; i = (i + m + size_t(dir)) % m) {
      arc.push_back(loop[i]);
      has_hint = has_hint || (i == iu && i != ia && i != ib);
      if (i == ib) break;
    }
    add_arc(V, arc, has_hint ? op.upper_label : op.lower_label, op.radius, corner_margin, out);
  }
}

// Dijkstra from every source at once along the surface's edges; each vertex keeps the label of the
// source it is nearest and is reached only within that source's reach.
std::vector<int32_t> flood_from_rims(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                                     SeamSources& src) {
  const Eigen::Index n = V.rows();
  const MeshRings rings = mesh_rings(T, n);
  std::vector<int32_t> label(size_t(n), 0);
  for (Eigen::Index v = 0; v < n; ++v) label[size_t(v)] = src.label[size_t(v)] > 0 ? src.label[size_t(v)] : 0;
  std::vector<int32_t> origin(size_t(n), -1);
  std::vector<SeamItem>& heap = src.heap;
  std::vector<double>& distance = src.distance;
  for (const SeamItem& it : heap) origin[size_t(it.second)] = it.second;
  std::make_heap(heap.begin(), heap.end(), std::greater<SeamItem>());
  while (!heap.empty()) {
    std::pop_heap(heap.begin(), heap.end(), std::greater<SeamItem>());
    const auto [d, v] = heap.back();
    heap.pop_back();
    if (d > distance[size_t(v)]) continue;
    const int32_t o = origin[size_t(v)];
    for (int32_t i = rings.offsets[size_t(v)]; i < rings.offsets[size_t(v) + 1]; ++i) {
      const int32_t u = rings.neighbours[size_t(i)];
      const double du = d + std::sqrt(dist2(V, u, v));
      if (du < distance[size_t(u)] && du <= src.reach[size_t(o)]) {
        distance[size_t(u)] = du;
        origin[size_t(u)] = o;
        label[size_t(u)] = std::max(0, src.label[size_t(o)]);
        heap.emplace_back(du, u);
        std::push_heap(heap.begin(), heap.end(), std::greater<SeamItem>());
      }
    }
  }
  return label;
}

}  // namespace

std::vector<int32_t> seam_regions(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                                  const std::vector<SeamOpening>& openings, double corner_margin) {
  const Eigen::Index n = V.rows();
  if (n == 0 || V.cols() != 3 || !V.allFinite())
    throw InputError("seam_regions: the vertices must be n x 3, n >= 1, finite");
  if (T.rows() == 0 || T.minCoeff() < 0 || T.maxCoeff() >= n)
    throw InputError("seam_regions: the triangles must index 0.." + std::to_string(n - 1));
  if (!(corner_margin >= 0 && corner_margin < 0.5)) throw InputError("seam_regions: need 0 <= corner_margin < 0.5");
  const std::vector<std::vector<int32_t>> loops = boundary_loops(T, n);  // preprocess/clean_mesh
  SeamSources src;
  src.label.assign(size_t(n), -1);
  src.reach.assign(size_t(n), 0.0);
  src.distance.assign(size_t(n), std::numeric_limits<double>::infinity());
  for (size_t k = 0; k < openings.size(); ++k) {
    const std::string which = "seam_regions: opening " + std::to_string(k) + ": ";
    check_opening(openings[k], n, which, loops.empty());
    add_rim(V, opening_loop(V, loops, openings[k]), openings[k], corner_margin, which, src);
  }
  return flood_from_rims(V, T, src);
}

namespace {

// Each point's corner weights (weight x barycentric), and its corners' vertices, -1 for a corner the
// model (n vertices) does not cover or that has no weight: 3 per point.
void corner_weights(const Eigen::Ref<const TriangleIndices>& C, const Eigen::Ref<const RowMatrixXd>& B,
                    const Eigen::Ref<const Eigen::VectorXd>& W, Eigen::Index n, std::vector<int64_t>& vertex,
                    std::vector<float>& w) {
  const Eigen::Index q = C.rows();
  vertex.resize(size_t(3 * q));
  w.resize(size_t(3 * q));
  for (Eigen::Index r = 0; r < q; ++r)
    for (int c = 0; c < 3; ++c) {
      const int64_t v = C(r, c);
      const float bw = float(W(r) * B(r, c));
      const bool used = v < n && bw != 0;
      vertex[size_t(3 * r + c)] = used ? v : -1;
      w[size_t(3 * r + c)] = used ? bw : 0.0f;
    }
}

}  // namespace

RowMatrixXf transfer_through_binding(const Eigen::Ref<const TriangleIndices>& C, const Eigen::Ref<const RowMatrixXd>& B,
                                     const Eigen::Ref<const Eigen::VectorXd>& W, const Eigen::Ref<const RowMatrixXf>& D,
                                     const Eigen::Ref<const Eigen::Matrix3d>& L) {
  const Eigen::Index q = C.rows();
  if (B.rows() != q || B.cols() != 3 || W.size() != q)
    throw InputError("transfer_through_binding: corners, barycentric and weight must be q x 3, q x 3 and q");
  if (D.cols() % 3 != 0) throw InputError("transfer_through_binding: the displacements must be K x 3n");
  if (!L.allFinite()) throw InputError("transfer_through_binding: the linear map has NaN or infinite entries");
  const Eigen::Index n = D.cols() / 3;
  if (q && C.minCoeff() < 0) throw InputError("transfer_through_binding: a corner index is negative");
  // Each point's corner weights once, then one sequential pass over each displacement row (a row fits in cache).
  std::vector<int64_t> vertex;
  std::vector<float> w;
  corner_weights(C, B, W, n, vertex, w);
  const Eigen::Matrix3f Lf = L.cast<float>();
  const bool identity = L.isIdentity();
  RowMatrixXf out(D.rows(), 3 * q);
  for (Eigen::Index k = 0; k < D.rows(); ++k) {
    const float* d = D.row(k).data();
    float* o = out.row(k).data();
    for (Eigen::Index r = 0; r < q; ++r) {
      Eigen::Vector3f x = Eigen::Vector3f::Zero();
      for (int c = 0; c < 3; ++c) {
        const int64_t v = vertex[size_t(3 * r + c)];
        if (v >= 0) x += w[size_t(3 * r + c)] * Eigen::Map<const Eigen::Vector3f>(d + 3 * v);
      }
      Eigen::Map<Eigen::Vector3f>(o + 3 * r) = identity ? x : Eigen::Vector3f(Lf * x);
    }
  }
  return out;
}

}  // namespace facetensor
