#include "facetensor/preprocess/clean_mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <unordered_map>

#include "facetensor/core/checks.h"
#include "facetensor/core/errors.h"

namespace facetensor {

namespace {

int64_t find_root(std::vector<int64_t>& parent, int64_t i) {
  while (parent[size_t(i)] != i) {
    parent[size_t(i)] = parent[size_t(parent[size_t(i)])];
    i = parent[size_t(i)];
  }
  return i;
}

// The area below which a face counts as degenerate: relative_area x (mean edge length)^2, the mean
// over every edge of the m faces (corner c to c + 1, the last back to the first). face_size(f) is
// face f's corner count, vertex(f, c) its c-th vertex.
template <typename FaceSize, typename Vertex>
double degenerate_area(const Eigen::Ref<const RowMatrixXd>& V, int64_t m, FaceSize face_size, Vertex vertex,
                       double relative_area) {
  double edge_sum = 0;
  int64_t edges = 0;
  for (int64_t f = 0; f < m; ++f) {
    const int k = face_size(f);
    for (int c = 0; c < k; ++c) edge_sum += (V.row(vertex(f, c)) - V.row(vertex(f, (c + 1) % k))).norm();
    edges += k;
  }
  const double mean_edge = edge_sum / double(edges);
  return relative_area * mean_edge * mean_edge;
}

uint64_t edge_key(int32_t a, int32_t b) { return (uint64_t(uint32_t(a)) << 32) | uint32_t(b); }

}  // namespace

CleanedMesh keep_faces(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                       const std::vector<char>& keep_face, bool drop_unreferenced) {
  const Eigen::Index n = V.rows(), m = T.rows();
  std::vector<int64_t> new_index(static_cast<size_t>(n), drop_unreferenced ? -1 : 0);
  CleanedMesh out;
  if (drop_unreferenced) {
    for (Eigen::Index f = 0; f < m; ++f)
      if (keep_face[size_t(f)])
        for (int c = 0; c < 3; ++c) new_index[size_t(T(f, c))] = 1;
  } else {
    std::fill(new_index.begin(), new_index.end(), 1);
  }
  for (Eigen::Index i = 0; i < n; ++i)
    if (new_index[size_t(i)] >= 0) {
      new_index[size_t(i)] = int64_t(out.kept_vertex.size());
      out.kept_vertex.push_back(i);
    }
  out.vertices.resize(Eigen::Index(out.kept_vertex.size()), 3);
  for (size_t j = 0; j < out.kept_vertex.size(); ++j) out.vertices.row(Eigen::Index(j)) = V.row(out.kept_vertex[j]);
  for (Eigen::Index f = 0; f < m; ++f)
    if (keep_face[size_t(f)]) out.kept_face.push_back(f);
  out.triangles.resize(Eigen::Index(out.kept_face.size()), 3);
  for (size_t j = 0; j < out.kept_face.size(); ++j)
    for (int c = 0; c < 3; ++c) out.triangles(Eigen::Index(j), c) = int(new_index[size_t(T(out.kept_face[j], c))]);
  out.removed_vertices = int64_t(n) - int64_t(out.kept_vertex.size());
  return out;
}

CleanedMesh remove_degenerate_faces(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                                    double relative_area) {
  validate_triangle_mesh(V, T, "remove_degenerate_faces");
  if (!(relative_area >= 0)) throw InputError("remove_degenerate_faces: relative_area must be >= 0");
  const Eigen::Index m = T.rows();
  const double min_area = degenerate_area(
      V, m, [](int64_t) { return 3; }, [&](int64_t f, int c) { return T(f, c); }, relative_area);
  std::vector<char> keep(static_cast<size_t>(m), 1);
  int64_t removed = 0;
  for (Eigen::Index f = 0; f < m; ++f) {
    const int a = T(f, 0), b = T(f, 1), c = T(f, 2);
    bool bad = a == b || b == c || a == c;
    if (!bad) {
      const Eigen::Vector3d e1 = (V.row(b) - V.row(a)).transpose(), e2 = (V.row(c) - V.row(a)).transpose();
      bad = !(0.5 * e1.cross(e2).norm() > min_area);
    }
    if (bad) {
      keep[size_t(f)] = 0;
      ++removed;
    }
  }
  CleanedMesh out = keep_faces(V, T, keep, false);
  out.count = removed;
  return out;
}

namespace {

// Union-find over the triangles' vertices (each root the component's smallest index); used: the
// vertices some triangle references.
void join_components(const Eigen::Ref<const TriangleIndices>& T, std::vector<int64_t>& parent, std::vector<char>& used) {
  for (Eigen::Index f = 0; f < T.rows(); ++f) {
    for (int c = 0; c < 3; ++c) used[size_t(T(f, c))] = 1;
    for (int c = 1; c < 3; ++c) {
      const int64_t r0 = find_root(parent, T(f, 0)), r = find_root(parent, T(f, c));
      if (r != r0) parent[size_t(std::max(r, r0))] = std::min(r, r0);
    }
  }
}

// Which roots (of the size per root) to keep: at least min_vertices and min_fraction of the largest.
// Returns the number of components into components and the kept ones' count.
int64_t keep_large_roots(const std::vector<int64_t>& size, int64_t min_vertices, double min_fraction,
                         std::vector<char>& keep_root, int64_t& components) {
  const size_t n = size.size();
  int64_t largest = 0;
  components = 0;
  for (size_t i = 0; i < n; ++i)
    if (size[i] > 0) {
      largest = std::max(largest, size[i]);
      ++components;
    }
  keep_root.assign(n, 0);
  int64_t kept_components = 0;
  for (size_t i = 0; i < n; ++i)
    if (size[i] > 0 && size[i] >= min_vertices && double(size[i]) >= min_fraction * double(largest)) {
      keep_root[i] = 1;
      ++kept_components;
    }
  return kept_components;
}

}  // namespace

CleanedMesh remove_small_components(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                                    int64_t min_vertices, double min_fraction) {
  validate_triangle_mesh(V, T, "remove_small_components");
  if (!(min_fraction >= 0 && min_fraction <= 1)) throw InputError("remove_small_components: min_fraction must be in [0, 1]");
  const Eigen::Index n = V.rows(), m = T.rows();
  std::vector<int64_t> parent(static_cast<size_t>(n));
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> used(static_cast<size_t>(n), 0);
  join_components(T, parent, used);
  std::vector<int64_t> size(static_cast<size_t>(n), 0);
  for (Eigen::Index i = 0; i < n; ++i)
    if (used[size_t(i)]) ++size[size_t(find_root(parent, i))];
  std::vector<char> keep_root;
  int64_t components = 0;
  const int64_t kept_components = keep_large_roots(size, min_vertices, min_fraction, keep_root, components);
  std::vector<char> keep(static_cast<size_t>(m));
  for (Eigen::Index f = 0; f < m; ++f) keep[size_t(f)] = keep_root[size_t(find_root(parent, T(f, 0)))];
  CleanedMesh out = keep_faces(V, T, keep, true);
  out.count = components - kept_components;
  return out;
}

namespace {

// Each vertex's neighbours along the triangles' edges (self-edges skipped), sorted, without repeats.
std::vector<std::vector<int32_t>> vertex_rings(const Eigen::Ref<const TriangleIndices>& T, Eigen::Index n) {
  std::vector<std::vector<int32_t>> ring(static_cast<size_t>(n));
  for (Eigen::Index f = 0; f < T.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int32_t a = T(f, c), b = T(f, (c + 1) % 3);
      if (a == b) continue;
      ring[size_t(a)].push_back(b);
      ring[size_t(b)].push_back(a);
    }
  for (auto& r : ring) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
  }
  return ring;
}

// d: each vertex's distance to its ring's mean (0 without a ring); returns each ringed vertex's mean
// distance to its ring, in vertex order.
std::vector<double> ring_offsets(const Eigen::Ref<const RowMatrixXd>& V, const std::vector<std::vector<int32_t>>& ring,
                                 std::vector<double>& d) {
  std::vector<double> spacing;
  d.assign(ring.size(), 0);
  for (Eigen::Index i = 0; i < Eigen::Index(ring.size()); ++i) {
    const auto& r = ring[size_t(i)];
    if (r.empty()) continue;
    Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
    double s = 0;
    for (int32_t j : r) {
      mean += V.row(j);
      s += (V.row(j) - V.row(i)).norm();
    }
    d[size_t(i)] = (V.row(i) - mean / double(r.size())).norm();
    spacing.push_back(s / double(r.size()));
  }
  return spacing;
}

// Marks the spikes in spike (threshold: factor x the median spacing) and returns their count.
int64_t mark_spikes(const Eigen::Ref<const RowMatrixXd>& V, const std::vector<std::vector<int32_t>>& ring,
                    const std::vector<double>& d, std::vector<double>& spacing, double factor,
                    std::vector<char>& spike) {
  if (spacing.empty()) return 0;
  const Eigen::Index n = Eigen::Index(ring.size());
  int64_t spikes = 0;
  std::nth_element(spacing.begin(), spacing.begin() + spacing.size() / 2, spacing.end());
  const double threshold = factor * spacing[spacing.size() / 2];
  // Candidates, worst first; each is measured again against its neighbours that are not spikes, so a
  // good vertex next to a spike (pulled up by it) is cleared once the spike is out.
  std::vector<int64_t> candidates;
  for (Eigen::Index i = 0; i < n; ++i)
    if (d[size_t(i)] > threshold) candidates.push_back(i);
  std::stable_sort(candidates.begin(), candidates.end(),
                   [&](int64_t a, int64_t b) { return d[size_t(a)] > d[size_t(b)]; });
  for (int64_t i : candidates) {
    Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
    int good = 0;
    for (int32_t j : ring[size_t(i)])
      if (!spike[size_t(j)]) {
        mean += V.row(j);
        ++good;
      }
    if (good == 0 || (V.row(i) - mean / good).norm() > threshold) {
      spike[size_t(i)] = 1;
      ++spikes;
    }
  }
  return spikes;
}

}  // namespace

CleanedMesh remove_spikes(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                          double factor) {
  validate_triangle_mesh(V, T, "remove_spikes");
  if (!(factor > 0)) throw InputError("remove_spikes: factor must be > 0");
  const Eigen::Index n = V.rows(), m = T.rows();
  const std::vector<std::vector<int32_t>> ring = vertex_rings(T, n);
  std::vector<double> d;
  std::vector<double> spacing = ring_offsets(V, ring, d);
  std::vector<char> spike(static_cast<size_t>(n), 0);
  const int64_t spikes = mark_spikes(V, ring, d, spacing, factor, spike);
  std::vector<char> keep(static_cast<size_t>(m), 1);
  for (Eigen::Index f = 0; f < m; ++f)
    for (int c = 0; c < 3; ++c)
      if (spike[size_t(T(f, c))]) keep[size_t(f)] = 0;
  CleanedMesh out = keep_faces(V, T, keep, true);
  out.count = spikes;
  return out;
}

std::vector<std::vector<int32_t>> boundary_loops(const Eigen::Ref<const TriangleIndices>& T, int64_t n_vertices) {
  const Eigen::Index m = T.rows();
  std::unordered_map<uint64_t, int32_t> undirected;  // min,max -> uses
  undirected.reserve(size_t(3 * m));
  for (Eigen::Index f = 0; f < m; ++f)
    for (int c = 0; c < 3; ++c) {
      const int32_t a = T(f, c), b = T(f, (c + 1) % 3);
      ++undirected[edge_key(std::min(a, b), std::max(a, b))];
    }
  // Outgoing boundary half-edges per vertex.
  std::vector<std::vector<int32_t>> next(static_cast<size_t>(n_vertices));
  int64_t n_boundary = 0;
  for (Eigen::Index f = 0; f < m; ++f)
    for (int c = 0; c < 3; ++c) {
      const int32_t a = T(f, c), b = T(f, (c + 1) % 3);
      if (a != b && undirected[edge_key(std::min(a, b), std::max(a, b))] == 1) {
        next[size_t(a)].push_back(b);
        ++n_boundary;
      }
    }
  std::vector<std::vector<int32_t>> loops;
  for (int64_t start = 0; start < n_vertices && n_boundary > 0; ++start) {
    while (!next[size_t(start)].empty()) {
      std::vector<int32_t> loop;
      int32_t v = int32_t(start);
      while (!next[size_t(v)].empty()) {
        loop.push_back(v);
        const int32_t w = next[size_t(v)].back();
        next[size_t(v)].pop_back();
        --n_boundary;
        v = w;
        if (v == start) break;
      }
      loops.push_back(std::move(loop));
    }
  }
  std::stable_sort(loops.begin(), loops.end(),
                   [](const std::vector<int32_t>& a, const std::vector<int32_t>& b) { return a.size() > b.size(); });
  return loops;
}

namespace {

// The mesh with the patches' new vertices and triangles appended; the maps send the new ones to -1.
CleanedMesh append_patches(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                           const std::vector<Eigen::RowVector3d>& new_vertices,
                           const std::vector<Eigen::RowVector3i>& new_triangles) {
  const Eigen::Index n = V.rows(), m = T.rows();
  CleanedMesh out;
  out.vertices.resize(n + Eigen::Index(new_vertices.size()), 3);
  out.vertices.topRows(n) = V;
  for (size_t i = 0; i < new_vertices.size(); ++i) out.vertices.row(n + Eigen::Index(i)) = new_vertices[i];
  out.triangles.resize(m + Eigen::Index(new_triangles.size()), 3);
  out.triangles.topRows(m) = T;
  for (size_t i = 0; i < new_triangles.size(); ++i) out.triangles.row(m + Eigen::Index(i)) = new_triangles[i];
  out.kept_vertex.resize(size_t(out.vertices.rows()), -1);
  std::iota(out.kept_vertex.begin(), out.kept_vertex.begin() + n, 0);
  out.kept_face.resize(size_t(out.triangles.rows()), -1);
  std::iota(out.kept_face.begin(), out.kept_face.begin() + m, 0);
  return out;
}

// The patch of one closed loop of e edges: one triangle for e = 3, else a fan around the loop's
// centroid (a new vertex, index n + its place in new_vertices).
void add_patch(const Eigen::Ref<const RowMatrixXd>& V, const std::vector<int32_t>& loop,
               std::vector<Eigen::RowVector3d>& new_vertices, std::vector<Eigen::RowVector3i>& new_triangles) {
  const int e = int(loop.size());
  const Eigen::Index n = V.rows();
  // The loop runs the way its triangles use its edges, so the patch uses them backwards.
  if (e == 3) {
    new_triangles.emplace_back(loop[2], loop[1], loop[0]);
    return;
  }
  Eigen::RowVector3d centroid = Eigen::RowVector3d::Zero();
  for (int32_t v : loop) centroid += V.row(v);
  const int c = int(n + Eigen::Index(new_vertices.size()));
  new_vertices.push_back(centroid / e);
  for (int i = 0; i < e; ++i) new_triangles.emplace_back(loop[size_t((i + 1) % e)], loop[size_t(i)], c);
}

}  // namespace

CleanedMesh fill_small_holes(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                             int max_edges) {
  validate_triangle_mesh(V, T, "fill_small_holes");
  if (max_edges < 3) throw InputError("fill_small_holes: max_edges must be >= 3");
  const Eigen::Index n = V.rows(), m = T.rows();
  const auto loops = boundary_loops(T, n);
  // Where orientations disagree a "loop" can be an open chain; only closed ones are filled.
  std::unordered_map<uint64_t, int32_t> directed;
  directed.reserve(size_t(3 * m));
  for (Eigen::Index f = 0; f < m; ++f)
    for (int c = 0; c < 3; ++c) ++directed[edge_key(T(f, c), T(f, (c + 1) % 3))];
  auto is_boundary = [&](int32_t a, int32_t b) {
    const auto ab = directed.find(edge_key(a, b));
    return ab != directed.end() && ab->second == 1 && directed.find(edge_key(b, a)) == directed.end();
  };
  std::vector<Eigen::RowVector3d> new_vertices;
  std::vector<Eigen::RowVector3i> new_triangles;
  int64_t filled = 0;
  for (size_t l = 1; l < loops.size(); ++l) {  // loops[0], the longest, is the outer boundary
    const auto& loop = loops[l];
    const int e = int(loop.size());
    if (e < 3 || e > max_edges) continue;
    bool closed = true;
    for (int i = 0; i < e && closed; ++i) closed = is_boundary(loop[size_t(i)], loop[size_t((i + 1) % e)]);
    if (!closed) continue;
    ++filled;
    add_patch(V, loop, new_vertices, new_triangles);
  }
  CleanedMesh out = append_patches(V, T, new_vertices, new_triangles);
  out.count = filled;
  return out;
}

namespace {

// new -> old maps of two steps in a row: first's, then second's (indices into the first's output).
std::vector<int64_t> chain(const std::vector<int64_t>& first, const std::vector<int64_t>& second) {
  std::vector<int64_t> out(second.size());
  for (size_t i = 0; i < second.size(); ++i) out[i] = second[i] < 0 ? -1 : first[size_t(second[i])];
  return out;
}

}  // namespace

MeshCleaning clean_mesh(const Eigen::Ref<const RowMatrixXd>& V, const Eigen::Ref<const TriangleIndices>& T,
                        const CleanMeshOptions& o) {
  validate_triangle_mesh(V, T, "clean_mesh");
  CleanedMesh cur;
  cur.vertices = V;
  cur.triangles = T;
  cur.kept_vertex.resize(size_t(V.rows()));
  std::iota(cur.kept_vertex.begin(), cur.kept_vertex.end(), 0);
  cur.kept_face.resize(size_t(T.rows()));
  std::iota(cur.kept_face.begin(), cur.kept_face.end(), 0);
  MeshCleaning out;
  auto step = [&](const char* name, auto&& run) {
    if (cur.triangles.rows() == 0)
      throw InputError(std::string("clean_mesh: no triangle is left before the step '") + name + "'");
    CleanedMesh next = run(cur);
    next.kept_vertex = chain(cur.kept_vertex, next.kept_vertex);
    next.kept_face = chain(cur.kept_face, next.kept_face);
    out.steps.push_back({name, next.count});
    cur = std::move(next);
  };
  if (o.degenerate)
    step("degenerate_faces", [&](const CleanedMesh& c) { return remove_degenerate_faces(c.vertices, c.triangles, o.relative_area); });
  if (o.spikes)
    step("spikes", [&](const CleanedMesh& c) { return remove_spikes(c.vertices, c.triangles, o.spike_factor); });
  if (o.components)
    step("small_components", [&](const CleanedMesh& c) {
      return remove_small_components(c.vertices, c.triangles, o.min_vertices, o.min_fraction);
    });
  if (o.holes)
    step("holes_filled", [&](const CleanedMesh& c) { return fill_small_holes(c.vertices, c.triangles, o.max_hole_edges); });
  out.vertex_map.assign(size_t(V.rows()), -1);
  for (size_t i = 0; i < cur.kept_vertex.size(); ++i)
    if (cur.kept_vertex[i] >= 0) out.vertex_map[size_t(cur.kept_vertex[i])] = int64_t(i);
  out.vertices = std::move(cur.vertices);
  out.triangles = std::move(cur.triangles);
  out.kept_vertex = std::move(cur.kept_vertex);
  out.kept_face = std::move(cur.kept_face);
  return out;
}

namespace {

// Marks the degenerate faces in keep (a repeated vertex, or an area, half the norm of Newell's vector,
// not above min_area) and returns their count; sorted: each face's vertex list, sorted.
int64_t mark_degenerate_faces(const MeshArrays& mesh, double min_area, std::vector<char>& keep,
                              std::vector<std::vector<int32_t>>& sorted) {
  const int64_t m = mesh.n_faces();
  const auto& idx = mesh.face_indices;
  const auto& off = mesh.face_offsets;
  int64_t degenerate = 0;
  for (int64_t f = 0; f < m; ++f) {
    auto& s = sorted[size_t(f)];
    s.assign(idx.begin() + off[f], idx.begin() + off[f + 1]);
    std::sort(s.begin(), s.end());
    bool bad = std::adjacent_find(s.begin(), s.end()) != s.end();
    if (!bad) {
      Eigen::Vector3d area_vector = Eigen::Vector3d::Zero();
      for (int32_t c = off[f]; c < off[f + 1]; ++c) {
        const int32_t next = c + 1 < off[f + 1] ? c + 1 : off[f];
        const Eigen::Vector3d a = mesh.V.row(idx[c]).transpose(), b = mesh.V.row(idx[next]).transpose();
        area_vector += a.cross(b);
      }
      bad = !(0.5 * area_vector.norm() > min_area);
    }
    if (bad) {
      keep[size_t(f)] = 0;
      ++degenerate;
    }
  }
  return degenerate;
}

// Duplicates: equal sorted vertex lists; the earliest kept face of each stays. Returns their count.
int64_t mark_duplicate_faces(const std::vector<std::vector<int32_t>>& sorted, std::vector<char>& keep) {
  const int64_t m = int64_t(sorted.size());
  int64_t duplicates = 0;
  std::vector<int64_t> order;
  for (int64_t f = 0; f < m; ++f)
    if (keep[size_t(f)]) order.push_back(f);
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return sorted[size_t(a)] < sorted[size_t(b)]; });
  for (size_t k = 1; k < order.size(); ++k)
    if (sorted[size_t(order[k])] == sorted[size_t(order[k - 1])]) {
      keep[size_t(order[k])] = 0;
      ++duplicates;
    }
  return duplicates;
}

// The vertices kept, in order, into kept_vertex, and each vertex's new index (-1: dropped). Only
// vertices that the removed faces alone used are dropped: a loose vertex of the file stays, so a clean
// mesh keeps its vertex count.
std::vector<int64_t> renumber_vertices(const MeshArrays& mesh, const std::vector<char>& keep, bool drop_unused_vertices,
                                       std::vector<int64_t>& kept_vertex) {
  const int64_t n = mesh.V.rows(), m = mesh.n_faces();
  const auto& idx = mesh.face_indices;
  const auto& off = mesh.face_offsets;
  std::vector<int64_t> new_index(static_cast<size_t>(n), 0);
  if (drop_unused_vertices) {
    std::vector<char> used_by_removed(static_cast<size_t>(n), 0), used_by_kept(static_cast<size_t>(n), 0);
    for (int64_t f = 0; f < m; ++f)
      for (int32_t c = off[f]; c < off[f + 1]; ++c) (keep[size_t(f)] ? used_by_kept : used_by_removed)[size_t(idx[c])] = 1;
    for (int64_t i = 0; i < n; ++i)
      if (used_by_removed[size_t(i)] && !used_by_kept[size_t(i)]) new_index[size_t(i)] = -1;
  }
  for (int64_t i = 0; i < n; ++i)
    if (new_index[size_t(i)] >= 0) {
      new_index[size_t(i)] = int64_t(kept_vertex.size());
      kept_vertex.push_back(i);
    }
  return new_index;
}

// The kept vertices (with their colours) and faces (renumbered, with their corners' uvs) into r; the
// kept faces' input indices into kept_face.
void copy_kept(const MeshArrays& mesh, const std::vector<char>& keep, const std::vector<int64_t>& new_index,
               const std::vector<int64_t>& kept_vertex, MeshArrays& r, std::vector<int64_t>& kept_face) {
  const int64_t m = mesh.n_faces();
  const auto& idx = mesh.face_indices;
  const auto& off = mesh.face_offsets;
  r.V.resize(Eigen::Index(kept_vertex.size()), 3);
  for (size_t j = 0; j < kept_vertex.size(); ++j) {
    r.V.row(Eigen::Index(j)) = mesh.V.row(kept_vertex[j]);
    if (!mesh.colors.empty())
      r.colors.insert(r.colors.end(), mesh.colors.begin() + 3 * kept_vertex[j], mesh.colors.begin() + 3 * kept_vertex[j] + 3);
  }
  r.face_offsets.push_back(0);
  for (int64_t f = 0; f < m; ++f) {
    if (!keep[size_t(f)]) continue;
    kept_face.push_back(f);
    for (int32_t c = off[f]; c < off[f + 1]; ++c) {
      r.face_indices.push_back(int32_t(new_index[size_t(idx[c])]));
      if (!mesh.uvs.empty()) r.uvs.insert(r.uvs.end(), {mesh.uvs[2 * size_t(c)], mesh.uvs[2 * size_t(c) + 1]});
    }
    r.face_offsets.push_back(int32_t(r.face_indices.size()));
  }
}

}  // namespace

FaceCleaning clean_faces(const MeshArrays& mesh, double relative_area, bool drop_unused_vertices) {
  validate_mesh(mesh, "clean_faces");
  if (!(relative_area >= 0)) throw InputError("clean_faces: relative_area must be >= 0");
  if (!mesh.colors.empty() && mesh.colors.size() != 3 * size_t(mesh.V.rows()))
    throw InputError("clean_faces: colours must be given for every vertex");
  const int64_t n = mesh.V.rows(), m = mesh.n_faces();
  const auto& idx = mesh.face_indices;
  const auto& off = mesh.face_offsets;
  FaceCleaning out;
  if (m == 0) {
    out.mesh = mesh;
    out.kept_vertex.resize(size_t(n));
    std::iota(out.kept_vertex.begin(), out.kept_vertex.end(), 0);
    return out;
  }
  // Degenerate: a repeated vertex, or an area (half the norm of Newell's vector) below the threshold.
  const double min_area = degenerate_area(
      mesh.V, m, [&](int64_t f) { return int(off[f + 1] - off[f]); },
      [&](int64_t f, int c) { return idx[size_t(off[f] + c)]; }, relative_area);
  std::vector<char> keep(static_cast<size_t>(m), 1);
  std::vector<std::vector<int32_t>> sorted(static_cast<size_t>(m));
  out.degenerate_faces = mark_degenerate_faces(mesh, min_area, keep, sorted);
  out.duplicate_faces = mark_duplicate_faces(sorted, keep);
  if (out.degenerate_faces + out.duplicate_faces == m)
    throw InputError("clean_faces: no face is left: " + std::to_string(out.degenerate_faces) + " degenerate and " +
                     std::to_string(out.duplicate_faces) + " duplicate faces of " + std::to_string(m));
  // The vertices kept, in order, and the faces renumbered onto them.
  const std::vector<int64_t> new_index = renumber_vertices(mesh, keep, drop_unused_vertices, out.kept_vertex);
  out.unused_vertices = n - int64_t(out.kept_vertex.size());
  copy_kept(mesh, keep, new_index, out.kept_vertex, out.mesh, out.kept_face);
  return out;
}

}  // namespace facetensor
