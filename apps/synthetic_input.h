#pragma once
// The synthetic-shape input of the benchmark apps (-shape, -n, -noise, -outliers, -seed), in one place.
#include "app_common.h"

#include <synthetic_shapes.h>

namespace bayesmesh::app {

inline std::vector<Option> syntheticOptions (const std::string &n, const std::string &noise, const std::string &outliers)
{
  return {{"-shape", "NAME", "synthetic input when no file is given: sphere|box|cylinder|torus|plane", "box"},
          {"-n", "N", "synthetic points", n},
          {"-noise", "F", "synthetic Gaussian noise, fraction of the diagonal", noise},
          {"-outliers", "F", "synthetic uniform outliers, fraction of the points", outliers},
          {"-seed", "N", "synthetic sampling seed", "1"},
          {"-sampling", "NAME",
           "synthetic sampling: uniform|ramp (linear along z)|scan (dense facing +z, sparse at grazing angles)",
           "uniform"},
          {"-ratio", "R", "densest / sparsest sampling density of ramp and scan", "20"}};
}

// parse_shape false: -shape is not read (the caller samples a shape of its own by that name).
inline test::SampleOptions syntheticInput (const Arguments &args, double n, double noise, double outliers,
                                           bool parse_shape = true)
{
  test::SampleOptions o;
  if (parse_shape)
    o.shape = test::shapeFromName (args.text ("-shape", "box"));
  const double count = args.number ("-n", n);
  if (!(count >= 1.0 && count <= 1e9))
    throw std::runtime_error ("-n must be between 1 and 1e9");
  o.num_points = static_cast<std::size_t> (count);
  o.noise = args.number ("-noise", noise);
  o.outlier_fraction = args.number ("-outliers", outliers);
  o.seed = static_cast<std::uint64_t> (args.integer ("-seed", 1));
  const std::string sampling = args.text ("-sampling", "uniform");
  if (sampling == "ramp")
    o.sampling = test::Sampling::Ramp;
  else if (sampling == "scan")
    o.sampling = test::Sampling::Scan;
  else if (sampling != "uniform")
    throw std::runtime_error ("-sampling takes uniform, ramp or scan");
  o.sampling_ratio = o.sampling == test::Sampling::Uniform ? 1.0 : args.number ("-ratio", 20.0);
  if (!(o.sampling_ratio >= 1.0))
    throw std::runtime_error ("-ratio must be at least 1");
  return o;
}

}  // namespace bayesmesh::app
