#include "matrix_shapes.h"

#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/point_io.h>

#include <filesystem>
#include <stdexcept>
#include <string>

namespace bayesmesh::test {

namespace {

MatrixShape fromMesh(const std::string& name, std::vector<Eigen::Vector3f> vertices, Triangles triangles)
{
  MatrixShape shape;
  shape.name = name;
  const SurfaceModel model = meshSurface(vertices, triangles);
  shape.sample = [model](const SampleOptions& o) { return sampleSurface(model, o); };
  shape.truth = meshTruth(std::move(vertices), std::move(triangles));
  return shape;
}

// A box mesh, corners lo and hi, faces wound outward.
void addBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, std::vector<Eigen::Vector3f>& v, Triangles& t)
{
  const int base = static_cast<int>(v.size());
  for (int i = 0; i < 8; ++i)
    v.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z());
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    t.push_back({base + q[0], base + q[1], base + q[2]});
    t.push_back({base + q[0], base + q[2], base + q[3]});
  }
}

}  // namespace

MatrixShape meshFileShape(const std::string& path)
{
  TriangleMesh mesh = loadMesh(path);
  const MeshReport report = checkMesh(mesh.vertices, mesh.triangles);
  if (report.boundary_edges > 0 || report.non_manifold_edges > 0)
    throw std::invalid_argument("'" + path + "' is not a closed manifold mesh: " + std::to_string(report.boundary_edges) +
                                " boundary and " + std::to_string(report.non_manifold_edges) + " non-manifold edges");
  const std::string name = std::filesystem::path(path).stem().string();
  MatrixShape shape = fromMesh(name, std::move(mesh.vertices), std::move(mesh.triangles));
  shape.euler = report.euler;
  return shape;
}

std::vector<std::string> matrixShapeNames()
{
  return {"sphere", "box", "octahedron", "cylinder", "torus", "fandisk", "plate", "uneven"};
}

MatrixShape matrixShape(const std::string& name, const std::string& fandisk_path)
{
  if (name == "octahedron") {
    std::vector<Eigen::Vector3f> v = {{0.5f, 0, 0}, {-0.5f, 0, 0}, {0, 0.5f, 0}, {0, -0.5f, 0}, {0, 0, 0.5f}, {0, 0, -0.5f}};
    Triangles t = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
    MatrixShape shape = fromMesh(name, v, t);
    shape.corners = v;
    return shape;
  }
  if (name == "plate") {
    // Two faces 3 % of the diagonal apart: t = 0.03 sqrt(2 + t^2).
    const float thickness = 0.03f * std::sqrt(2.0f / (1.0f - 0.03f * 0.03f));
    std::vector<Eigen::Vector3f> v;
    Triangles t;
    addBox(Eigen::Vector3f(-0.5f, -0.5f, -0.5f * thickness), Eigen::Vector3f(0.5f, 0.5f, 0.5f * thickness), v, t);
    return fromMesh(name, v, t);
  }
  if (name == "fandisk") {
    TriangleMesh mesh = loadMesh(fandisk_path);
    return fromMesh(name, std::move(mesh.vertices), std::move(mesh.triangles));
  }
  MatrixShape shape;
  shape.name = name;
  const bool uneven = name == "uneven";
  const Shape synthetic = shapeFromName(uneven ? "sphere" : name);
  shape.truth = syntheticTruth(synthetic);
  shape.euler = synthetic == Shape::Torus ? 0 : 2;
  shape.sample = [synthetic, uneven](SampleOptions o) {
    o.shape = synthetic;
    if (uneven) {
      o.sampling = Sampling::Ramp;
      o.sampling_ratio = 20.0;
      o.sampling_axis = Eigen::Vector3d::UnitZ();
    }
    return sampleShape(o);
  };
  return shape;
}

}  // namespace bayesmesh::test
