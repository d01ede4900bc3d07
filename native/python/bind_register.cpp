// register: nearest neighbours, closest points on a surface, Procrustes, rigid and non-rigid ICP and
// the morphable-model fit. Options are classes with the headers' defaults; results are classes.
#include <limits>

#include "arrays.h"
#include "facetensor/core/checks.h"
#include "facetensor/register/closest_point.h"
#include "facetensor/register/fit_morphable_model.h"
#include "facetensor/register/nearest_neighbours.h"
#include "facetensor/register/nonrigid_icp.h"
#include "facetensor/register/procrustes.h"
#include "facetensor/register/rigid_icp.h"

namespace facetensor::python {

std::pair<std::vector<int64_t>, RowMatrixXd> landmarks_from(const py::object& vertices, const py::object& points,
                                                            const std::string& where) {
  std::pair<std::vector<int64_t>, RowMatrixXd> out{{}, RowMatrixXd(0, 3)};
  if (vertices.is_none() != points.is_none())
    throw InputError(where + ": give both landmark_vertices and landmark_points, or neither");
  if (vertices.is_none()) return out;
  const auto ensured = CArray<int64_t>::ensure(vertices);
  if (!ensured || ensured.ndim() != 1) throw InputError(where + ": landmark_vertices must be a 1-D integer array");
  const CArray<int64_t> idx = aligned<int64_t>(ensured);
  out.first.assign(idx.data(), idx.data() + idx.size());
  const auto pts = points.cast<Array<double>>();
  if (pts.ndim() != 2) throw InputError(where + ": landmark_points must be an L x 3 array");
  out.second = matrix_view(pts, "landmark_points");
  return out;
}

namespace {

template <typename Options>
void bind_rules_fields(py::class_<Options>& c) {
  c.def_readwrite("reject_distance", &Options::reject_distance, "absolute, the data's units (inf: off)")
      .def_readwrite("reject_factor", &Options::reject_factor, "x the median pair distance (inf: off)")
      .def_readwrite("reject_angle_degrees", &Options::reject_angle_degrees, "between the normals (>= 180: off)")
      .def_readwrite("threads", &Options::threads, "0: all this process may use");
}

}  // namespace

void bind_register(py::module_& m) {
  py::class_<NearestNeighbours>(m, "NearestNeighbours",
                                "Exact k-nearest-neighbour search over an n x 3 point set (a kd-tree, built once).")
      .def(py::init([](const Array<double>& points) {
             const auto p = matrix_view(points, "points");
             py::gil_scoped_release nogil;
             return build_nearest_neighbours(p);
           }),
           py::arg("points"))
      .def_property_readonly("n_points", &NearestNeighbours::size)
      .def(
          "query",
          [](const NearestNeighbours& t, const Array<double>& points, int k, double max_distance, int threads) {
            const auto q = matrix_view(points, "points");
            Neighbours nn;
            {
              py::gil_scoped_release nogil;
              nn = nearest_neighbours(t, q, k, max_distance, threads);
            }
            const py::ssize_t r = nn.indices.rows(), c = nn.indices.cols();
            return py::make_tuple(give<int64_t>(std::move(nn.indices), {r, c}), give(std::move(nn.squared_distances)));
          },
          py::arg("points"), py::arg("k") = 1, py::arg("max_distance") = std::numeric_limits<double>::infinity(),
          py::arg("threads") = 0,
          "(indices q x k int64, squared distances q x k float64) of the k nearest points to each row, nearest "
          "first, ties by the smaller index; -1 and inf where fewer than k lie within max_distance. threads 0: "
          "all this process may use.")
      .def(
          "query_with_colour",
          [](const NearestNeighbours& t, const Array<double>& colours, const Array<double>& points,
             const Array<double>& point_colours, double colour_weight, int k, double max_distance, int threads) {
            const auto c = matrix_view(colours, "colours");
            const auto q = matrix_view(points, "points");
            const auto qc = matrix_view(point_colours, "point_colours");
            Neighbours nn;
            {
              py::gil_scoped_release nogil;
              nn = nearest_neighbours_with_colour(t, c, q, qc, colour_weight, k, max_distance, threads);
            }
            const py::ssize_t r = nn.indices.rows(), cols = nn.indices.cols();
            return py::make_tuple(give<int64_t>(std::move(nn.indices), {r, cols}),
                                  give(std::move(nn.squared_distances)));
          },
          py::arg("colours"), py::arg("points"), py::arg("point_colours"), py::arg("colour_weight"), py::arg("k") = 1,
          py::arg("max_distance") = std::numeric_limits<double>::infinity(), py::arg("threads") = 0,
          "As query, in the joint space |x - y|^2 + colour_weight^2 |c_x - c_y|^2: colours n x c for the tree's "
          "points, point_colours q x c for the queries; the squared distances returned are the joint ones.");

  m.def(
      "vertex_normals",
      [](const Array<double>& vertices, const Array<int>& triangles) {
        const auto v = matrix_view(vertices, "vertices");
        const auto t = triangle_view(triangles);
        RowMatrixXd N;
        {
          py::gil_scoped_release nogil;
          N = vertex_normals(v, t);
        }
        return give(std::move(N));
      },
      py::arg("vertices"), py::arg("triangles"),
      "Area-weighted unit vertex normals (n x 3; zero for a vertex on no triangle).");

  py::class_<ClosestPoints>(m, "ClosestPoints", "Surface.closest_points' result.")
      .def_readonly("points", &ClosestPoints::points, "q x 3, on the surface")
      .def_readonly("distances", &ClosestPoints::distances)
      .def_property_readonly("triangles", vector_property(&ClosestPoints::triangle), "the triangle of each point")
      .def_readonly("barycentric", &ClosestPoints::barycentric, "q x 3")
      .def_property_readonly("nearest_vertices", vector_property(&ClosestPoints::nearest_vertex));

  py::class_<SurfaceIndex>(m, "Surface",
                           "A triangle mesh prepared once for closest-point queries and non-rigid registration: "
                           "a kd-tree over its vertices, their triangles, boundary flags and normals.")
      .def(py::init([](const Array<double>& vertices, const Array<int>& triangles) {
             const auto v = vertex_view(vertices);
             const auto t = triangle_view(triangles);
             py::gil_scoped_release nogil;
             return build_surface_index(v, t);
           }),
           py::arg("vertices"), py::arg("triangles"))
      .def_property_readonly("n_vertices", [](const SurfaceIndex& s) { return s.vertices.rows(); })
      .def_property_readonly("n_triangles", [](const SurfaceIndex& s) { return s.triangles.rows(); })
      .def_property_readonly(
          "boundary", [](const SurfaceIndex& s) { return bool_array(s.boundary); }, "Per vertex: on an edge used by one triangle.")
      .def_readonly("normals", &SurfaceIndex::normals, "n x 3 area-weighted unit vertex normals")
      .def(
          "closest_points",
          [](const SurfaceIndex& s, const Array<double>& queries, int k, int threads) {
            const auto q = matrix_view(queries, "queries");
            if (q.cols() != 3) throw InputError("closest_points: the queries must be q x 3");
            py::gil_scoped_release nogil;
            require_finite(q, "the query points");
            return closest_points(s, q, k, threads);
          },
          py::arg("queries"), py::arg("k") = 3, py::arg("threads") = 0,
          "The closest surface points, searching the triangles around the k nearest vertices.");

  py::class_<ProcrustesFit>(m, "ProcrustesFit")
      .def_readonly("transform", &ProcrustesFit::transform, "s R src + t ~ dst")
      .def_readonly("rms", &ProcrustesFit::rms, "of the residuals");
  m.def(
      "procrustes",
      [](const Array<double>& src, const Array<double>& dst, bool with_scale) {
        return procrustes(matrix_view(src, "src"), matrix_view(dst, "dst"), with_scale);
      },
      py::arg("src"), py::arg("dst"), py::arg("with_scale") = true,
      "Similarity (or rigid) alignment s R src + t ~ dst of corresponding L x 3 points.");

  py::class_<CorrespondenceRules> rules(m, "CorrespondenceRules", "Which closest-point pairs a registration keeps.");
  rules.def(py::init<>())
      .def_readwrite("reject_boundary", &CorrespondenceRules::reject_boundary,
                     "drop pairs whose nearest scan vertex is on the scan's boundary")
      .def_readwrite("neighbours", &CorrespondenceRules::neighbours, "scan vertices whose triangles are searched");
  bind_rules_fields(rules);

  py::class_<RigidIcpOptions> rigid_options(m, "RigidIcpOptions");
  rigid_options.def(py::init<>())
      .def_readwrite("max_iterations", &RigidIcpOptions::max_iterations)
      .def_readwrite("tolerance", &RigidIcpOptions::tolerance, "x the source's RMS radius")
      .def_readwrite("with_scale", &RigidIcpOptions::with_scale);
  bind_rules_fields(rigid_options);

  py::class_<RigidIcp>(m, "RigidIcp", "rigid_icp's result.")
      .def_readonly("transform", &RigidIcp::transform, "s R source + t ~ target")
      .def_readonly("final_rms", &RigidIcp::final_rms, "point-to-plane RMS of the inliers at the end")
      .def_property_readonly("rms", vector_property(&RigidIcp::rms), "per iteration, before its step")
      .def_readonly("iterations", &RigidIcp::iterations)
      .def_readonly("converged", &RigidIcp::converged)
      .def_readonly("n_inliers", &RigidIcp::n_inliers)
      .def_property_readonly("inlier_mask", [](const RigidIcp& r) { return bool_array(r.inlier_mask); })
      .def_readonly("residuals", &RigidIcp::residuals, "n: distance to the nearest target point at the end");
  m.def(
      "rigid_icp",
      [](const Array<double>& source, const Array<double>& target, const Array<double>& target_normals,
         const py::object& source_normals, const Similarity& initial, const RigidIcpOptions& options) {
        const auto src = matrix_view(source, "source");
        const auto dst = matrix_view(target, "target");
        const auto nrm = matrix_view(target_normals, "target_normals");
        const Array<double> sn_array = source_normals.is_none()
                                           ? Array<double>{CArray<double>(std::vector<py::ssize_t>{0, 3})}
                                           : source_normals.cast<Array<double>>();
        const auto sn = matrix_view(sn_array, "source_normals");
        py::gil_scoped_release nogil;
        return rigid_icp(src, dst, nrm, sn, initial, options);
      },
      py::arg("source"), py::arg("target"), py::arg("target_normals"), py::arg("source_normals") = py::none(),
      py::arg_v("initial", Similarity(), "Similarity()"), py::arg_v("options", RigidIcpOptions(), "RigidIcpOptions()"),
      "Point-to-plane ICP of source (n x 3) onto target (m x 3, unit normals m x 3): s R source + t ~ target. "
      "Pairs farther than reject_distance, or than reject_factor x the median pair distance, or (with "
      "source_normals) whose normals differ by more than reject_angle_degrees, are left out.");

  py::class_<NonrigidStage>(m, "NonrigidStage", "One stage of the non-rigid ICP's schedule.")
      .def(py::init([](double stiffness, double landmark_weight, int max_iterations) {
             return NonrigidStage{stiffness, landmark_weight, max_iterations};
           }),
           py::arg("stiffness"), py::arg("landmark_weight"), py::arg("max_iterations"))
      .def_readwrite("stiffness", &NonrigidStage::stiffness)
      .def_readwrite("landmark_weight", &NonrigidStage::landmark_weight)
      .def_readwrite("max_iterations", &NonrigidStage::max_iterations);
  m.def("default_nonrigid_stages", &default_nonrigid_stages, "The default schedule, stiff to soft.");

  py::enum_<NonrigidSolver>(m, "NonrigidSolver")
      .value("direct", NonrigidSolver::Direct)
      .value("iterative", NonrigidSolver::Iterative);

  py::class_<NonrigidIcpOptions>(m, "NonrigidIcpOptions")
      .def(py::init<>())
      .def_readwrite("solver", &NonrigidIcpOptions::solver)
      .def_readwrite("cg_tolerance", &NonrigidIcpOptions::cg_tolerance)
      .def_readwrite("cg_max_iterations", &NonrigidIcpOptions::cg_max_iterations)
      .def_readwrite("stages", &NonrigidIcpOptions::stages, "list of NonrigidStage; empty: default_nonrigid_stages()")
      .def_readwrite("gamma", &NonrigidIcpOptions::gamma)
      .def_readwrite("tolerance", &NonrigidIcpOptions::tolerance, "x the mean template edge")
      .def_readwrite("refactor_fraction", &NonrigidIcpOptions::refactor_fraction)
      .def_readwrite("tangential_weight", &NonrigidIcpOptions::tangential_weight,
                     "0..1: the share of each target's sliding from the start (tangential) that is removed")
      .def_readwrite("colour_weight", &NonrigidIcpOptions::colour_weight,
                     "the data's units per unit colour (0: off): the correspondence search's joint distance "
                     "|x - y|^2 + colour_weight^2 |c_x - c_y|^2")
      .def_readwrite("template_colours", &NonrigidIcpOptions::template_colours, "n x c, in [0, 1]")
      .def_readwrite("scan_colours", &NonrigidIcpOptions::scan_colours, "the scan's vertices x c, in [0, 1]")
      .def_readwrite("rules", &NonrigidIcpOptions::rules);

  py::class_<NonrigidStageReport>(m, "NonrigidStageReport")
      .def_readonly("stiffness", &NonrigidStageReport::stiffness)
      .def_readonly("landmark_weight", &NonrigidStageReport::landmark_weight)
      .def_readonly("iterations", &NonrigidStageReport::iterations)
      .def_readonly("rms", &NonrigidStageReport::rms)
      .def_readonly("n_inliers", &NonrigidStageReport::n_inliers);

  py::class_<NonrigidIcp>(m, "NonrigidIcp", "nonrigid_icp's result.")
      .def_readonly("vertices", &NonrigidIcp::vertices, "n x 3, the deformed template")
      .def_readonly("residuals", &NonrigidIcp::residuals, "n: distance to the scan surface")
      .def_property_readonly("inlier_mask", [](const NonrigidIcp& r) { return bool_array(r.inlier_mask); })
      .def_readonly("closest", &NonrigidIcp::closest, "n x 3")
      .def_readonly("stages", &NonrigidIcp::stages, "a NonrigidStageReport per stage")
      .def_readonly("iterations", &NonrigidIcp::iterations)
      .def_readonly("factorisations", &NonrigidIcp::factorisations)
      .def_readonly("cg_iterations", &NonrigidIcp::cg_iterations)
      .def_readonly("landmark_rms", &NonrigidIcp::landmark_rms);
  m.def(
      "nonrigid_icp",
      [](const Array<double>& template_vertices, const Array<int>& template_triangles, const SurfaceIndex& scan,
         const py::object& landmark_vertices, const py::object& landmark_points, const NonrigidIcpOptions& options) {
        const auto v = vertex_view(template_vertices);
        const auto t = triangle_view(template_triangles);
        const auto [lv, lp] = landmarks_from(landmark_vertices, landmark_points, "nonrigid_icp");
        py::gil_scoped_release nogil;
        return nonrigid_icp(v, t, scan, lv, lp, options);
      },
      py::arg("template_vertices"), py::arg("template_triangles"), py::arg("scan"),
      py::arg("landmark_vertices") = py::none(), py::arg("landmark_points") = py::none(),
      py::arg_v("options", NonrigidIcpOptions(), "NonrigidIcpOptions()"),
      "Optimal-step non-rigid ICP (Amberg 2007) of a rigidly aligned template (n x 3, m x 3 triangles) onto "
      "a Surface.");

  py::class_<MorphableModelFitOptions>(m, "MorphableModelFitOptions")
      .def(py::init<>())
      .def_readwrite("iterations", &MorphableModelFitOptions::iterations)
      .def_readwrite("regularisation_start", &MorphableModelFitOptions::regularisation_start)
      .def_readwrite("regularisation_end", &MorphableModelFitOptions::regularisation_end)
      .def_readwrite("landmark_weight", &MorphableModelFitOptions::landmark_weight)
      .def_readwrite("with_scale", &MorphableModelFitOptions::with_scale)
      .def_readwrite("max_points", &MorphableModelFitOptions::max_points)
      .def_readwrite("rules", &MorphableModelFitOptions::rules);

  py::class_<MorphableModelFit>(m, "MorphableModelFit", "fit_morphable_model's result.")
      .def_readonly("coefficients", &MorphableModelFit::coefficients)
      .def_readonly("pose", &MorphableModelFit::pose, "model frame -> scan frame")
      .def_readonly("model_vertices", &MorphableModelFit::model_vertices, "n x 3, model frame")
      .def_readonly("vertices", &MorphableModelFit::vertices, "n x 3, scan frame")
      .def_property_readonly("rms", vector_property(&MorphableModelFit::rms), "per iteration")
      .def_readonly("iterations", &MorphableModelFit::iterations);
  m.def(
      "fit_morphable_model",
      [](const Array<double>& mean, const Array<float>& basis, const Array<double>& sd, const Array<int>& triangles,
         const SurfaceIndex& scan, const py::object& landmark_vertices, const py::object& landmark_points,
         const Similarity& initial, const MorphableModelFitOptions& options) {
        const auto v = vertex_view(mean);
        const auto t = triangle_view(triangles);
        const auto B = matrix_view(basis, "basis");
        if (sd.ndim() != 1) throw InputError("fit_morphable_model: sd must be 1-D");
        const auto s = vector_view(sd, "sd");
        const auto [lv, lp] = landmarks_from(landmark_vertices, landmark_points, "fit_morphable_model");
        py::gil_scoped_release nogil;
        return fit_morphable_model(v, B, s, t, scan, lv, lp, initial, options);
      },
      py::arg("mean"), py::arg("basis"), py::arg("sd"), py::arg("triangles"), py::arg("scan"),
      py::arg("landmark_vertices") = py::none(), py::arg("landmark_points") = py::none(),
      py::arg_v("initial", Similarity(), "Similarity()"), py::arg_v("options", MorphableModelFitOptions(), "MorphableModelFitOptions()"),
      "Model-based ICP: a similarity pose and coefficients c (prior sd per shape) so that s R (mean + basis^T c) "
      "+ t fits the Surface (basis: k x 3n float32).");
}

}  // namespace facetensor::python
