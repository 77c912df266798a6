#pragma once
// The shapes of the mesher's robustness matrix (issue 10): the synthetic shapes, an octahedron (corners), a
// thin plate (two faces 3 % of the diagonal apart), fandisk (a CAD part, from a mesh file) and a sphere
// sampled 20 times denser at one pole than at the other; each with its ground truth and the Euler
// characteristic a closed mesh of it has.

#include "mesh_evaluation.h"
#include "synthetic_shapes.h"

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace bayesmesh::test {

struct MatrixShape {
  std::string name;
  std::unique_ptr<GroundTruth> truth;
  std::function<SampledCloud(const SampleOptions&)> sample;  // options.shape and .sampling are the shape's
  long euler = 2;
  std::vector<Eigen::Vector3f> corners;  // sharp corners the mesh must keep (the octahedron's)
};

// "sphere", "box", "octahedron", "cylinder", "torus", "fandisk", "plate", "uneven"; fandisk is read from
// fandisk_path (test/data/fandisk.off). Throws std::invalid_argument for another name.
MatrixShape matrixShape(const std::string& name, const std::string& fandisk_path);
std::vector<std::string> matrixShapeNames();

// A shape from any closed triangle mesh file (loadMesh's formats), named by its file name without the folder and
// extension, with the Euler characteristic of the file's own mesh (V - E + F): for shapes the matrix does not
// hold (a CAD part with thin parts, a scanned model's watertight mesh). Throws std::invalid_argument for a mesh
// with a border or a non-manifold edge (no true inside to measure the mesh's topology against).
MatrixShape meshFileShape(const std::string& path);

}  // namespace bayesmesh::test
