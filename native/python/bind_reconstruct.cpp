// reconstruct: from a photo's 2D landmarks to a face: cameras (camera.h) and the shape fit
// (fit_face.h). Options are classes with the headers' defaults; results are classes.
#include "arrays.h"
#include "facetensor/core/checks.h"
#include "facetensor/reconstruct/camera.h"
#include "facetensor/reconstruct/fit_face.h"

namespace facetensor::python {

namespace {

std::vector<int64_t> index_list(const py::object& a, const char* what) {
  const auto ensured = CArray<int64_t>::ensure(a);
  if (!ensured || ensured.ndim() != 1) throw InputError(std::string(what) + " must be a 1-D integer array");
  const CArray<int64_t> idx = aligned<int64_t>(ensured);
  return {idx.data(), idx.data() + idx.size()};
}

Eigen::Map<const RowMatrixXf> basis_view(const Array<float>& a, const char* what) {
  if (a.ndim() == 3) return {a.data(), a.shape(0), a.shape(1) * a.shape(2)};  // k x n x 3, as the ICT model holds it
  return matrix_view(a, what);
}

}  // namespace

void bind_reconstruct(py::module_& m) {
  py::class_<Camera>(m, "Camera",
                     "The reconstruction's camera (camera.h); x right, y down, R's rows: the camera's right, down, "
                     "forward axes.\n"
                     "scaled orthographic: (u, v) = s R[:2] X + t[:2];\n"
                     "perspective: (u, v) = focal (R X + t)[:2] / (R X + t)[2] + principal_point.")
      .def(py::init([](const Eigen::Matrix3d& R, double s, const Eigen::VectorXd& t, bool perspective, double focal,
                       const Eigen::Vector2d& principal_point) {
             if (t.size() != 2 && t.size() != 3)
               throw InputError("Camera: t must have 2 (scaled orthographic) or 3 entries");
             Camera c;
             c.perspective = perspective;
             c.R = R;
             c.s = s;
             c.t.head(t.size()) = t;
             c.focal = focal;
             c.principal_point = principal_point;
             check_camera(c);
             return c;
           }),
           py::arg("R") = Eigen::Matrix3d::Identity(), py::arg("s") = 1.0,
           py::arg("t") = Eigen::VectorXd(Eigen::VectorXd::Zero(3)), py::arg("perspective") = false,
           py::arg("focal") = 0.0, py::arg("principal_point") = Eigen::Vector2d::Zero())
      .def_readwrite("perspective", &Camera::perspective)
      .def_readwrite("R", &Camera::R)
      .def_readwrite("s", &Camera::s, "scaled orthographic: pixels per model unit")
      .def_property(
          "t",
          [](const Camera& c) -> Eigen::VectorXd {
            if (c.perspective) return c.t;
            return c.t.head<2>();
          },
          [](Camera& c, const Eigen::VectorXd& t) {
            if (t.size() != 2 && t.size() != 3) throw InputError("Camera: t must have 2 (scaled orthographic) or 3 entries");
            c.t.setZero();
            c.t.head(t.size()) = t;
          },
          "scaled orthographic: 2 entries, pixels; perspective: 3, model units")
      .def_readwrite("focal", &Camera::focal, "perspective: pixels")
      .def_readwrite("principal_point", &Camera::principal_point, "perspective: pixels")
      .def("project", [](const Camera& c, const Array<double>& X) {
        return give(project(c, vertex_view(X, "points")));
      }, py::arg("points"), "n x 3 model points -> n x 2 pixels");

  m.def("fit_scaled_orthographic", [](const Array<double>& points, const Array<double>& model) {
    return fit_scaled_orthographic(matrix_view(points, "points"), matrix_view(model, "model"));
  }, py::arg("points"), py::arg("model"),
        "The scaled-orthographic camera of L >= 4 pairs (L x 2 pixels, L x 3 model points): linear least squares, "
        "projected to the nearest scaled rotation.");
  py::class_<PerspectiveRefinementOptions>(m, "PerspectiveRefinementOptions")
      .def(py::init<>())
      .def_readwrite("iterations", &PerspectiveRefinementOptions::iterations)
      .def_readwrite("tolerance", &PerspectiveRefinementOptions::tolerance);
  m.def("refine_perspective", [](const Array<double>& points, const Array<double>& model,
                                 const Camera& initial, double focal, const Eigen::Vector2d& c,
                                 const PerspectiveRefinementOptions& options) {
    double rms = 0;
    Camera cam = refine_perspective(matrix_view(points, "points"), matrix_view(model, "model"), initial,
                                               focal, c, options, &rms);
    return py::make_tuple(cam, rms);
  }, py::arg("points"), py::arg("model"), py::arg("initial"), py::arg("focal"), py::arg("principal_point"),
        py::arg_v("options", PerspectiveRefinementOptions(), "PerspectiveRefinementOptions()"),
        "(perspective Camera, rms pixels): Gauss-Newton on rotation and translation from a scaled-orthographic start.");
  m.def("default_focal_length", &default_focal_length, py::arg("width"), py::arg("height"),
        "Pixels: a 50 mm lens on a 36 mm film side along the image's longer side.");
  m.def("focal_length_from_35mm", &focal_length_from_35mm, py::arg("focal_35mm"), py::arg("width"), py::arg("height"),
        "Pixels, from EXIF's FocalLengthIn35mmFilm.");
  m.def("head_angles", &head_angles, py::arg("R"), "(yaw, pitch, roll) degrees of a camera rotation.");

  py::class_<ContourOptions>(m, "ContourOptions")
      .def(py::init<>())
      .def_readwrite("half_width", &ContourOptions::half_width, "model units")
      .def_readwrite("radius", &ContourOptions::radius, "model units")
      .def_readwrite("inward", &ContourOptions::inward, "model units")
      .def_readwrite("max_vertex", &ContourOptions::max_vertex)
      .def_readwrite("grazing_cosine", &ContourOptions::grazing_cosine);
  py::class_<LandmarkContour>(m, "LandmarkContour", "The sliding landmarks' candidate rows.")
      .def(py::init<>())
      .def_readonly("candidates", &LandmarkContour::candidates, "per landmark, its candidate vertices (empty: fixed)")
      .def_readonly("normals", &LandmarkContour::normals, "per landmark, its candidates' unit normals on the mean")
      .def_readonly("outward", &LandmarkContour::outward, "L x 3")
      .def_readwrite("grazing_cosine", &LandmarkContour::grazing_cosine);
  m.def("landmark_contour", [](const Array<double>& mean, const Array<int>& triangles, const py::object& vertices,
                               const std::vector<bool>& sliding, const ContourOptions& options) {
    const auto v = index_list(vertices, "landmark_vertices");
    const auto M = vertex_view(mean, "mean");
    const auto T = triangle_view(triangles);
    py::gil_scoped_release nogil;
    return landmark_contour(M, T, v, sliding, options);
  }, py::arg("mean"), py::arg("triangles"), py::arg("landmark_vertices"), py::arg("sliding"),
        py::arg_v("options", ContourOptions(), "ContourOptions()"),
        "The candidate rows of the sliding landmarks (the jaw outline) on the mean shape.");

  py::class_<FaceFitOptions>(m, "FaceFitOptions")
      .def(py::init<>())
      .def_readwrite("iterations", &FaceFitOptions::iterations)
      .def_readwrite("identity_regularisation", &FaceFitOptions::identity_regularisation, "model units squared")
      .def_readwrite("expression_regularisation", &FaceFitOptions::expression_regularisation, "model units squared")
      .def_readwrite("n_identity", &FaceFitOptions::n_identity, "-1: all")
      .def_readwrite("fit_identity", &FaceFitOptions::fit_identity)
      .def_readwrite("fit_expression", &FaceFitOptions::fit_expression)
      .def_readwrite("contour_weight", &FaceFitOptions::contour_weight)
      .def_readwrite("perspective", &FaceFitOptions::perspective)
      .def_readwrite("focal", &FaceFitOptions::focal, "pixels")
      .def_readwrite("principal_point", &FaceFitOptions::principal_point, "pixels")
      .def_readwrite("compose", &FaceFitOptions::compose, "fill FaceFit.vertices");
  py::class_<FaceFit>(m, "FaceFit", "fit_face's result.")
      .def_readonly("identity", &FaceFit::identity)
      .def_readonly("expression", &FaceFit::expression, "in [0, 1]")
      .def_readonly("camera", &FaceFit::camera, "the fit's: perspective when options.perspective")
      .def_readonly("orthographic", &FaceFit::orthographic, "the scaled-orthographic camera (the perspective one's start)")
      .def_property_readonly("landmark_vertices", vector_property(&FaceFit::landmark_vertices), "after sliding")
      .def_readonly("landmark_model_points", &FaceFit::landmark_model_points, "L x 3, model frame")
      .def_readonly("projected", &FaceFit::projected, "L x 2 pixels")
      .def_readonly("residuals", &FaceFit::residuals, "L pixels")
      .def_property_readonly("rms", vector_property(&FaceFit::rms), "per iteration, pixels")
      .def_readonly("vertices", &FaceFit::vertices, "n x 3, model frame")
      .def_readonly("iterations", &FaceFit::iterations);
  m.def("fit_face", [](const Array<double>& points, const py::object& landmark_vertices, const Array<double>& mean,
                       const Array<float>& identity, const Array<float>& expression, const LandmarkContour& contour,
                       const FaceFitOptions& options) {
    const auto p = matrix_view(points, "points");
    const auto v = index_list(landmark_vertices, "landmark_vertices");
    const auto M = vertex_view(mean, "mean");
    const auto I = basis_view(identity, "identity");
    const auto E = basis_view(expression, "expression");
    py::gil_scoped_release nogil;
    return fit_face(p, v, contour, M, I, E, options);
  }, py::arg("points"), py::arg("landmark_vertices"), py::arg("mean"), py::arg("identity"), py::arg("expression"),
        py::arg_v("contour", LandmarkContour(), "LandmarkContour()"), py::arg_v("options", FaceFitOptions(), "FaceFitOptions()"),
        "Camera, identity and expression coefficients from L x 2 landmark pixels (see fit_face.h). identity and "
        "expression: k x n x 3 (or k x 3n) float32 displacements, read in place.");
  m.def("box_quadratic", [](const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                            const Eigen::VectorXd& upper, const py::object& start) {
    int iterations = 0;
    const Eigen::VectorXd x0 = start.is_none() ? Eigen::VectorXd(Eigen::VectorXd::Zero(g.size())) : start.cast<Eigen::VectorXd>();
    Eigen::VectorXd x = box_quadratic(H, g, lower, upper, x0, &iterations);
    return py::make_tuple(x, iterations);
  }, py::arg("H"), py::arg("g"), py::arg("lower"), py::arg("upper"), py::arg("start") = py::none(),
        "(x, active-set steps): min 1/2 x^T H x - g^T x within lower <= x <= upper (H positive definite).");
  m.def("compose_face", [](const Array<double>& mean, const Array<float>& identity, const Array<float>& expression,
                           const Eigen::VectorXd& c, const Eigen::VectorXd& e) {
    const auto M = vertex_view(mean, "mean");
    const auto I = basis_view(identity, "identity");
    const auto E = basis_view(expression, "expression");
    py::gil_scoped_release nogil;
    return compose_face(M, I, E, c, e);
  }, py::arg("mean"), py::arg("identity"), py::arg("expression"), py::arg("c"), py::arg("e"),
        "mean + identity^T c + expression^T e (n x 3).");
}

}  // namespace facetensor::python
