// reconstruct/: the camera and its fits, fit_face's steps and the whole fit, the texture bake, SH
// lighting and the image reader, on small synthetic inputs whose answer is known.
#include <doctest/doctest.h>

#include <unistd.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "facetensor/core/errors.h"
#include "facetensor/reconstruct/camera.h"
#include "facetensor/reconstruct/fit_face.h"
#include "facetensor/reconstruct/fit_face_steps.h"
#include "facetensor/reconstruct/image.h"
#include "facetensor/reconstruct/lighting.h"
#include "facetensor/reconstruct/texture_bake.h"

using namespace facetensor;
namespace steps = facetensor::fit_face_steps;
namespace fs = std::filesystem;

namespace {

RowMatrixXd gaussian(Eigen::Index rows, Eigen::Index cols, unsigned seed, double sd = 1.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, sd);
  RowMatrixXd X(rows, cols);
  for (Eigen::Index i = 0; i < X.size(); ++i) X.data()[i] = normal(rng);
  return X;
}

Eigen::Matrix3d rotation(double yaw_degrees, double pitch_degrees) {
  const double a = yaw_degrees * M_PI / 180, b = pitch_degrees * M_PI / 180;
  // The frontal view (x right, y down, looking along -z of the model) turned by yaw, then pitch.
  const Eigen::Matrix3d frontal = Eigen::Vector3d(1, -1, -1).asDiagonal();
  return frontal * Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix() *
         Eigen::AngleAxisd(b, Eigen::Vector3d::UnitX()).toRotationMatrix();
}

Camera orthographic(const Eigen::Matrix3d& R, double s, double tx, double ty) {
  Camera c;
  c.R = R;
  c.s = s;
  c.t << tx, ty, 0;
  return c;
}

// A small linear face model: n points, k identity and m expression modes (float, k x 3n).
struct SmallModel {
  RowMatrixXd mean;
  RowMatrixXf identity, expression;
};

SmallModel small_model(Eigen::Index n, Eigen::Index k, Eigen::Index m, unsigned seed) {
  SmallModel s;
  s.mean = gaussian(n, 3, seed, 5.0);
  s.identity = gaussian(k, 3 * n, seed + 1, 0.3).cast<float>();
  s.expression = gaussian(m, 3 * n, seed + 2, 0.6).cast<float>();
  return s;
}

struct TempDir {
  fs::path path;
  TempDir() {
    static int counter = 0;
    path = fs::temp_directory_path() / ("facetensor_reconstruct_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

TEST_CASE("Camera: the two projections, and the bake's depths and view directions agree with them") {
  const RowMatrixXd X = gaussian(7, 3, 1, 3.0);
  Camera ortho = orthographic(rotation(25, -10), 12.5, 200, 150);
  const RowMatrixXd p = project(ortho, X);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Vector3d x = X.row(i).transpose();
    const Eigen::Vector2d want = 12.5 * (ortho.R * x).head<2>() + Eigen::Vector2d(200, 150);
    CHECK((p.row(i).transpose() - want).norm() < 1e-12);
  }
  RowMatrixXd pixels;
  Eigen::VectorXd depths;
  project(ortho, X, pixels, depths);
  CHECK((pixels - p).norm() < 1e-12);
  CHECK((depths - X * ortho.R.row(2).transpose()).norm() < 1e-12);
  const RowMatrixXd towards = directions_to_camera(ortho, X);
  for (Eigen::Index i = 0; i < X.rows(); ++i) CHECK((towards.row(i) - Eigen::RowVector3d(0, 0, -1)).norm() == 0);

  Camera persp;
  persp.perspective = true;
  persp.R = rotation(-15, 5);
  persp.t << 1, -2, 60;
  persp.focal = 800;
  persp.principal_point << 320, 240;
  const RowMatrixXd q = project(persp, X);
  project(persp, X, pixels, depths);
  CHECK((pixels - q).norm() < 1e-9);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Vector3d c = persp.R * X.row(i).transpose() + persp.t;
    CHECK(depths(i) == doctest::Approx(c.z()));
    CHECK((q.row(i).transpose() - (800 * c.head<2>() / c.z() + Eigen::Vector2d(320, 240))).norm() < 1e-9);
    const Eigen::Vector3d d = directions_to_camera(persp, X.row(i)).row(0).transpose();
    CHECK(d.norm() == doctest::Approx(1.0));
    CHECK(d.dot(c.normalized()) == doctest::Approx(-1.0));
  }
}

TEST_CASE("check_camera: a non-rotation, a non-positive scale or focal, a point behind are refused") {
  Camera c;
  CHECK_NOTHROW(check_camera(c));
  c.R = Eigen::Matrix3d::Ones();
  CHECK_THROWS_AS(check_camera(c), InputError);
  c.R = -Eigen::Matrix3d::Identity();  // a reflection
  CHECK_THROWS_AS(check_camera(c), InputError);
  c.R.setIdentity();
  c.s = 0;
  CHECK_THROWS_AS(check_camera(c), InputError);
  c.s = 1;
  c.perspective = true;
  CHECK_THROWS_AS(check_camera(c), InputError);  // focal 0
  c.focal = 100;
  c.t << 0, 0, -5;
  RowMatrixXd pixels;
  Eigen::VectorXd depths;
  CHECK_THROWS_AS(project(c, RowMatrixXd::Zero(1, 3), pixels, depths), InputError);
  c.t.z() = std::nan("");
  CHECK_THROWS_AS(check_camera(c), InputError);
}

TEST_CASE("fit_scaled_orthographic recovers the camera; refine_perspective a near one") {
  const RowMatrixXd X = gaussian(20, 3, 2, 4.0);
  const Camera truth = orthographic(rotation(30, 12), 23.5, 310, 255);
  const Camera fit = fit_scaled_orthographic(project(truth, X), X);
  CHECK_FALSE(fit.perspective);
  CHECK((fit.R - truth.R).norm() < 1e-9);
  CHECK(fit.s == doctest::Approx(23.5).epsilon(1e-10));
  CHECK((fit.t - truth.t).norm() < 1e-7);
  CHECK(fit.t.z() == 0);

  Camera near;
  near.perspective = true;
  near.R = rotation(-20, 8);
  near.t << 1.5, -2.0, 45.0;
  near.focal = 900;
  near.principal_point << 400, 300;
  const RowMatrixXd points = project(near, X);
  const Camera start = fit_scaled_orthographic(points, X);
  double rms = -1;
  const Camera refined = refine_perspective(points, X, start, 900, near.principal_point, {}, &rms);
  CHECK(refined.perspective);
  CHECK(rms < 1e-6);
  CHECK((refined.R - near.R).norm() < 1e-6);
  CHECK((refined.t - near.t).norm() < 1e-4);
  CHECK_THROWS_AS(refine_perspective(points, X, refined, 900, near.principal_point), InputError);
  CHECK_THROWS_AS(fit_scaled_orthographic(points.topRows(3), X.topRows(3)), InputError);
  RowMatrixXd line = RowMatrixXd::Zero(6, 3);
  line.col(0).setLinSpaced(6, 0, 5);
  CHECK_THROWS_AS(fit_scaled_orthographic(points.topRows(6), line), InputError);
}

TEST_CASE("box_quadratic: the KKT point of a random box-constrained quadratic") {
  const Eigen::Index K = 8;
  const RowMatrixXd G = gaussian(K, K, 3);
  const Eigen::MatrixXd H = G.transpose() * G + Eigen::MatrixXd::Identity(K, K);
  const Eigen::VectorXd g = 3 * gaussian(K, 1, 4).col(0);
  const Eigen::VectorXd lower = Eigen::VectorXd::Zero(K), upper = Eigen::VectorXd::Ones(K);
  int iterations = -1;
  const Eigen::VectorXd x = box_quadratic(H, g, lower, upper, Eigen::VectorXd::Zero(K), &iterations);
  CHECK(iterations >= 0);
  const Eigen::VectorXd gradient = H * x - g;
  for (Eigen::Index j = 0; j < K; ++j) {
    CHECK(x(j) >= 0);
    CHECK(x(j) <= 1);
    if (x(j) > 1e-12 && x(j) < 1 - 1e-12) CHECK(std::abs(gradient(j)) < 1e-8);
    if (x(j) <= 1e-12) CHECK(gradient(j) >= -1e-8);
    if (x(j) >= 1 - 1e-12) CHECK(gradient(j) <= 1e-8);
  }
  // Unbounded: the plain solve.
  const Eigen::VectorXd inf = Eigen::VectorXd::Constant(K, std::numeric_limits<double>::infinity());
  CHECK((box_quadratic(H, g, -inf, inf, Eigen::VectorXd::Zero(K)) - H.llt().solve(g)).norm() < 1e-9);
}

TEST_CASE("fit_face steps: gather and landmark_points give the composed shape at the used vertices") {
  const SmallModel s = small_model(30, 3, 2, 5);
  const std::vector<int64_t> used{4, 9, 4, 17, 0};
  const steps::LocalModel local = steps::gather(used, s.mean, s.identity, 3, s.expression);
  CHECK(local.slot.size() == 4);  // repeats dropped
  CHECK(local.basis.cols() == 5);
  Eigen::VectorXd x(5);
  x << 0.5, -1.0, 0.25, 0.3, 0.8;
  const RowMatrixXd shape = compose_face(s.mean, s.identity, s.expression, x.head(3), x.tail(2));
  const RowMatrixXd at = steps::landmark_points(local, used, x);
  for (size_t l = 0; l < used.size(); ++l) CHECK((at.row(Eigen::Index(l)) - shape.row(used[l])).norm() < 1e-5);
  CHECK_THROWS_AS(steps::used_vertices({1, 30}, LandmarkContour(), 30), InputError);
}

TEST_CASE("fit_face steps: outline_vertex takes the farthest grazing candidate, else the farthest facing one") {
  // Three candidates along +x; normals: 0 faces the camera, 1 and 2 grazing (x), 2 farthest out.
  RowMatrixXd mean(3, 3);
  mean << 0, 0, 0, 1, 0, 0, 2, 0, 0;
  const RowMatrixXf none = RowMatrixXf::Zero(0, 9);
  const steps::LocalModel local = steps::gather({0, 1, 2}, mean, none, 0, none);
  LandmarkContour contour;
  contour.candidates = {{0, 1, 2}};
  RowMatrixXd normals(3, 3);
  normals << 0, 0, 1, 1, 0, 0, 1, 0, 0;
  contour.normals = {normals};
  contour.outward = RowMatrixXd(1, 3);
  contour.outward << 1, 0, 0;
  contour.grazing_cosine = 0.2;
  const Eigen::Matrix3d R = rotation(0, 0);  // looks along -z: normal +z faces it
  const Eigen::VectorXd x(0);
  CHECK(steps::outline_vertex(contour, 0, local, x, R) == 2);
  contour.normals[0].row(1) << 0, 0, 1;
  contour.normals[0].row(2) << 0, 0, -1;  // faces away: never chosen
  CHECK(steps::outline_vertex(contour, 0, local, x, R) == 1);
  contour.normals[0].row(1) << 0, 0, -1;
  contour.normals[0].row(0) << 0, 0, -1;
  CHECK(steps::outline_vertex(contour, 0, local, x, R) == -1);
  std::vector<int64_t> vertices{0};
  steps::slide(contour, local, x, R, vertices);
  CHECK(vertices[0] == 0);  // no outline vertex: the landmark stays
  contour.candidates[0].clear();
  CHECK(steps::outline_vertex(contour, 0, local, x, R) == -1);
}

TEST_CASE("fit_face steps: the coefficient system solved recovers the shape with the camera known") {
  const SmallModel s = small_model(40, 3, 2, 6);
  std::vector<int64_t> lm;
  for (int64_t v = 0; v < 40; v += 3) lm.push_back(v);
  const Eigen::Index L = Eigen::Index(lm.size());
  Eigen::VectorXd truth(5);
  truth << 0.8, -0.5, 0.3, 0.4, 0.7;
  const RowMatrixXd shape = compose_face(s.mean, s.identity, s.expression, truth.head(3), truth.tail(2));
  FaceFit fit;
  fit.landmark_vertices = lm;
  fit.orthographic = fit.camera = orthographic(rotation(20, 5), 10, 300, 200);
  RowMatrixXd points(L, 2), model_points(L, 3);
  for (Eigen::Index l = 0; l < L; ++l) {
    points.row(l) = fit.camera.project(shape.row(lm[size_t(l)]).transpose()).transpose();
    model_points.row(l) = s.mean.row(lm[size_t(l)]);
  }
  const steps::LocalModel local = steps::gather(lm, s.mean, s.identity, 3, s.expression);
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  steps::coefficient_system(points, model_points, local, fit, Eigen::VectorXd::Ones(L),
                            Eigen::VectorXd::Constant(5, 1e-10), 0, H, g);
  CHECK(H.rows() == 5);
  CHECK((H - H.transpose()).norm() < 1e-9 * H.norm());
  const Eigen::VectorXd x = steps::solve_coefficients(H, g, 3, Eigen::VectorXd::Zero(5));
  CHECK((x - truth).norm() < 1e-5);
  // With the identity block eliminated it is the same optimum as box_quadratic on the whole system
  // with the identity unbounded.
  Eigen::VectorXd lower(5), upper(5);
  lower << -1e300, -1e300, -1e300, 0, 0;
  upper << 1e300, 1e300, 1e300, 1, 1;
  CHECK((box_quadratic(H, g, lower, upper, Eigen::VectorXd::Zero(5)) - x).norm() < 1e-6);
  fit.rms.clear();
  CHECK(steps::reprojection_rms(points, steps::project_landmarks(fit, steps::landmark_points(local, lm, x))) < 1e-4);
}

TEST_CASE("fit_face steps: check_inputs refuses what fit_face refuses") {
  const SmallModel s = small_model(12, 2, 1, 7);
  const RowMatrixXd points = gaussian(6, 2, 8);
  const std::vector<int64_t> lm{0, 1, 2, 3, 4, 5};
  FaceFitOptions o;
  CHECK_NOTHROW(steps::check_inputs(points, lm, {}, s.mean, s.identity, s.expression, o));
  CHECK_THROWS_AS(steps::check_inputs(points.topRows(5), {0, 1, 2, 3, 4}, {}, s.mean, s.identity, s.expression, o),
                  InputError);
  CHECK_THROWS_AS(steps::check_inputs(points, {0, 1}, {}, s.mean, s.identity, s.expression, o), InputError);
  CHECK_THROWS_AS(steps::check_inputs(points, lm, {}, s.mean, s.identity.leftCols(3), s.expression, o), InputError);
  o.perspective = true;  // without a focal length
  CHECK_THROWS_AS(steps::check_inputs(points, lm, {}, s.mean, s.identity, s.expression, o), InputError);
  o = FaceFitOptions();
  o.identity_regularisation = 0;
  CHECK_THROWS_AS(steps::check_inputs(points, lm, {}, s.mean, s.identity, s.expression, o), InputError);
  LandmarkContour bad;
  bad.candidates.resize(3);
  CHECK_THROWS_AS(steps::check_inputs(points, lm, bad, s.mean, s.identity, s.expression, {}), InputError);
}

TEST_CASE("fit_face: a synthetic face seen by a known camera is recovered, expressions in [0, 1]") {
  const SmallModel s = small_model(60, 3, 2, 9);
  std::vector<int64_t> lm;
  for (int64_t v = 0; v < 60; v += 3) lm.push_back(v);
  Eigen::VectorXd c(3), e(2);
  c << 0.6, -0.4, 0.2;
  e << 0.35, 0.8;
  const RowMatrixXd shape = compose_face(s.mean, s.identity, s.expression, c, e);
  const Camera truth = orthographic(rotation(15, -5), 9, 250, 220);
  RowMatrixXd points(Eigen::Index(lm.size()), 2);
  for (size_t l = 0; l < lm.size(); ++l) points.row(Eigen::Index(l)) = truth.project(shape.row(lm[l]).transpose()).transpose();
  FaceFitOptions o;
  o.identity_regularisation = 1e-9;
  o.expression_regularisation = 0;
  o.iterations = 60;
  const FaceFit fit = fit_face(points, lm, {}, s.mean, s.identity, s.expression, o);
  CHECK_FALSE(fit.camera.perspective);
  CHECK(fit.rms.size() == size_t(fit.iterations));
  for (size_t i = 1; i < fit.rms.size(); ++i) CHECK(fit.rms[i] <= fit.rms[i - 1] * (1 + 1e-9) + 1e-12);
  CHECK(fit.rms.back() < 1e-3);
  CHECK(fit.residuals.maxCoeff() < 1e-2);
  CHECK(fit.expression.minCoeff() >= 0);
  CHECK(fit.expression.maxCoeff() <= 1);
  CHECK((fit.expression - e).norm() < 1e-2);
  CHECK(fit.vertices.rows() == 60);
  CHECK((fit.projected - points).norm() < 1e-2);
  // Under perspective the fit's camera is the pinhole one, the orthographic start kept beside it.
  o.perspective = true;
  o.focal = 2000;
  o.principal_point << 250, 220;
  const FaceFit pinhole = fit_face(points, lm, {}, s.mean, s.identity, s.expression, o);
  CHECK(pinhole.camera.perspective);
  CHECK_FALSE(pinhole.orthographic.perspective);
  CHECK(pinhole.camera.focal == 2000);
}

TEST_CASE("bake_texture: a square facing the camera reads the photo's colour, and its mirror fills nothing") {
  // Two triangles over [-1, 1]^2 at z = 0, UVs (x + 1) / 2, (y + 1) / 2; the camera looks at the front.
  RowMatrixXd V(4, 3);
  V << -1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0;
  TriangleIndices T(2, 3);
  T << 0, 1, 2, 0, 2, 3;
  RowMatrixXd uv(2, 6);
  for (Eigen::Index f = 0; f < 2; ++f)
    for (int k = 0; k < 3; ++k) {
      uv(f, 2 * k) = (V(T(f, k), 0) + 1) / 2;
      uv(f, 2 * k + 1) = (V(T(f, k), 1) + 1) / 2;
    }
  Image image;
  image.width = image.height = 64;
  image.channels = 3;
  image.pixels.resize(64 * 64 * 3);
  for (size_t i = 0; i < image.pixels.size(); i += 3) image.pixels[i] = 200, image.pixels[i + 1] = 100, image.pixels[i + 2] = 50;
  const Camera camera = orthographic(rotation(0, 0), 20, 32, 32);
  TextureBakeOptions o;
  o.size = 32;
  o.threads = 1;
  const BakedTexture t = bake_texture(V, T, uv, T, camera, image, o);
  CHECK(t.size == 32);
  CHECK(t.n_texels == 32 * 32);
  CHECK(t.n_observed == t.n_texels);
  CHECK(t.n_filled == 0);
  for (size_t k = 0; k < size_t(32 * 32); ++k) {
    CHECK(t.triangle[k] >= 0);
    CHECK(t.colour[3 * k] == doctest::Approx(200 / 255.0).epsilon(1e-5));
    CHECK(t.colour[3 * k + 1] == doctest::Approx(100 / 255.0).epsilon(1e-5));
    CHECK(t.confidence[k] == doctest::Approx(1.0));
    CHECK(t.normal[3 * k + 2] == doctest::Approx(1.0));
  }
  // Seen from behind, nothing is observed and everything is the fill colour.
  const Camera behind = orthographic(rotation(180, 0), 20, 32, 32);
  CHECK_THROWS_AS(bake_texture(V, T, uv, T, behind, image, o), InputError);
  o.size = 4;
  CHECK_THROWS_AS(bake_texture(V, T, uv, T, camera, image, o), InputError);
}

TEST_CASE("fit_sh_lighting recovers a known SH lighting; neutral lighting shades by 1") {
  std::mt19937 rng(10);
  std::normal_distribution<double> normal;
  const Eigen::Index k = 2000;
  RowMatrixXf normals(k, 3), colours(k, 3);
  ShCoefficients truth = ShCoefficients::Zero();
  truth.row(0) << 2.0, 1.8, 1.6;
  truth.row(1) << 0.3, 0.3, 0.3;
  truth.row(3) << -0.4, -0.35, -0.3;
  const Eigen::Vector3d albedo(0.6, 0.45, 0.35);
  for (Eigen::Index i = 0; i < k; ++i) {
    Eigen::Vector3d n(normal(rng), normal(rng), std::abs(normal(rng)));  // a hemisphere, as a face
    n.normalize();
    normals.row(i) = n.cast<float>().transpose();
    const Eigen::Matrix<double, 9, 1> Y = sh_basis(n);
    for (int c = 0; c < 3; ++c) colours(i, c) = float(albedo(c) * Y.dot(truth.col(c)));
  }
  const ShLighting fit = fit_sh_lighting(colours, normals);
  CHECK(fit.r2 > 0.999);
  CHECK(fit.n_used > k / 2);
  // The shading times the fitted albedo reproduces the colours (the split albedo / light is free).
  const RowMatrixXf shading = sh_shading(fit.coefficients, normals);
  double worst = 0;
  for (Eigen::Index i = 0; i < k; ++i)
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(shading(i, c)) * fit.albedo(c) - colours(i, c)));
  CHECK(worst < 1e-3);
  const RowMatrixXf ones = sh_shading(neutral_lighting(), normals);
  CHECK((ones.array() - 1).abs().maxCoeff() < 1e-5);
  const RowMatrixXf relit = apply_lighting(colours, normals, neutral_lighting());
  CHECK((relit - colours.cwiseMin(1.0f)).cwiseAbs().maxCoeff() < 1e-5);
}

TEST_CASE("read_image: a written PNG reads back; a file that is no image or is missing is refused") {
  TempDir dir;
  std::vector<std::uint8_t> pixels(5 * 3 * 4);
  for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = std::uint8_t(i * 7);
  const std::string png = (dir.path / "small.png").string();
  write_png(png, pixels.data(), 5, 3, 4);
  const Image im = read_image(png);
  CHECK(im.width == 5);
  CHECK(im.height == 3);
  CHECK(im.channels == 4);
  CHECK(im.pixels == pixels);
  const std::string junk = (dir.path / "junk.png").string();
  std::ofstream(junk, std::ios::binary) << "not an image at all";
  CHECK_THROWS_AS(read_image(junk), InputError);
  CHECK_THROWS_AS(read_image((dir.path / "missing.png").string()), FileError);
  // A binary PGM, as stored: grey stays grey.
  const std::string pgm = (dir.path / "grey.pgm").string();
  {
    std::ofstream f(pgm, std::ios::binary);
    f << "P5\n2 2\n255\n";
    f.put(char(0)).put(char(64)).put(char(128)).put(char(255));
  }
  const Image grey = read_image(pgm);
  CHECK(grey.channels == 1);
  CHECK(grey.pixels == std::vector<std::uint8_t>{0, 64, 128, 255});
}
