// synthesise/surface_binding: the seam regions of an opening, a point's side at a seam, and the
// binding's steps on their own (rings, distance along the mesh, the side rule, the vote, still pieces).
#include <doctest/doctest.h>

#include <vector>

#include "facetensor/core/errors.h"
#include "facetensor/register/closest_point.h"
#include "facetensor/synthesise/surface_binding.h"

using namespace facetensor;

namespace {

// A flat sheet (z = 0, facing +z) of (nx + 1) x (2 ny + 1) vertices, unit spacing, x in 0..nx,
// y in -ny..ny, with a slit along y = 0 between x = 1 and x = nx - 1: the row's vertices there are
// doubled, the upper triangles using one copy and the lower the other, so the slit is an opening
// (a boundary loop) whose two lips touch in space but share no edge.
struct Slit {
  RowMatrixXd V;
  TriangleIndices T;
  std::vector<int32_t> upper_rim, lower_rim;  // the doubled vertices of each side
  int32_t corner_a = -1, corner_b = -1;
};

Slit slit_sheet(int nx, int ny) {
  Slit s;
  const int rows = 2 * ny + 1, n = (nx + 1) * rows;
  auto id = [&](int i, int j) { return int32_t(j * (nx + 1) + i); };  // j = y + ny
  std::vector<Eigen::RowVector3d> points(static_cast<size_t>(n));
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i <= nx; ++i) points[size_t(id(i, j))] = {double(i), double(j - ny), 0.0};
  std::vector<int32_t> lower_copy(size_t(nx + 1), -1);
  for (int i = 2; i <= nx - 2; ++i) {  // the slit's inner row: a second copy for the lower side
    lower_copy[size_t(i)] = int32_t(points.size());
    points.push_back(points[size_t(id(i, ny))]);
    s.upper_rim.push_back(id(i, ny));
    s.lower_rim.push_back(lower_copy[size_t(i)]);
  }
  s.corner_a = id(1, ny);
  s.corner_b = id(nx - 1, ny);
  std::vector<Eigen::RowVector3i> tris;
  for (int j = 0; j + 1 < rows; ++j)
    for (int i = 0; i < nx; ++i) {
      int32_t a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      if (j + 1 == ny) {  // the row below the slit uses the lower copies on its top edge
        if (lower_copy[size_t(i + 1)] >= 0) c = lower_copy[size_t(i + 1)];
        if (lower_copy[size_t(i)] >= 0) d = lower_copy[size_t(i)];
      }
      tris.push_back({a, b, c});
      tris.push_back({a, c, d});
    }
  s.V.resize(Eigen::Index(points.size()), 3);
  for (size_t k = 0; k < points.size(); ++k) s.V.row(Eigen::Index(k)) = points[k];
  s.T.resize(Eigen::Index(tris.size()), 3);
  for (size_t k = 0; k < tris.size(); ++k) s.T.row(Eigen::Index(k)) = tris[k];
  return s;
}

}  // namespace

TEST_CASE("seam_regions: an opening's sides are reached along the surface, never across the opening") {
  const Slit s = slit_sheet(12, 4);
  const int32_t hint = s.upper_rim[s.upper_rim.size() / 2];
  const std::vector<SeamOpening> openings{{s.corner_a, s.corner_b, hint, 1, 2, 2.5}};
  const std::vector<int32_t> label = seam_regions(s.V, s.T, openings, 0.1);
  // the two copies of each slit vertex lie at the same point and take opposite sides
  for (size_t k = 1; k + 1 < s.upper_rim.size(); ++k) {
    CHECK(label[size_t(s.upper_rim[k])] == 1);
    CHECK(label[size_t(s.lower_rim[k])] == 2);
  }
  int n_upper = 0, n_lower = 0;
  for (Eigen::Index v = 0; v < s.V.rows(); ++v) {
    const double x = s.V(v, 0), y = s.V(v, 1);
    if (y >= 3.0 || y <= -3.0 || x <= 0.0 || x >= 12.0) CHECK(label[size_t(v)] == 0);  // beyond reach
    if (label[size_t(v)] == 1) {
      CHECK(y >= 0);
      ++n_upper;
    }
    if (label[size_t(v)] == 2) {
      CHECK(y <= 0);
      ++n_lower;
    }
  }
  CHECK(n_upper == n_lower);  // the sheet is symmetric about the slit
  CHECK(n_upper > 2 * int(s.upper_rim.size()));
  for (Eigen::Index f = 0; f < s.T.rows(); ++f) {  // no triangle has corners on both sides
    bool up = false, down = false;
    for (int c = 0; c < 3; ++c) {
      up = up || label[size_t(s.T(f, c))] == 1;
      down = down || label[size_t(s.T(f, c))] == 2;
    }
    CHECK_FALSE((up && down));
  }
  // the hint decides which rim is upper
  const std::vector<SeamOpening> swapped{{s.corner_a, s.corner_b, s.lower_rim[s.lower_rim.size() / 2], 1, 2, 2.5}};
  const std::vector<int32_t> other = seam_regions(s.V, s.T, swapped, 0.1);
  CHECK(other[size_t(s.upper_rim[2])] == 2);
  CHECK(other[size_t(s.lower_rim[2])] == 1);

  CHECK_THROWS_AS(seam_regions(s.V, s.T, {{s.corner_a, s.corner_b, hint, 1, 1, 2.5}}), InputError);
  CHECK_THROWS_AS(seam_regions(s.V, s.T, {{s.corner_a, s.corner_b, hint, 1, 2, 0.0}}), InputError);
  CHECK_THROWS_AS(seam_regions(s.V, s.T, {{s.corner_a, s.corner_a, hint, 1, 2, 2.5}}), InputError);
  CHECK_THROWS_AS(seam_regions(s.V, s.T, {{s.corner_a, s.corner_b, -1, 1, 2, 2.5}}), InputError);
  // corners far from any opening (two inner vertices 2 from the slit and from the outer rim)
  const int32_t inner_a = int32_t(6 * 13 + 3), inner_b = int32_t(6 * 13 + 9);
  CHECK_THROWS_AS(seam_regions(s.V, s.T, {{inner_a, inner_b, hint, 1, 2, 0.5}}), InputError);
}

TEST_CASE("bind_to_surface: a point's side is its nearest triangle's, whatever the normals say") {
  // Two lips of one opening: the upper a sheet facing +z (y in 0..2), the lower beside it facing
  // -z (wound the other way, as an inner lip surface folding under), sharing no vertex.
  RowMatrixXd V(12, 3);
  TriangleIndices T(8, 3);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j) {
      V.row(2 * i + j) << double(i), double(j) * 2.0, 0.0;        // upper: y 0, 2
      V.row(6 + 2 * i + j) << double(i), -double(j) * 2.0, 0.0;   // lower: y 0, -2
    }
  for (int i = 0; i < 2; ++i) {
    T.row(2 * i) << 2 * i, 2 * i + 2, 2 * i + 3;  // upper, counter-clockwise seen from +z
    T.row(2 * i + 1) << 2 * i, 2 * i + 3, 2 * i + 1;
    T.row(4 + 2 * i) << 6 + 2 * i, 6 + 2 * i + 2, 6 + 2 * i + 3;  // lower, clockwise seen from +z
    T.row(4 + 2 * i + 1) << 6 + 2 * i, 6 + 2 * i + 3, 6 + 2 * i + 1;
  }
  const SurfaceIndex surface = build_surface_index(V, T);
  std::vector<int32_t> region(12, 0);
  for (int v = 0; v < 6; ++v) region[size_t(v)] = 1, region[size_t(6 + v)] = 2;
  const std::vector<int32_t> opposite{-1, 2, 1};
  // The user's points: a small patch just over the upper lip near the opening, wound so its
  // normal is -z (like the lower lip's), 0.05 above the upper lip and 0.1 from the lower one.
  RowMatrixXd P(3, 3);
  P << 0.9, 0.1, 0.05, 1.1, 0.1, 0.05, 1.0, 0.3, 0.05;
  TriangleIndices PT(1, 3);
  PT << 0, 2, 1;  // clockwise seen from +z: normal -z
  const SurfaceBinding b = bind_to_surface(surface, P, PT, region, opposite);
  for (Eigen::Index r = 0; r < P.rows(); ++r) {
    CHECK(b.region[size_t(r)] == 1);
    for (int c = 0; c < 3; ++c) CHECK(region[size_t(T(b.triangle[size_t(r)], c))] == 1);  // bound to the upper lip
    CHECK(b.distance(r) == doctest::Approx(0.05));
    CHECK_FALSE(b.normal_compatible[size_t(r)]);  // the normal rule would have taken the lower lip
  }
  CHECK(b.n_region_constrained == 3);
}

TEST_CASE("bind_to_surface: where the lips are pressed together, a mesh that keeps them apart tells the side") {
  // The surface: a sheet with a slit whose lips touch in space (labels from seam_regions). The user's
  // mesh: the same sheet, its upper lip's rim moved 0.01 across, so that the fit's nearest triangle is
  // the lower lip's there (a registration error at pressed lips).
  const Slit s = slit_sheet(12, 4);
  const std::vector<int32_t> label =
      seam_regions(s.V, s.T, {{s.corner_a, s.corner_b, s.upper_rim[s.upper_rim.size() / 2], 1, 2, 2.5}}, 0.1);
  const SurfaceIndex surface = build_surface_index(s.V, s.T);
  const std::vector<int32_t> opposite{-1, 2, 1};
  std::vector<int32_t> moved;  // the upper rim vertices with a side (not at the corners)
  for (int32_t v : s.upper_rim)
    if (label[size_t(v)] == 1) moved.push_back(v);
  REQUIRE(moved.size() >= 4);
  RowMatrixXd P = s.V;
  for (int32_t v : moved) P(v, 1) = -0.01;
  SurfaceBindingOptions o;
  o.trust_distance = 0.05;
  o.contact_distance = 0.05;
  o.side_reach = 3.0;  // around the slit's corner is farther than this: the lower lip is out of reach

  SurfaceBindingOptions off = o;
  off.side_reach = 0;
  const SurfaceBinding fit_only = bind_to_surface(surface, P, s.T, label, opposite, off);
  for (int32_t v : moved) CHECK(fit_only.region[size_t(v)] == 2);  // the fit alone flips them
  CHECK(fit_only.n_side_from_mesh == 0);

  const SurfaceBinding b = bind_to_surface(surface, P, s.T, label, opposite, o);
  Eigen::Index fit_wrong = 0;  // the moved points, and the lower rim's (where the lips touch, a tie)
  for (size_t k = 0; k < s.upper_rim.size(); ++k)
    for (int32_t v : {s.upper_rim[k], s.lower_rim[k]}) {
      if (label[size_t(v)] == 0) continue;  // at a corner: no side
      fit_wrong += fit_only.region[size_t(v)] != label[size_t(v)];
      CHECK(b.region[size_t(v)] == label[size_t(v)]);
      for (int c = 0; c < 3; ++c) CHECK(label[size_t(s.T(b.triangle[size_t(v)], c))] != opposite[size_t(label[size_t(v)])]);
    }
  CHECK(fit_wrong >= Eigen::Index(moved.size()));
  CHECK(b.n_side_from_mesh == fit_wrong);
  CHECK(b.n_ambiguous >= Eigen::Index(2 * moved.size()));

  // A mesh that joins the lips (the slit closed: the upper rim's triangles use the lower copies too)
  // gives no such evidence: the moved points have edges to the lower lip, and the fit's side stays.
  TriangleIndices joined = s.T;
  for (Eigen::Index f = 0; f < joined.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      for (size_t k = 0; k < s.upper_rim.size(); ++k)
        if (joined(f, c) == s.lower_rim[k]) joined(f, c) = s.upper_rim[k];
  const SurfaceBinding j = bind_to_surface(surface, P, joined, label, opposite, o);
  for (int32_t v : moved) CHECK(j.region[size_t(v)] == 2);
  CHECK(j.n_side_from_mesh == 0);

  o.contact_distance = -1;
  CHECK_THROWS_AS(bind_to_surface(surface, P, s.T, label, opposite, o), InputError);
}

// The steps of bind_to_surface on their own.

namespace {

// A strip of n points along x (unit spacing) with triangles between two rows: row 0 at y = 0
// (points 0..n-1), row 1 at y = 1 (points n..2n-1).
struct Strip {
  RowMatrixXd P;
  TriangleIndices T;
};

Strip strip(int n) {
  Strip s;
  s.P.resize(2 * n, 3);
  for (int i = 0; i < n; ++i) {
    s.P.row(i) << double(i), 0.0, 0.0;
    s.P.row(n + i) << double(i), 1.0, 0.0;
  }
  s.T.resize(2 * (n - 1), 3);
  for (int i = 0; i + 1 < n; ++i) {
    s.T.row(2 * i) << i, i + 1, n + i + 1;
    s.T.row(2 * i + 1) << i, n + i + 1, n + i;
  }
  return s;
}

}  // namespace

TEST_CASE("mesh_rings: each vertex's neighbours once, ascending") {
  TriangleIndices T(2, 3);
  T << 0, 1, 2, 2, 1, 3;
  const MeshRings r = mesh_rings(T, 5);  // vertex 4: in no triangle
  CHECK(r.offsets == std::vector<int32_t>{0, 2, 5, 8, 10, 10});
  CHECK(r.neighbours == std::vector<int32_t>{1, 2, 0, 2, 3, 0, 1, 3, 1, 2});
}

TEST_CASE("distance_along_mesh: Dijkstra along the edges from the sources, within reach") {
  const Strip s = strip(6);
  const MeshRings rings = mesh_rings(s.T, s.P.rows());
  std::vector<char> source(size_t(s.P.rows()), 0);
  source[0] = 1;
  const std::vector<double> d = distance_along_mesh(s.P, rings, source, 3.5);
  CHECK(d[0] == 0);
  CHECK(d[3] == doctest::Approx(3.0));
  CHECK(d[6] == doctest::Approx(1.0));                // straight up
  CHECK(d[7] == doctest::Approx(std::sqrt(2.0)));     // the diagonal edge 0-7
  CHECK(std::isinf(d[5]));                            // 5 along: beyond reach
  CHECK(std::isinf(distance_along_mesh(s.P, rings, std::vector<char>(source.size(), 0), 10)[3]));
}

TEST_CASE("side_from_mesh: an ambiguous point takes the other side only where its mesh keeps the sides apart") {
  // Row 0 is side 1, row 1 side 2 (opposite each other). Point 2 (row 0) was put on side 2 by the
  // fit and is ambiguous.
  const Strip s = strip(8);
  const Eigen::Index q = s.P.rows();
  const std::vector<int32_t> opposite{-1, 2, 1};
  std::vector<int32_t> region(static_cast<size_t>(q));
  for (Eigen::Index r = 0; r < q; ++r) region[size_t(r)] = r < 8 ? 1 : 2;
  std::vector<char> ambiguous(size_t(q), 0);
  region[2] = 2;
  ambiguous[2] = 1;

  // Its own mesh joins it to clear points of side 2 (row 1 above it): the fit's side stays.
  {
    std::vector<int32_t> r = region;
    CHECK(side_from_mesh(s.P, mesh_rings(s.T, q), ambiguous, opposite, 10.0, r) == 0);
    CHECK(r == region);
  }
  // A mesh with no edges from it to side 2, and side 1's clear points next to it: side 1.
  TriangleIndices T(2, 3);
  T << 1, 2, 3, 2, 3, 4;  // row 0 only, around point 2
  {
    std::vector<int32_t> r = region;
    const MeshRings rings = mesh_rings(T, q);
    CHECK(side_from_mesh(s.P, rings, ambiguous, opposite, 10.0, r) == 1);
    CHECK(r[2] == 1);
    // Side 1's clear points out of reach: no evidence, the fit's side stays.
    r = region;
    CHECK(side_from_mesh(s.P, rings, ambiguous, opposite, 0.5, r) == 0);
    CHECK(r[2] == 2);
  }
}

TEST_CASE("vote_regions: an untrusted point takes a clear majority of its ring, a trusted one keeps its label") {
  const Strip s = strip(4);
  const Eigen::Index q = s.P.rows();
  const MeshRings rings = mesh_rings(s.T, q);
  std::vector<int32_t> region(size_t(q), 1);
  region[1] = 2;  // one point of side 2 among side 1
  std::vector<char> trusted(size_t(q), 0);
  std::vector<int32_t> r = region;
  vote_regions(rings, trusted, 3, 1, r);
  CHECK(r[1] == 1);
  trusted[1] = 1;
  r = region;
  vote_regions(rings, trusted, 3, 1, r);
  CHECK(r[1] == 2);
  // unlabelled points do not vote, and no rounds change nothing
  r.assign(size_t(q), 0);
  r[0] = 2;
  vote_regions(rings, std::vector<char>(size_t(q), 0), 3, 2, r);
  CHECK(r[1] == 2);
  std::vector<int32_t> same = region;
  vote_regions(rings, std::vector<char>(size_t(q), 0), 3, 0, same);
  CHECK(same == region);
}

TEST_CASE("still_pieces: a piece with too few points near the surface stays still as a whole") {
  TriangleIndices T(2, 3);
  T << 0, 1, 2, 3, 4, 5;  // two pieces
  Eigen::VectorXd distance(6), weight = Eigen::VectorXd::Ones(6);
  distance << 0.1, 0.1, 5, 5, 5, 0.1;
  CHECK(still_pieces(T, distance, 1.0, 0.5, weight) == 1);
  CHECK(weight(0) == 1);
  CHECK(weight(2) == 1);  // far, but its piece is mostly near
  CHECK(weight(3) == 0);
  CHECK(weight(5) == 0);  // near, but its piece is mostly far
}
