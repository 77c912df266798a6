#pragma once
// The Bayesian shrinking iteration of paper sections 3-4 on plain arrays: the non-template core of
// BayesianShrink, compiled once whatever the point type.

#include <Eigen/Core>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

namespace bayesmesh {

struct ShrinkOptions
{
  double epsilon = 0.5;         // (10): the manifold term's ratio, 0.4-0.6
  int neighbours = 0;           // k of the neighbour graph SPT(p); 0: from the measured noise (48-128 nearest, or 128 of a thinned subset)
  int max_iterations = 30;
  double stop_fraction = 1e-2;  // stop when every point moves less than this times sigma
  double robust_scale = 1.0;    // residual scale of the robust weights, times sigma
  int full_steps = 4;           // iterations at full step length; later ones take a quarter of the last
  bool final_filter = true;     // the density filter again on the shrunk points, for the detached outliers
  int threads = 0;
  // Called after every iteration with its number (from 1) and its largest move over sigma: progress for apps.
  std::function<void (int iteration, double largest_move_over_sigma)> on_iteration;
};

/** The results are per distinct point (exact duplicates move together): point_to_unique maps every input point
  * to its distinct point, so that no per-input-point copy of them exists next to the caller's output. */
struct ShrinkState
{
  std::vector<Eigen::Vector3f> points;          // in: positions, one per input point (released)
  std::vector<std::uint32_t> point_to_unique;   // out: the distinct point of each input point
  std::vector<Eigen::Vector3f> shrunk;          // out: shrunk positions
  std::vector<Eigen::Vector3f> normals;         // out: PCA normals at the final positions (unoriented)
  std::vector<float> penalty;                   // out: Cur (4) at the final positions
  std::vector<float> curvature;                 // out: surface variation l1 / (l1 + l2 + l3)
  int neighbours = 0;                           // out: the neighbourhood, in points: k given, or from the noise
  int row_neighbours = 0;                       // out: the graph's rows (less when a thinned subset is drawn from)
  double noise_ratio = 0.0;                     // out: (noise deviation / spacing)^2 measured (0 if k was given)
  double noise_deviation = 0.0;                 // out: the noisy sheet's deviation across it, both faces of a
                                                //   thin part within the probe (0 if k was given)
  int iterations = 0;
  double last_displacement = 0.0;               // the largest move of the last iteration
  bool converged = false;
  std::vector<char> kept;                       // out: whether the final density filter kept the point
  std::vector<float> final_density;             // out: its density (1) after the shrink
  double final_sigma = 0.0;                     // out: the final filter's window width
  double graph_seconds = 0.0;                   // where the time went: the neighbour graph,
  double frames_seconds = 0.0;                  // the PCA frames and weights,
  double updates_seconds = 0.0;                 // the updates,
  double filter_seconds = 0.0;                  // and the final filter
};

/** Runs the iteration on \a state.points with fixed densities Ds (1) (one per input point) and window width
  * sigma, then (unless disabled) the density filter of paper 2.2 on the result, over the same neighbour graph. */
void shrinkPoints (ShrinkState &state, const std::vector<float> &densities, double sigma, const ShrinkOptions &options);

}  // namespace bayesmesh
