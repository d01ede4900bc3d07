// synthesise/surface_binding: the seam regions of an opening, and a point's side at a seam.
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
