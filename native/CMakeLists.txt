# The algorithms: a static library of free functions over Eigen matrices, no Python.
add_library(facetensor_core STATIC
  src/io/mesh_arrays.cpp
  src/io/read_mesh.cpp
  src/io/read_common.cpp
  src/io/read_obj.cpp
  src/io/read_off.cpp
  src/io/read_ply.cpp
  src/io/read_stl.cpp
  src/io/read_vrml.cpp
  src/io/write_mesh.cpp
  src/core/symmetric_eigen.cpp
  src/core/blas_threads.cpp
  src/core/similarity.cpp
  src/core/rotation.cpp
  src/core/threads.cpp
  src/core/triangle_mesh.cpp
  src/core/rasterise.cpp
  src/core/correspondence_rules.cpp
  src/model/pca.cpp
  src/model/mlda.cpp
  src/model/discriminant_directions.cpp
  src/model/hosvd.cpp
  src/model/tensor_expression_model.cpp
  src/model/two_class_direction.cpp
  src/register/nearest_neighbours.cpp
  src/register/procrustes.cpp
  src/register/rigid_icp.cpp
  src/register/closest_point.cpp
  src/register/nonrigid_icp.cpp
  src/register/fit_morphable_model.cpp
  src/preprocess/clean_mesh.cpp
  src/synthesise/deformation_transfer.cpp
  src/synthesise/thin_plate_spline.cpp
  src/synthesise/surface_binding.cpp
  src/synthesise/walk.cpp
  src/reconstruct/image.cpp
  src/reconstruct/camera.cpp
  src/reconstruct/fit_face.cpp
  src/reconstruct/texture_bake.cpp
  src/reconstruct/lighting.cpp
  src/reconstruct/depth_render.cpp
)
target_include_directories(facetensor_core PUBLIC include)
target_include_directories(facetensor_core PRIVATE ${CHOLMOD_INCLUDE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(facetensor_core PUBLIC Eigen3::Eigen OpenMeshCore ${CHOLMOD_LIBRARY} ${OPENBLAS_LIBRARY} Threads::Threads)
target_compile_definitions(facetensor_core PUBLIC _USE_MATH_DEFINES EIGEN_USE_BLAS)
target_compile_options(facetensor_core PRIVATE -Wall -Wextra)

# The thin Python layer: numpy in, numpy out, exceptions translated.
pybind11_add_module(_native MODULE
  python/module.cpp
  python/bind_core.cpp
  python/bind_io.cpp
  python/bind_preprocess.cpp
  python/bind_register.cpp
  python/bind_model.cpp
  python/bind_synthesise.cpp
  python/bind_reconstruct_texture.cpp
  python/bind_reconstruct_render.cpp)
target_link_libraries(_native PRIVATE facetensor_core)
target_sources(_native PRIVATE python/bind_reconstruct.cpp)  # photo reconstruction: cameras, shape fit
# The add-on ships the libraries it needs beside the module, so look there first;
# DT_RPATH (not RUNPATH) so that their own dependencies (libgfortran) are found there too.
target_link_options(_native PRIVATE -Wl,--disable-new-dtags)
set_target_properties(_native PROPERTIES
  BUILD_RPATH "\$ORIGIN"
  INSTALL_RPATH "\$ORIGIN"
  BUILD_WITH_INSTALL_RPATH ON)
