#include <bayesmesh/delaunay.h>
#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/mesh_sharpening.h>
#include <bayesmesh/neighbours.h>
#include <bayesmesh/sphere_cover.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <queue>
#include <set>
#include <unordered_map>
#include <unordered_set>

namespace bayesmesh {

namespace {

using Triangle = std::array<int, 3>;

// Face i of a positively oriented tetrahedron (the one opposite its vertex i), wound to face away from it.
constexpr int kFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
// Points farther than this many tolerances from the mesh are surface the vertices have missed.
constexpr float kFarTolerances = 2.5f;
// Closed components under this share of the largest one's area are noise, not objects.
constexpr double kMinClosedFragment = 1e-3;
constexpr std::size_t kMinComponentTriangles = 8;
// An unsampled region larger than this share of its surface's sampled area is no hole but an open side.
constexpr double kMaxFillShare = 0.25;
// A face of a removed region stays for the points nearest to it only where it spans them: each of its corners
// within this many of its sphere's radii of one of those points (see classifyUnsampled).
constexpr float kServedCornerReach = 1.0f;
// The centre of a vertex made in a fill, which stands for no sphere.
constexpr std::size_t kFillVertex = std::numeric_limits<std::size_t>::max ();
// A fill face whose circumradius exceeds this many times the local edge length is split (an equilateral face
// of that edge length has 0.58).
constexpr double kOversizedFill = 0.8;
// A face whose circumradius exceeds this many times its vertices' largest sphere is wider than they reach.
constexpr double kOversizedFace = 1.0;
// The crease pass (its moves and its flips) may take a vertex's fan away from the points of its cell by this
// many sample spacings on average: about the shrink's rounding of a real crease. Moves and flips beyond it are
// false creases: on fandisk's curved parts they put the mesh farther from the true surface than its tolerance
// allows (measured at 0.2 % noise, tolerances 0.0005-0.005: 47 of 72 meshes within it at 3 spacings for the
// moves and no bound on flips, 72 of 72 at 2 for both; the box's edge normal error 1.8-19.0 -> 2.5-20.2
// degrees). On the dragon's coarse mesh, points farther than 0.5 % of the diagonal from the mesh: 3.7 % with
// every move kept, 1.2 % with none.
constexpr double kCreaseRounding = 2.0;
// Fewer inside tetrahedra than this, together at the bounding vertices, are no open side of the surface
// (measured: a lone one on fandisk's hull, a wrong vote; groups of two at the rim of a small open dome).
constexpr std::size_t kMinOpenSide = 2;
// A vertex lies at the rim of an open surface when its points (within kRimReach x its sphere's radius, at least
// kRimPoints of them) leave a gap wider than kRimGap around it in its tangent plane; one face (their normals
// within kRimCrease of their mean: two faces of a sharp crease also leave a half-disk when projected).
constexpr float kRimReach = 2.0f;
constexpr int kRimPoints = 12;
constexpr int kRimNeighbours = 64;
constexpr double kRimGap = 2.0 * M_PI / 3.0;
constexpr float kRimCrease = 0.5f;  // cosine
// Nor is it one face where the points' normals spread over more than one direction: the middle eigenvalue of their
// scatter (sum n n^T / count) above kRimSpread, as at a corner or a crease that the shrink rounded, whatever their
// largest angle to their mean. Measured: a box face 0.008; beside a box corner at 1 % noise 0.19-0.23, where a
// vertex on the corner, its points all to one side, passed kRimCrease and left a 4-edge hole (tolerance 0.0005,
// seed 5). Robustness matrix, seeds 1-10 (440 runs): 14 meshes changed; holes closed on the box (4 edges) and
// fandisk (34, 29, 7); the plate's open edges fewer on 6 runs (none left on 4), more on one (41 -> 53).
constexpr float kRimSpread = 0.1f;
// The sample of the points the surface tests run on.
constexpr std::size_t kSampleMin = 100000, kSamplePerVertex = 32;
// The nearest points whose pairs orient the points.
constexpr int kOrientingNeighbours = 8;
// Nearest points farther apart than this many sample spacings are not joined in the orienting graph, and its
// groups of fewer points than this, or than kMinClosedFragment of all, are clumps of outliers, not surface.
constexpr float kDetachedSpacings = 12.0f;
constexpr std::size_t kMinGroupPoints = 16;
// Nested closed groups (a hollow ball's inner wall): the winding number of a group's oriented points, summed over
// at most kWindingPoints of them, at kWindingProbes of its own points moved kWindingOffset spacings of those inside
// and outside tells a closed surface (about 1 and 0) from an open patch (about +-1/2); a group whose probes lie
// inside another closed group bounds a cavity there.
constexpr std::size_t kWindingPoints = 4096, kWindingProbes = 32;
constexpr float kWindingOffset = 4.0f;
constexpr double kClosedOutside = 0.2;  // |winding outside| / winding inside below this: closed
// |winding| / a closed group's level below this: surely outside it. Measured beyond the points' reach where the
// corners' planes said inside: behind the screwdriver's blade tip 0.00-0.06 (p25-p75), within fandisk at 1 % noise
// 0.16-0.22 (its subsample's winding is noisy a few spheres inside: at 0.25 those made a handle).
constexpr double kSureOutside = 0.1;
// A winding estimate farther than this fraction of the level from a threshold decides (WindingSubsample): 3 x its
// largest error measured against the exact sum, 0.115 of the level over the 1.2M queries of the matrix (seeds 1-5;
// 3.6 % of them above 0.05), 0.03 on the merged dragon scans at -tolerance 0.0002. At 0.25 the 320 meshes of the
// matrix were byte-identical to the exact sum's.
constexpr double kWindingMargin = 0.35;
// The nearest vertices looked up for each point.
constexpr int kNearestVertices = 8;
// Shrunk points whose tangent planes decide a circumcentre's side, found within this slack of the nearest
// (a circumcentre deep inside has most points at about the same distance: an exact search visits them all).
constexpr int kVoters = 8;
constexpr float kVoterSlack = 0.5f;
// A tetrahedron's vote (the mean signed distance of its circumcentre to its vertices' tangent planes, over its
// circumradius) below this decides nothing.
constexpr float kSureVote = 0.1f;
// (17): a 1-ring whose normal deviates from its vertex's by more (|n . N| below this) is false.
constexpr float kMinRingDeviation = 0.8f;
// A tunnel through the surface opens only where the outside's fronts meet this many noise deviations from every
// point (keepTopology).
constexpr double kTunnelNoise = 3.0;
// Rounds of filling the pockets makeManifold opened and settling the stars around them again.
constexpr int kPocketPasses = 3;

// The generalised winding number (unnormalised: each point an equal area) of a group's oriented subsample. Its
// queries only compare it with a threshold, and most lie far from most points: a tree of clusters stands a far
// cluster in by its normals' sum at its centre (Barnes-Hut), and only a query whose estimate lies within a margin
// (kWindingMargin) of the threshold sums every point, in the subsample's order. A bound by the kernel's gradient
// (2 / r^3 per point and radius) was 20 x the error and decided nothing.
class WindingSubsample
{
public:
  void assign (std::vector<Eigen::Vector3f> position, std::vector<Eigen::Vector3f> normal);
  std::size_t size () const { return position_.size (); }
  double exact (const Eigen::Vector3f &q) const;
  /** Whether |winding at \a q| exceeds \a threshold (\a at_least: or equals it); the estimate decides when it
    * is farther than \a margin from the threshold. */
  bool beyond (const Eigen::Vector3f &q, double threshold, double margin, bool at_least) const;

private:
  struct Cluster
  {
    Eigen::Vector3d centre, normal_sum;
    double radius = 0.0;
    std::uint32_t begin = 0, end = 0;  // its points, in order_
    int child[2] = {-1, -1};           // -1: a leaf, summed point by point
  };
  // A cluster farther than this many radii from the query stands in for its points; nearer, its children or its
  // points are summed.
  static constexpr double kFarRadii = 4.0;
  static constexpr std::uint32_t kLeafPoints = 8;
  int build (std::uint32_t begin, std::uint32_t end);
  double term (const Eigen::Vector3f &p, const Eigen::Vector3f &n, const Eigen::Vector3f &q) const
  {
    const Eigen::Vector3d d = (p - q).cast<double> ();
    const double r2 = d.squaredNorm ();
    return r2 > 0.0 ? n.cast<double> ().dot (d) / (r2 * std::sqrt (r2)) : 0.0;
  }
  std::vector<Eigen::Vector3f> position_, normal_;
  std::vector<std::uint32_t> order_;
  std::vector<Cluster> clusters_;
};

void WindingSubsample::assign (std::vector<Eigen::Vector3f> position, std::vector<Eigen::Vector3f> normal)
{
  position_ = std::move (position);
  normal_ = std::move (normal);
  order_.resize (position_.size ());
  std::iota (order_.begin (), order_.end (), 0u);
  clusters_.clear ();
  if (!position_.empty ())
    build (0, static_cast<std::uint32_t> (position_.size ()));
}

int WindingSubsample::build (std::uint32_t begin, std::uint32_t end)
{
  const int index = static_cast<int> (clusters_.size ());
  clusters_.emplace_back ();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero (), normal_sum = Eigen::Vector3d::Zero ();
  Eigen::AlignedBox3f box;
  for (std::uint32_t i = begin; i < end; ++i)
  {
    centre += position_[order_[i]].cast<double> ();
    normal_sum += normal_[order_[i]].cast<double> ();
    box.extend (position_[order_[i]]);
  }
  centre /= static_cast<double> (end - begin);
  double radius = 0.0;
  for (std::uint32_t i = begin; i < end; ++i)
    radius = std::max (radius, (position_[order_[i]].cast<double> () - centre).norm ());
  int child[2] = {-1, -1};
  if (end - begin > kLeafPoints)
  {
    int axis = 0;
    box.sizes ().maxCoeff (&axis);
    const std::uint32_t middle = begin + (end - begin) / 2;
    std::nth_element (order_.begin () + begin, order_.begin () + middle, order_.begin () + end,
                      [&] (std::uint32_t a, std::uint32_t b) {
                        const float pa = position_[a][axis], pb = position_[b][axis];
                        return pa < pb || (pa == pb && a < b);
                      });
    child[0] = build (begin, middle);
    child[1] = build (middle, end);
  }
  Cluster &c = clusters_[index];
  c.centre = centre;
  c.normal_sum = normal_sum;
  c.radius = radius;
  c.begin = begin;
  c.end = end;
  c.child[0] = child[0];
  c.child[1] = child[1];
  return index;
}

double WindingSubsample::exact (const Eigen::Vector3f &q) const
{
  double sum = 0.0;
  for (std::size_t k = 0; k < position_.size (); ++k)
    sum += term (position_[k], normal_[k], q);
  return sum;
}

bool WindingSubsample::beyond (const Eigen::Vector3f &q, double threshold, double margin, bool at_least) const
{
  if (clusters_.empty ())
    return at_least && threshold <= 0.0;
  const Eigen::Vector3d qd = q.cast<double> ();
  double sum = 0.0;
  int stack[64], top = 0;
  stack[top++] = 0;
  while (top > 0)
  {
    const Cluster &c = clusters_[stack[--top]];
    const Eigen::Vector3d d = c.centre - qd;
    const double r = d.norm ();
    if (r > kFarRadii * c.radius)
      sum += c.normal_sum.dot (d) / (r * r * r);
    else if (c.child[0] < 0)
    {
      for (std::uint32_t i = c.begin; i < c.end; ++i)
        sum += term (position_[order_[i]], normal_[order_[i]], q);
    }
    else
    {
      stack[top++] = c.child[1];
      stack[top++] = c.child[0];
    }
  }
  if (std::abs (sum) > threshold + margin)
    return true;
  if (std::abs (sum) < threshold - margin)
    return false;
  const double w = std::abs (exact (q));
  return at_least ? w >= threshold : w > threshold;
}

std::uint64_t edgeKey (int a, int b)
{
  if (a > b)
    std::swap (a, b);
  return (static_cast<std::uint64_t> (a) << 32) | static_cast<std::uint32_t> (b);
}

// Whether a remeshed patch left the mesh as it was around it: every edge in at most two triangles and the same
// open edges (a guard on the crease pass's partial undo, which must not open or pinch the surface).
bool sameBorders (const std::vector<Triangle> &before, const std::vector<Triangle> &after)
{
  auto openEdges = [] (const std::vector<Triangle> &tris, bool &pinched) {
    std::unordered_map<std::uint64_t, int> uses;
    for (const auto &t : tris)
      for (int e = 0; e < 3; ++e)
        ++uses[edgeKey (t[e], t[(e + 1) % 3])];
    std::vector<std::uint64_t> open;
    for (const auto &u : uses)
    {
      pinched = pinched || u.second > 2;
      if (u.second == 1)
        open.push_back (u.first);
    }
    std::sort (open.begin (), open.end ());
    return open;
  };
  bool pinched = false;
  const auto open_before = openEdges (before, pinched);
  pinched = false;
  const auto open_after = openEdges (after, pinched);
  return !pinched && open_before == open_after;
}

Eigen::Vector3d areaNormal (const Eigen::Vector3d &a, const Eigen::Vector3d &b, const Eigen::Vector3d &c)
{
  return (b - a).cross (c - a);  // twice the area, along the normal
}

double circumradius (const Eigen::Vector3d &a, const Eigen::Vector3d &b, const Eigen::Vector3d &c)
{
  return (b - a).norm () * (c - b).norm () * (a - c).norm () / std::max (2.0 * areaNormal (a, b, c).norm (), 1e-300);
}

// Evidence that unoriented normals na at a and nb at b (unit direction u from a to b) face the same way: their
// dot product, where the surface is smooth, plus -(na . u)(nb . u): across a sharp edge, convex or concave,
// oriented normals lean away from each other along u (one above, one below the segment), and so they do across
// the gap of a thin part; the sum's sign is the relative orientation, its size the confidence.
float sameFacing (const Eigen::Vector3f &na, const Eigen::Vector3f &nb, const Eigen::Vector3f &u)
{
  return na.dot (nb) - na.dot (u) * nb.dot (u);
}

// The triangles around each of n vertices.
// A face by its corners, whatever its index in this round's triangles.
using Corners = std::pair<std::uint64_t, int>;
Corners cornersKey (Triangle t)
{
  std::sort (t.begin (), t.end ());
  return {static_cast<std::uint64_t> (t[0]) << 32 | static_cast<std::uint32_t> (t[1]), t[2]};
}
constexpr Corners kNoCorners = {~std::uint64_t (0), -1};
struct CornersHash
{
  std::size_t operator() (const Corners &k) const
  {
    return std::hash<std::uint64_t> () (k.first * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint64_t> (k.second));
  }
};

std::vector<std::vector<int>> facesOfVertices (const std::vector<Triangle> &tris, std::size_t n)
{
  std::vector<std::vector<int>> faces (n);
  for (std::size_t t = 0; t < tris.size (); ++t)
    for (const int v : tris[t])
      faces[v].push_back (static_cast<int> (t));
  return faces;
}

// Squared distance from p to triangle (a, b, c), by the region of the triangle's plane p projects into.
double squaredDistanceToTriangle (const Eigen::Vector3d &p, const Eigen::Vector3d &a, const Eigen::Vector3d &b,
                                  const Eigen::Vector3d &c)
{
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot (ap), d2 = ac.dot (ap);
  if (d1 <= 0.0 && d2 <= 0.0)
    return ap.squaredNorm ();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot (bp), d4 = ac.dot (bp);
  if (d3 >= 0.0 && d4 <= d3)
    return bp.squaredNorm ();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0)
    return (ap - ab * (d1 / (d1 - d3))).squaredNorm ();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot (cp), d6 = ac.dot (cp);
  if (d6 >= 0.0 && d5 <= d6)
    return cp.squaredNorm ();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0)
    return (ap - ac * (d2 / (d2 - d6))).squaredNorm ();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0)
    return (bp - (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))).squaredNorm ();
  const double denominator = 1.0 / (va + vb + vc);
  return (ap - ab * (vb * denominator) - ac * (vc * denominator)).squaredNorm ();
}

// The restricted Delaunay surface of the cover's vertices and everything done on its tetrahedra.
class RestrictedDelaunay
{
public:
  RestrictedDelaunay (const SphereCover &cover, const std::vector<CoverSphere> &spheres, const CoverMeshOptions &o,
                      CoverMesh &result);
  void run ();

private:
  struct Star
  {
    std::vector<int> tets;
    std::vector<int> component;  // per tet of the star, through faces at the vertex and equal labels
    std::vector<char> component_inside;
    std::vector<std::pair<int, int>> edge_faces;  // (other vertex, surface faces on the edge to it)
    std::vector<std::pair<int, int>> faces;       // the real surface faces at v, by their other two vertices
    bool manifold = true;
  };

  bool real (int v) const { return !dt.isBoundingVertex (v); }
  int boundingCount (int t) const;
  int addVertex (const CoverSphere &sphere);
  void nearestVertices ();
  void orientNormals ();
  void orientPoints ();
  void turnCavities (std::vector<char> &turn);
  /** Measures closed_level and winding_surface over the groups' \a members; returns each group's probes. */
  std::vector<std::vector<std::size_t>> measureClosedness (const std::vector<std::vector<std::size_t>> &members);
  /** Whether closed group \a g encloses \a q: its winding there beyond half its level just inside (either sign:
    * a cavity's wall is turned). */
  bool encloses (std::size_t g, const Eigen::Vector3f &q) const;
  /** How many closed groups enclose \a q (turnCavities' winding levels): even is empty space, odd solid. */
  int enclosingSurfaces (const Eigen::Vector3f &q) const;
  /** Whether every closed group's winding at \a q is below kSureOutside of its level just inside. */
  bool surelyOutside (const Eigen::Vector3f &q) const;
  bool closedGroup (int g) const
  {
    return static_cast<std::size_t> (g) < closed_level.size () && closed_level[g] > 0.0;
  }
  /** The points of each group (indices into points). */
  std::vector<std::vector<std::size_t>> groupMembers () const;
  /** Per group, the winding just inside it if it is closed, else 0: summed over winding_surface (a subsample of
    * each group's \a members), at \a probes (another). */
  std::vector<double> closedLevels (const std::vector<std::vector<std::size_t>> &members,
                                    const std::vector<std::vector<std::size_t>> &probes) const;
  /** Hoppe's signed distance at x: the mean over the nearest shrunk points of their oriented planes' (scratch
    * \a near). */
  double signedDistance (const Eigen::Vector3d &x, std::vector<int> &near) const;
  bool fillVertex (int triangle, Eigen::Vector3f &vertex) const;
  void label ();
  bool nearRim (int v) const;
  std::vector<int> outsideRegion (int seed, std::vector<char> &marked) const;
  void carve ();
  void keepTopology ();
  void makeManifoldOpeningNoPocket ();
  std::vector<std::vector<int>> pockets () const;
  bool restoreAllButPlugs (const std::vector<int> &left, bool keep_pinches);
  long handlesAfterRepair ();
  bool ringGrown (int t, int i, int j, const std::vector<char> &marked) const;
  /** The tetrahedra around DT vertex \a v, each marked in star_mark with its index among them (the caller
    * clears the marks). */
  void tetsAround (int v, std::vector<int> &tets) const;
  void star (int v, Star &s) const;
  void ringQuality (int v, const Star &s, float &deviation, float &fairness) const;
  std::vector<int> edgeSectors (int v, int w, std::vector<std::vector<int>> &sectors) const;
  void makeManifold ();
  void dropSmallComponents ();
  void extract ();
  void measure ();
  std::size_t refine ();
  // Whether face t, of the given circumradius, is wider than its corners' spheres reach (kOversizedFace).
  bool widerThanItsSpheres (const Triangle &t, double face_circumradius) const
  {
    return face_circumradius > kOversizedFace * std::max ({radius[t[0]], radius[t[1]], radius[t[2]]});
  }
  void classifyUnsampled ();
  void openUnsampled ();
  void sharpen ();
  void output ();

  const SphereCover &cover;
  // The surface tests (orientation, votes, distances, support) run on an even sample of the shrunk points,
  // every stride-th in the cover's Morton order: enough for the vertices (kSamplePerVertex each, at least
  // kSampleMin) and a fraction of the time on millions of points. "Points" below are these.
  std::vector<std::size_t> sample;       // index of each sample point among the cover's points
  std::vector<Eigen::Vector3f> points, given_normal;
  std::vector<float> sample_xyz;
  std::unique_ptr<PointIndex> sample_index;
  float sample_spacing = 0.0f;
  const CoverMeshOptions &o;
  CoverMesh &mesh;
  Eigen::Vector3d box_lo, box_hi;       // the points' bounding box, grown by a tenth of its diagonal
  DelaunayTetrahedralisation dt;
  float far = 0.0f;                      // the distance beyond which a point is unexplained
  std::vector<Eigen::Vector3f> normal;   // per DT vertex, oriented (bounding vertices: zero)
  std::vector<float> radius;             // per DT vertex, its sphere's
  std::vector<float> fill_scale;         // per DT vertex made in a fill, the edge length it was made for
  std::vector<char> inside, fixed;       // per tetrahedron
  std::vector<std::uint8_t> flips;
  std::vector<float> cost;               // of changing a tetrahedron's label
  std::vector<float> vote;               // the label's evidence, in [-1, 1]: negative inside
  struct PointVote
  {
    std::array<int, 4> corners;          // the tetrahedron it was found for
    double f;                            // the nearest points' mean signed distance at the circumcentre (NaN: none)
    double size;                         // on the hull: the distance that makes it sure (0: none)
  };
  std::vector<PointVote> point_votes;    // per tetrahedron slot, kept across refinement rounds
  std::unordered_map<Corners, char, CornersHash> face_sampled;  // classifyUnsampled's, by corners
  // What the last measure saw, so that the next measures only the points whose faces may have changed.
  std::vector<std::uint64_t> face_signature;  // per vertex: its faces' corners, hashed and summed
  std::vector<char> rows_changed;             // per point: its nearest vertices changed since
  std::vector<Corners> point_corners;         // per point: its nearest face (kNoCorners: measure again)
  std::vector<Eigen::Vector3f> point_normal;  // per point, oriented (orientPoints)
  std::vector<int> point_group;          // per point, its connected group of the orienting graph
  std::vector<int> vertex_group;         // per DT vertex, its nearest point's group (-1: bounding)
  std::vector<std::size_t> group_size;   // per group, its points
  std::vector<double> group_volume;      // per group, sum n . (p - centroid) / sum |p - centroid| (facing out)
  bool groups_decided = false;           // whether orientNormals has related the groups
  bool any_cavity = false;               // whether turnCavities turned a group to face into its cavity
  // Per group, its winding subsample's positions and normals, copied side by side (the queries of carve and
  // label run over them: gathered from all the points, most of the time went to cache misses).
  std::vector<WindingSubsample> winding_surface;
  std::vector<double> closed_level;      // per group, its winding just inside if it is closed, else 0
  std::vector<int> vertex_ids;           // DT vertex of each row of the nearest-vertex search
  std::vector<int> point_vertex;         // per point, its kNearestVertices nearest (rows of vertex_ids)
  std::vector<float> point_vertex_d2;
  mutable std::vector<int> star_mark;    // per tetrahedron: index in the star being analysed, or -1
  // The surface: triangles over DT vertex ids; those through a bounding vertex are not kept but their real
  // edges are the open border.
  std::vector<Triangle> tris;
  std::unordered_map<std::uint64_t, char> border_edges;
  enum TriangleState : char { kSampled, kFill, kRemoved };
  std::vector<char> tri_state;           // per triangle, from classifyUnsampled
  std::vector<char> kept_for_points;     // per triangle: of a removed region, kept for its points (classifyUnsampled)
  std::vector<int> tri_tet;              // per triangle: the inside tetrahedron, times 4, plus the face
  std::unordered_map<std::uint64_t, std::vector<int>> on_edge;  // triangles on each edge
  std::vector<float> point_distance;     // per point, to the surface
  std::vector<int> point_triangle;       // nearest triangle, or -1
  std::vector<Eigen::Vector3f> vertex_out;
};

RestrictedDelaunay::RestrictedDelaunay (const SphereCover &c, const std::vector<CoverSphere> &spheres,
                                        const CoverMeshOptions &options, CoverMesh &result)
  : cover (c),
    sample ([&] {
      const std::size_t n = c.points ().size ();
      const std::size_t wanted = std::max (kSampleMin, kSamplePerVertex * spheres.size ());
      const std::size_t stride = std::max<std::size_t> (1, n / std::max<std::size_t> (wanted, 1));
      std::vector<std::size_t> chosen;
      for (std::size_t i = 0; i < c.order ().size (); i += stride)
        chosen.push_back (c.order ()[i]);
      return chosen;
    } ()),
    points ([&] {
      std::vector<Eigen::Vector3f> out;
      for (const std::size_t i : sample)
        out.push_back (c.points ()[i]);
      return out;
    } ()),
    given_normal ([&] {
      std::vector<Eigen::Vector3f> out;
      for (const std::size_t i : sample)
        out.push_back (c.normals ()[i]);
      return out;
    } ()),
    o (options), mesh (result),
    box_lo ([&] {
      Eigen::Vector3d lo = points[0].cast<double> ();
      for (const auto &p : points)
        lo = lo.cwiseMin (p.cast<double> ());
      return lo;
    } ()),
    box_hi ([&] {
      Eigen::Vector3d hi = points[0].cast<double> ();
      for (const auto &p : points)
        hi = hi.cwiseMax (p.cast<double> ());
      return hi;
    } ()),
    dt ([&] {
      const Eigen::Vector3d margin = Eigen::Vector3d::Constant (0.05 * (box_hi - box_lo).norm () + 1e-30);
      return DelaunayTetrahedralisation (box_lo - margin, box_hi + margin);
    } ())
{
  const Eigen::Vector3d grow = Eigen::Vector3d::Constant (0.1 * (box_hi - box_lo).norm ());
  box_lo -= grow;
  box_hi += grow;
  far = kFarTolerances * cover.tolerance ();
  for (const auto &p : points)
    sample_xyz.insert (sample_xyz.end (), {p.x (), p.y (), p.z ()});
  sample_index = std::make_unique<PointIndex> (sample_xyz);
  sample_spacing = cover.spacing () * std::sqrt (static_cast<float> (cover.points ().size ()) /
                                                  static_cast<float> (std::max<std::size_t> (points.size (), 1)));
  normal.assign (DelaunayTetrahedralisation::kBoundingVertices, Eigen::Vector3f::Zero ());
  radius.assign (DelaunayTetrahedralisation::kBoundingVertices, 0.0f);
  fill_scale.assign (DelaunayTetrahedralisation::kBoundingVertices, 0.0f);
  orientPoints ();
  // Clumps of a few points apart from the rest (outliers the shrink drew together, inside the solid or beside
  // it) are no surface: their points leave the sample and their spheres make no vertex (measured: 5 points 29
  // spacings inside a cylinder at 1 % noise and 20 % outliers, whose vertex the surface reached in a spike 0.36
  // of the diagonal deep).
  std::vector<char> detached (points.size ());
  const double clump =
      std::max (static_cast<double> (kMinGroupPoints), kMinClosedFragment * static_cast<double> (points.size ()));
  for (std::size_t i = 0; i < points.size (); ++i)
    detached[i] = static_cast<double> (group_size[point_group[i]]) < clump;
  if (std::find (detached.begin (), detached.end (), 0) == detached.end ())
    std::fill (detached.begin (), detached.end (), 0);  // (a cloud of a few points is all clump: keep it)
  std::vector<int> near;
  for (const auto &s : spheres)
  {
    sample_index->nearest (cover.points ()[s.centre], 1, near);
    if (near.empty () || !detached[near[0]])
      addVertex (s);
  }
  if (std::find (detached.begin (), detached.end (), 1) != detached.end ())
  {
    std::size_t kept = 0;
    for (std::size_t i = 0; i < points.size (); ++i)
      if (!detached[i])
      {
        sample[kept] = sample[i];
        points[kept] = points[i];
        given_normal[kept] = given_normal[i];
        point_normal[kept] = point_normal[i];
        point_group[kept] = point_group[i];
        ++kept;
      }
    for (auto *v : {&points, &given_normal, &point_normal})
      v->resize (kept);
    sample.resize (kept);
    point_group.resize (kept);
    sample_xyz.clear ();
    for (const auto &p : points)
      sample_xyz.insert (sample_xyz.end (), {p.x (), p.y (), p.z ()});
    sample_index = std::make_unique<PointIndex> (sample_xyz);
  }
}

int RestrictedDelaunay::boundingCount (int t) const
{
  int count = 0;
  for (const int v : dt.tet (t))
    count += dt.isBoundingVertex (v);
  return count;
}

int RestrictedDelaunay::addVertex (const CoverSphere &s)
{
  const int before = dt.vertexCount ();
  const int v = dt.insert (s.vertex.cast<double> ());
  if (v >= before)
  {
    normal.push_back (s.normal);
    radius.push_back (s.radius);
    fill_scale.push_back (0.0f);
  }
  return v;
}

// Each point's nearest vertices, for the adjacency of the vertices' cells on the surface and the points'
// orientation.
void RestrictedDelaunay::nearestVertices ()
{
  // Vertices are only ever added (rows of vertex_ids in id order): after the first round only the new ones
  // are searched, each point's nearest among them within its kNearestVertices-th distance merged into its row.
  const int first_new = DelaunayTetrahedralisation::kBoundingVertices + static_cast<int> (vertex_ids.size ());
  std::vector<float> xyz;
  for (int v = first_new; v < dt.vertexCount (); ++v)
  {
    const Eigen::Vector3f p = dt.position (v).cast<float> ();
    xyz.insert (xyz.end (), {p.x (), p.y (), p.z ()});
    vertex_ids.push_back (v);
  }
  if (xyz.empty ())
    return;
  if (point_vertex.empty ())
  {
    std::vector<float> query;
    query.reserve (3 * points.size ());
    for (const auto &p : points)
      query.insert (query.end (), {p.x (), p.y (), p.z ()});
    nearestTargets (xyz, query, kNearestVertices, o.threads, point_vertex, point_vertex_d2);
    rows_changed.assign (points.size (), 1);
    return;
  }
  const PointIndex added (xyz);
  const int first_row = first_new - DelaunayTetrahedralisation::kBoundingVertices;
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
  for (std::size_t i = 0; i < points.size (); ++i)
  {
    thread_local std::vector<int> near;
    int *row = &point_vertex[i * kNearestVertices];
    float *d2 = &point_vertex_d2[i * kNearestVertices];
    const float worst = d2[kNearestVertices - 1];
    added.nearestWithin (points[i], kNearestVertices, std::isfinite (worst) ? std::sqrt (worst) : 3e38f, near);
    if (near.empty ())
      continue;
    rows_changed[i] = 1;
    std::pair<float, int> merged[2 * kNearestVertices];
    int count = 0;
    for (int j = 0; j < kNearestVertices; ++j)
      if (row[j] >= 0)
        merged[count++] = {d2[j], row[j]};
    for (const int j : near)
      merged[count++] = {(dt.position (first_new + j).cast<float> () - points[i]).squaredNorm (), first_row + j};
    std::sort (merged, merged + count);
    for (int j = 0; j < kNearestVertices; ++j)
    {
      row[j] = j < count ? merged[j].second : -1;
      d2[j] = j < count ? merged[j].first : std::numeric_limits<float>::infinity ();
    }
  }
}

// Hoppe's orientation over the shrunk points themselves: a spanning tree of their k-nearest graph that takes
// the pairs whose relative orientation is surest first (sameFacing). Neighbouring points are about a spacing
// apart, far closer than any feature the shrink keeps, where the vertices can be sparser than the features
// (measured: fandisk at tolerance 0.005, 556 vertices; pairs of vertices across its acute edges turned 184 of
// their normals over, and the labels with them). A few Jacobi rounds then turn a point whose neighbours, weighed
// by their confidence, say otherwise. Each connected group faces the way that makes the volume it bounds
// positive, sum n . (p - centroid) > 0: outward on a closed surface (orientNormals then relates the groups).
void RestrictedDelaunay::orientPoints ()
{
  constexpr int k = kOrientingNeighbours + 1;  // (each point is its own nearest)
  const std::size_t n = points.size ();
  std::vector<int> nearest;
  std::vector<float> d2;
  sample_index->nearestOfEach (sample_xyz, k, o.threads, nearest, d2);
  // (Zero between duplicates, whose evidence is then their normals' dot product.)
  auto direction = [&] (std::size_t from, std::size_t to) -> Eigen::Vector3f {
    const Eigen::Vector3f d = points[to] - points[from];
    const float length = d.norm ();
    return length > 0.0f ? Eigen::Vector3f (d / length) : Eigen::Vector3f::Zero ();
  };
  point_normal = given_normal;
  for (auto &nv : point_normal)
    if (!nv.allFinite ())
      nv = Eigen::Vector3f::Zero ();
  auto facing = [&] (std::size_t from, std::size_t to) {
    return sameFacing (point_normal[from], point_normal[to], direction (from, to));
  };
  // The symmetric graph, compressed rows of neighbours; a pair's confidence |facing| is the same whichever way
  // its normals face.
  // Pairs farther apart than kDetachedSpacings are none: a clump of outliers beside the surface stays apart.
  const float longest = kDetachedSpacings * sample_spacing;
  auto paired = [&] (std::size_t i, int j) {
    const int other = nearest[i * k + j];
    return other >= 0 && static_cast<std::size_t> (other) != i && d2[i * k + j] <= longest * longest;
  };
  std::vector<std::size_t> offset (n + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (int j = 0; j < k; ++j)
    {
      const int other = nearest[i * k + j];
      if (paired (i, j))
      {
        ++offset[i + 1];
        ++offset[other + 1];
      }
    }
  std::partial_sum (offset.begin (), offset.end (), offset.begin ());
  std::vector<int> adjacent (offset[n]);
  {
    std::vector<std::size_t> end (offset.begin (), offset.end () - 1);
    for (std::size_t i = 0; i < n; ++i)
      for (int j = 0; j < k; ++j)
      {
        const int other = nearest[i * k + j];
        if (paired (i, j))
        {
          adjacent[end[i]++] = other;
          adjacent[end[other]++] = static_cast<int> (i);
        }
      }
    std::vector<int> ().swap (nearest);
    std::vector<float> ().swap (d2);
    // Each pair once a row (mutual nearest points are in each other's rows twice).
    std::size_t kept = 0;
    for (std::size_t i = 0; i < n; ++i)
    {
      const auto first = adjacent.begin () + static_cast<std::ptrdiff_t> (offset[i]);
      const auto last = adjacent.begin () + static_cast<std::ptrdiff_t> (offset[i + 1]);
      std::sort (first, last);
      const auto length = std::unique (first, last) - first;
      std::copy (first, first + length, adjacent.begin () + static_cast<std::ptrdiff_t> (kept));
      offset[i] = kept;
      kept += static_cast<std::size_t> (length);
    }
    offset[n] = kept;
    adjacent.resize (kept);
    adjacent.shrink_to_fit ();
  }
  auto neighbours = [&] (std::size_t i) {
    return std::make_pair (adjacent.begin () + static_cast<std::ptrdiff_t> (offset[i]),
                           adjacent.begin () + static_cast<std::ptrdiff_t> (offset[i + 1]));
  };
  auto sure = [&] (std::size_t a, std::size_t b) {
    const float c = std::abs (facing (a, b));
    return std::isfinite (c) ? c : 0.0f;
  };
  std::vector<int> group (n, -1);
  std::vector<std::size_t> members;
  using Entry = std::tuple<float, int, int>;  // confidence, point, from
  int groups = 0;
  for (std::size_t seed = 0; seed < n; ++seed)
  {
    if (group[seed] >= 0)
      continue;
    members.clear ();
    std::priority_queue<Entry> queue;  // surest first
    group[seed] = groups;
    members.push_back (seed);
    for (auto [x, last] = neighbours (seed); x != last; ++x)
      queue.push ({sure (seed, *x), *x, static_cast<int> (seed)});
    while (!queue.empty ())
    {
      const auto [confidence, v, from] = queue.top ();
      queue.pop ();
      if (group[v] >= 0)
        continue;
      group[v] = groups;
      members.push_back (static_cast<std::size_t> (v));
      if (facing (static_cast<std::size_t> (from), static_cast<std::size_t> (v)) < 0.0f)
        point_normal[v] = -point_normal[v];
      for (auto [x, last] = neighbours (v); x != last; ++x)
        if (group[*x] < 0)
          queue.push ({sure (v, *x), *x, v});
    }
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
    for (const std::size_t i : members)
      centroid += points[i].cast<double> ();
    centroid /= static_cast<double> (members.size ());
    double volume = 0.0, extent = 0.0;
    for (const std::size_t i : members)
    {
      volume += point_normal[i].cast<double> ().dot (points[i].cast<double> () - centroid);
      extent += (points[i].cast<double> () - centroid).norm ();
    }
    if (volume < 0.0)
      for (const std::size_t i : members)
        point_normal[i] = -point_normal[i];
    group_volume.push_back (extent > 0.0 ? std::abs (volume) / extent : 0.0);
    group_size.push_back (members.size ());
    ++groups;
  }
  point_group = std::move (group);
  std::vector<char> turn (n);
  for (int round = 0; round < 4; ++round)
  {
    bool any = false;
#pragma omp parallel for schedule(static) reduction(|| : any) num_threads(threadCount (o.threads))
    for (std::size_t i = 0; i < n; ++i)
    {
      float sum = 0.0f;
      for (auto [x, last] = neighbours (i); x != last; ++x)
        sum += facing (static_cast<std::size_t> (*x), i);
      turn[i] = sum < 0.0f;
      any = any || turn[i];
    }
    for (std::size_t i = 0; i < n; ++i)
      if (turn[i])
        point_normal[i] = -point_normal[i];
    if (!any)
      break;
  }
}

// Each vertex faces as the points of its cell (those it is the nearest vertex of), or, with none, as its
// nearest points; a fill's vertex keeps facing out with its face. Then, once, the points' groups are related
// across the Delaunay edges between their vertices, so that the pieces of one open surface agree (a single
// range scan falls into dozens of groups at its gaps, and the volume a piece of it bounds says little:
// measured, ratios -0.27 to 0.09 on test/data/dragonStandRight_0.ply, whose mesh came out in shreds).
void RestrictedDelaunay::orientNormals ()
{
  const int n = dt.vertexCount ();
  std::vector<float> facing (n, 0.0f);
  for (std::size_t i = 0; i < points.size (); ++i)
  {
    const int row = point_vertex[i * kNearestVertices];
    if (row >= 0)
      facing[vertex_ids[row]] += normal[vertex_ids[row]].dot (point_normal[i]);
  }
  std::vector<int> near;
  for (int v = DelaunayTetrahedralisation::kBoundingVertices; v < n; ++v)
  {
    if (fill_scale[v] != 0.0f)
      continue;
    if (facing[v] == 0.0f)
    {
      sample_index->nearest (dt.position (v).cast<float> (), kVoters, near);
      for (const int j : near)
        facing[v] += normal[v].dot (point_normal[j]);
    }
    if (facing[v] < 0.0f)
      normal[v] = -normal[v];
  }
  if (groups_decided)
    return;
  groups_decided = true;
  const std::size_t groups = group_size.size ();
  if (groups < 2)
  {
    measureClosedness (groupMembers ());  // (for label's votes on the hull)
    return;
  }
  std::vector<int> nearest_group (n, -1);  // per vertex but the fill vertices, its nearest point's group
  for (int v = DelaunayTetrahedralisation::kBoundingVertices; v < n; ++v)
    if (fill_scale[v] == 0.0f)
    {
      sample_index->nearest (dt.position (v).cast<float> (), 1, near);
      if (!near.empty ())
        nearest_group[v] = point_group[near[0]];
    }
  // The groups' relative facing across the Delaunay edges between their vertices, the nearer weighing more:
  // sum w e / sum w, e the pair's sameFacing, w = 1 / length^2.
  std::unordered_map<std::uint64_t, std::pair<double, double>> between;
  for (int t = 0; t < dt.tetCapacity (); ++t)
    if (dt.alive (t))
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j)
        {
          const int a = dt.tet (t)[i], b = dt.tet (t)[j];
          const int ga = nearest_group[a], gb = nearest_group[b];
          if (ga < 0 || gb < 0 || ga == gb)
            continue;
          const Eigen::Vector3d d = dt.position (b) - dt.position (a);
          const double w = 1.0 / std::max (d.squaredNorm (), 1e-300);
          // (Each edge is seen from every tetrahedron around it: the weights are relative, so it does not matter.)
          auto &sum = between[edgeKey (std::min (ga, gb), std::max (ga, gb))];
          sum.first += w * sameFacing (normal[a], normal[b], d.normalized ().cast<float> ());
          sum.second += w;
        }
  std::vector<std::vector<std::pair<int, double>>> across (groups);
  for (const auto &[key, sum] : between)
  {
    const int a = static_cast<int> (key >> 32), b = static_cast<int> (key & 0xffffffffu);
    across[a].push_back ({b, sum.first / sum.second});
    across[b].push_back ({a, sum.first / sum.second});
  }
  for (auto &row : across)
    std::sort (row.begin (), row.end ());
  // A tree over the groups, surest first, where each group's own evidence is the volume it bounds (a link to
  // "outward", through which it keeps the facing orientPoints gave it) and the relations link it to the others:
  // a closed surface faces out, a flat open patch as its neighbours (a dome beside a patch: the dome's volume
  // decides), two closed objects side by side each by its own volume (their relation across the gap is nil).
  // Evidence counts as many times as the points behind it (the smaller group's, for a relation): a clump of 26
  // outliers beside a plate, its volume ratio 0.26 against the plate's 0.17, turned the plate inside out.
  std::vector<char> decided (groups, 0), turn (groups, 0);
  using Entry = std::tuple<double, int, int, double>;  // sureness, group, parent (-1: outward), relation
  std::priority_queue<Entry> queue;
  for (std::size_t g = 0; g < groups; ++g)
    queue.push ({group_volume[g] * static_cast<double> (group_size[g]), static_cast<int> (g), -1, 1.0});
  while (!queue.empty ())
  {
    const auto [sure, g, parent, relation] = queue.top ();
    queue.pop ();
    if (decided[g])
      continue;
    decided[g] = 1;
    if (parent >= 0)
      turn[g] = turn[parent] != (relation < 0.0);
    for (const auto &[h, r] : across[g])
      if (!decided[h])
        queue.push ({std::abs (r) * static_cast<double> (std::min (group_size[g], group_size[h])), h, g, r});
  }
  turnCavities (turn);
  for (int v = DelaunayTetrahedralisation::kBoundingVertices; v < n; ++v)
    if (nearest_group[v] >= 0 && turn[nearest_group[v]])
      normal[v] = -normal[v];
  for (std::size_t i = 0; i < points.size (); ++i)
    if (turn[point_group[i]])
      point_normal[i] = -point_normal[i];
}

std::vector<std::vector<std::size_t>> RestrictedDelaunay::groupMembers () const
{
  std::vector<std::vector<std::size_t>> members (group_size.size ());
  for (std::size_t i = 0; i < points.size (); ++i)
    members[point_group[i]].push_back (i);
  return members;
}

// At most \a most of \a all, evenly spread over it.
std::vector<std::size_t> spreadOver (const std::vector<std::size_t> &all, std::size_t most)
{
  std::vector<std::size_t> out;
  const std::size_t stride = std::max<std::size_t> (1, all.size () / std::max<std::size_t> (most, 1));
  for (std::size_t j = 0; j < all.size () && out.size () < most; j += stride)
    out.push_back (all[j]);
  return out;
}

// The generalised winding number of a group's points, their normals as orientPoints left them (outward by the
// group's volume), each point standing for an equal area: on a closed surface 1 inside and 0 outside, beside an
// open patch about +-1/2 either side.
std::vector<double> RestrictedDelaunay::closedLevels (const std::vector<std::vector<std::size_t>> &members,
                                                     const std::vector<std::vector<std::size_t>> &probes) const
{
  std::vector<double> level (group_size.size (), 0.0);
  for (std::size_t g = 0; g < members.size (); ++g)
  {
    if (members[g].size () < kWindingProbes)
      continue;
    // The probes' offset in spacings of the points summed: nearer, the sum is one neighbour's term.
    const float offset = kWindingOffset * sample_spacing *
                         std::sqrt (static_cast<float> (members[g].size ()) /
                                    static_cast<float> (winding_surface[g].size ()));
    double in = 0.0, out = 0.0;
    for (const std::size_t i : probes[g])
    {
      in += winding_surface[g].exact (points[i] - offset * point_normal[i]);
      out += winding_surface[g].exact (points[i] + offset * point_normal[i]);
    }
    if (in > 0.0 && std::abs (out) < kClosedOutside * in)
      level[g] = in / static_cast<double> (kWindingProbes);
  }
  return level;
}

// Which groups are closed (closed_level), and their winding subsamples, kept for carve's enclosingSurfaces and
// label's votes on the hull.
std::vector<std::vector<std::size_t>> RestrictedDelaunay::measureClosedness (
    const std::vector<std::vector<std::size_t>> &members)
{
  std::vector<std::vector<std::size_t>> surface (members.size ()), probes (members.size ());
  for (std::size_t g = 0; g < members.size (); ++g)
  {
    surface[g] = spreadOver (members[g], kWindingPoints);
    probes[g] = spreadOver (members[g], kWindingProbes);
  }
  // (A group turned later faces the other way: the same sum negated, and only its size is used.)
  winding_surface.assign (members.size (), WindingSubsample ());
  for (std::size_t g = 0; g < members.size (); ++g)
  {
    std::vector<Eigen::Vector3f> position, normal;
    for (const std::size_t i : surface[g])
    {
      position.push_back (points[i]);
      normal.push_back (point_normal[i]);
    }
    winding_surface[g].assign (std::move (position), std::move (normal));
  }
  closed_level = closedLevels (members, probes);
  return probes;
}

// A closed group faces out by its volume (orientPoints), which is right only where no other closed group
// encloses it: inside an odd number of them it bounds a cavity (the inner wall of a hollow ball) and faces in.
// Measured: two concentric spheres lost the inner one (one component, Euler 2), as both bounded solids. Open
// groups (level 0) are never turned here.
void RestrictedDelaunay::turnCavities (std::vector<char> &turn)
{
  const std::size_t groups = group_size.size ();
  const std::vector<std::vector<std::size_t>> members = groupMembers ();
  std::vector<Eigen::AlignedBox3f> box (groups);
  for (std::size_t g = 0; g < groups; ++g)
    for (const std::size_t i : members[g])
      box[g].extend (points[i]);
  const std::vector<std::vector<std::size_t>> probes = measureClosedness (members);
  for (std::size_t g = 0; g < groups; ++g)
  {
    if (closed_level[g] <= 0.0)
      continue;
    int enclosing = 0;
    for (std::size_t h = 0; h < groups; ++h)
    {
      if (h == g || closed_level[h] <= 0.0 || !box[h].contains (box[g]))
        continue;
      std::size_t within = 0;
      for (const std::size_t i : probes[g])
        within += encloses (h, points[i]);
      enclosing += 2 * within > probes[g].size ();
    }
    if (enclosing > 0)
    {
      turn[g] = enclosing % 2;
      any_cavity = any_cavity || turn[g];
    }
  }
}

bool RestrictedDelaunay::encloses (std::size_t g, const Eigen::Vector3f &q) const
{
  return winding_surface[g].beyond (q, 0.5 * closed_level[g], kWindingMargin * closed_level[g], false);
}

bool RestrictedDelaunay::surelyOutside (const Eigen::Vector3f &q) const
{
  for (std::size_t g = 0; g < closed_level.size (); ++g)
    if (closed_level[g] > 0.0 &&
        winding_surface[g].beyond (q, kSureOutside * closed_level[g], kWindingMargin * closed_level[g], true))
      return false;
  return true;
}

int RestrictedDelaunay::enclosingSurfaces (const Eigen::Vector3f &q) const
{
  int count = 0;
  for (std::size_t g = 0; g < closed_level.size (); ++g)
    count += closed_level[g] > 0.0 && encloses (g, q);
  return count;
}

// Inside or outside: where the circumcentre lies against the tangent planes of the tetrahedron's vertices (its
// nearest vertices, the sphere being empty): Hoppe's signed distance at the dual Voronoi vertex. The cost of
// changing a label is the same test at the centroid, relative to the tetrahedron's size: near zero for flat
// tetrahedra lying in the surface, whose label only picks a diagonal.
double RestrictedDelaunay::signedDistance (const Eigen::Vector3d &x, std::vector<int> &near) const
{
  // Far outside the points a kd-tree query visits most of the tree; the side is the same at the margin of
  // their box.
  const Eigen::Vector3d q = x.cwiseMax (box_lo).cwiseMin (box_hi);
  sample_index->nearest (q.cast<float> (), kVoters, near, kVoterSlack);  // nearest first
  double sum = 0.0;
  for (const int j : near)
    sum += point_normal[j].cast<double> ().dot (q - points[j].cast<double> ());
  return near.empty () ? 0.0 : sum / static_cast<double> (near.size ());
}

void RestrictedDelaunay::label ()
{
  const int m = dt.tetCapacity ();
  inside.assign (m, 0);
  fixed.assign (m, 0);
  flips.assign (m, 0);
  cost.assign (m, 0.0f);
  vote.assign (m, 0.0f);
  star_mark.assign (m, -1);
  point_votes.resize (m, PointVote{{-1, -1, -1, -1}, 0.0, 0.0});
  // Each vertex's group: that of its nearest point (vertices are only added).
  for (int v = static_cast<int> (vertex_group.size ()); v < dt.vertexCount (); ++v)
  {
    thread_local std::vector<int> nearest;
    if (v >= DelaunayTetrahedralisation::kBoundingVertices)
      sample_index->nearest (dt.position (v).cast<float> (), 1, nearest);
    vertex_group.push_back (v >= DelaunayTetrahedralisation::kBoundingVertices && !nearest.empty ()
                                ? point_group[nearest[0]] : -1);
  }
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
  for (int t = 0; t < m; ++t)
  {
    if (!dt.alive (t))
      continue;
    const auto &q = dt.tet (t);
    const int bounding = boundingCount (t);
    if (bounding >= 3)
      continue;  // its circumsphere is the bounding vertices': its vote would say nothing
    const Eigen::Vector3d c = dt.circumcentre (t);
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
    double f = 0.0, g = 0.0, longest = 0.0, circumradius = 0.0;
    thread_local std::vector<int> near;
    int count = 0;
    for (int i = 0; i < 4; ++i)
      if (real (q[i]))
        centroid += dt.position (q[i]);
    centroid /= static_cast<double> (4 - bounding);
    for (int i = 0; i < 4; ++i)
    {
      if (!real (q[i]))
        continue;
      const Eigen::Vector3d p = dt.position (q[i]), n = normal[q[i]].cast<double> ();
      f += n.dot (c - p);
      g += n.dot (centroid - p);
      circumradius = std::max (circumradius, (c - p).norm ());
      for (int j = i + 1; j < 4; ++j)
        if (real (q[j]))
          longest = std::max (longest, (dt.position (q[j]) - p).norm ());
      ++count;
    }
    // The side of the surface the circumcentre is on, from the shrunk points nearest to it: Hoppe's signed
    // distance over their oriented tangent planes, more exact than the vertices' own planes extrapolated
    // (on a torus with 1 % noise and 20 % outliers those made four handles; on the dragon scans, with the
    // vertices' planes where they agree, 4.9 % of the points ended farther than 0.5 % of the diagonal from the
    // mesh against 1.1 %). Beyond a few spheres' reach of every point (deep inside or outside, where a
    // nearest-point search would visit most of the points) the vertices' planes, which are those of the
    // nearest vertices, decide.
    // The points' verdict depends on the tetrahedron's corners only (the points and their normals are fixed):
    // a tetrahedron that a refinement round left as it was keeps it (the nearest-point searches are most of
    // the labelling's time).
    PointVote &known = point_votes[t];
    if (known.corners != q)
    {
      known = PointVote{q, std::numeric_limits<double>::quiet_NaN (), 0.0};
      const float reach = 2.0f * std::max ({radius[q[0]], radius[q[1]], radius[q[2]], radius[q[3]]});
      if (c.allFinite () && bounding == 0)
      {
        sample_index->nearestWithin (c.cast<float> (), kVoters, reach, near, kVoterSlack);
        if (!near.empty ())
        {
          double sum = 0.0;
          for (const int j : near)
            sum += point_normal[j].cast<double> ().dot (c - points[j].cast<double> ());
          known.f = sum / static_cast<double> (near.size ());
        }
        else if (f < 0.0 &&
                 std::all_of (q.begin (), q.end (), [&] (int v) { return closedGroup (vertex_group[v]); }) &&
                 surelyOutside (c.cast<float> ()))
        {
          // Beyond the points' reach, between closed surfaces, the corners' planes extrapolated call inside
          // what the closed surfaces' winding surely leaves outside: beside a thin part that the shrink made one
          // sheet, facing one way, its back as far as it reaches (measured: screwdriver.off at 0.5 % noise, a
          // web 19 % of the diagonal off the blade's tip). Only a sure outside counts: deciding every such
          // tetrahedron by the winding's parity made handles at 1 % noise and fine tolerances (fandisk, 4 runs
          // of 20), where the winding of the subsample is noisy a few spheres inside (kSureOutside).
          known.f = circumradius;
        }
      }
      if (bounding > 0 && c.allFinite ())
      {
        // Far out, where the circumcentre of a tetrahedron on the hull lies: the points nearest to where it
        // leaves the points' box decide, sure in proportion to the distance (a corner vertex's own plane, as at
        // an octahedron's tips, let the inside reach the bounding vertices).
        const Eigen::Vector3d q = c.cwiseMax (box_lo).cwiseMin (box_hi);
        known.f = signedDistance (c, near);
        known.size = near.empty () ? 0.0 : std::max ((q - points[near[0]].cast<double> ()).norm (), 1e-300);
        // Beside closed surfaces only, the hull is outside unless their winding says otherwise: a closed
        // surface's inside never reaches the bounding vertices. (The nearest points' planes say otherwise
        // beside a thin part that the shrink made one sheet, facing one way: measured, screwdriver.off at 0.5 %
        // noise, the blade's tip voted the hull on its back inside, and the mesh was taken for an open scan.)
        if (!near.empty () && known.f < 0.0 &&
            std::all_of (near.begin (), near.end (), [&] (int j) { return closedGroup (point_group[j]); }) &&
            enclosingSurfaces (q.cast<float> ()) % 2 == 0)
          known.f = known.size;
      }
    }
    if (bounding == 0 && !std::isnan (known.f))
      f = known.f * count;
    double size = count * std::max (circumradius, 1e-300);
    if (bounding > 0 && c.allFinite ())
    {
      f = known.f;
      size = known.size > 0.0 ? known.size : size;
    }
    inside[t] = f < 0.0;
    vote[t] = static_cast<float> (f / size);
    cost[t] = bounding ? 10.0f : static_cast<float> (std::abs (g) / (count * std::max (longest, 1e-300)));
  }
  // Where the circumcentre lies almost in every vertex's tangent plane the vote says nothing (measured: a
  // tetrahedron over a box's top face, its three vertices on the face's edges with the side faces' normals,
  // voted inside at 0.01): such tetrahedra take the label their decided neighbours agree on, surest first.
  std::vector<char> decided (m, 0);
  std::vector<int> open;
  for (int t = 0; t < m; ++t)
    if (dt.alive (t))
    {
      decided[t] = std::abs (vote[t]) >= kSureVote;
      if (!decided[t])
        open.push_back (t);
    }
  for (bool progress = true; progress && !open.empty ();)
  {
    progress = false;
    std::vector<int> still;
    std::vector<std::pair<int, char>> now;
    for (const int t : open)
    {
      float sum = 0.0f;
      for (const int u : dt.neighbours (t))
        if (u >= 0 && decided[u])
          sum += inside[u] ? -std::max (std::abs (vote[u]), kSureVote) : std::max (std::abs (vote[u]), kSureVote);
      if (sum != 0.0f)
        now.push_back ({t, sum < 0.0f});
      else
        still.push_back (t);
    }
    for (const auto &[t, in] : now)
    {
      inside[t] = in;
      decided[t] = 1;
      progress = true;
    }
    open.swap (still);
  }
}

// Whether the points around DT vertex v have a border there (see kRimGap). Unsure (too few points) is a rim.
bool RestrictedDelaunay::nearRim (int v) const
{
  const Eigen::Vector3f x = dt.position (v).cast<float> ();
  thread_local std::vector<int> near;
  sample_index->nearestWithin (x, kRimNeighbours, kRimReach * radius[v], near);
  if (near.size () < static_cast<std::size_t> (kRimPoints))
    return true;
  Eigen::Vector3f mean = Eigen::Vector3f::Zero ();
  for (const int j : near)
    mean += point_normal[j];
  if (!(mean.norm () > 0.0f))
    return true;
  mean.normalize ();
  Eigen::Matrix3f scatter = Eigen::Matrix3f::Zero ();
  for (const int j : near)
  {
    if (point_normal[j].dot (mean) < kRimCrease)
      return false;  // a crease's two faces, not a border
    scatter.noalias () += point_normal[j] * point_normal[j].transpose ();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> spread;
  spread.computeDirect (scatter / static_cast<float> (near.size ()));
  if (spread.eigenvalues ()[1] > kRimSpread)
    return false;  // normals of more than one face
  const Eigen::Vector3f u = mean.unitOrthogonal (), w = mean.cross (u);
  thread_local std::vector<double> angle;
  angle.clear ();
  for (const int j : near)
  {
    const Eigen::Vector3f d = points[j] - x;
    if (d.squaredNorm () > 0.0f)
      angle.push_back (std::atan2 (static_cast<double> (d.dot (w)), static_cast<double> (d.dot (u))));
  }
  if (angle.size () < static_cast<std::size_t> (kRimPoints))
    return true;
  return widestAngularGap (angle) > kRimGap;
}

// The outside tetrahedra joined to outside tetrahedron seed through faces, seed first, each marked 1 in
// \a marked (those marked already are not entered).
std::vector<int> RestrictedDelaunay::outsideRegion (int seed, std::vector<char> &marked) const
{
  std::vector<int> members{seed};
  marked[seed] = 1;
  for (std::size_t i = 0; i < members.size (); ++i)
    for (const int u : dt.neighbours (members[i]))
      if (u >= 0 && !marked[u] && !inside[u])
      {
        marked[u] = 1;
        members.push_back (u);
      }
  return members;
}

// Outside tetrahedra that the outside (those at the bounding vertices) cannot reach are pockets within the
// solid: inside. And the inside reaches the bounding vertices only where the surface is open (behind a single
// range scan, a whole side of them): a few inside tetrahedra there, joined to no others at the bounding
// vertices, are a wrong vote on the hull (measured: one on fandisk's, which left a triangle's hole).
void RestrictedDelaunay::carve ()
{
  const int m = dt.tetCapacity ();
  {
    std::vector<int> group (m, -1);
    for (int seed = 0; seed < m; ++seed)
    {
      if (!dt.alive (seed) || !inside[seed] || boundingCount (seed) == 0 || group[seed] >= 0)
        continue;
      std::vector<int> members{seed};
      group[seed] = seed;
      for (std::size_t i = 0; i < members.size (); ++i)
        for (const int u : dt.neighbours (members[i]))
          if (u >= 0 && inside[u] && boundingCount (u) > 0 && group[u] < 0)
          {
            group[u] = seed;
            members.push_back (u);
          }
      // An open side meets the surface where the points have a border: inside tetrahedra at the bounding
      // vertices with none of their vertices at one are the points' planes continued past a sharp crease
      // (fandisk at 0.2 % noise: a sliver along its acute crease left open) or over a hole, a wrong vote.
      bool open_side = false;
      for (std::size_t i = 0; members.size () >= kMinOpenSide && i < members.size () && !open_side; ++i)
        for (const int v : dt.tet (members[i]))
          if (real (v) && nearRim (v))
          {
            open_side = true;
            break;
          }
      if (!open_side)
        for (const int t : members)
          inside[t] = 0;
    }
  }
  // Outside regions that the outside does not reach are wrong votes within the solid, unless they lie within a
  // cavity (turnCavities): enclosed by an even number of closed surfaces, two at least. (Before: unless a
  // cavity's wall was what most of their tetrahedra lay nearest to; in a hollow ball holding a smaller ball the
  // cavity's tetrahedra lie nearer the small ball about as often, and the vote filled the cavity on 4 of 5
  // samples whose points differed by their rounding to 6 decimals.)
  for (const std::vector<int> &members : pockets ())
  {
    std::size_t in_cavity = 0, probes = 0;
    const std::size_t stride = std::max<std::size_t> (1, members.size () / kWindingProbes);
    for (std::size_t i = 0; any_cavity && i < members.size (); i += stride, ++probes)
    {
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
      for (const int v : dt.tet (members[i]))
        centroid += dt.position (v);
      const int enclosing = enclosingSurfaces ((centroid / 4.0).cast<float> ());
      in_cavity += enclosing >= 2 && enclosing % 2 == 0;
    }
    if (2 * in_cavity <= probes)
      for (const int t : members)
        inside[t] = 1;
  }
}

// The pockets: the outside regions that do not reach the bounding vertices, each from its lowest tetrahedron.
std::vector<std::vector<int>> RestrictedDelaunay::pockets () const
{
  const int m = dt.tetCapacity ();
  std::vector<std::vector<int>> out;
  std::vector<char> marked (m, 0);
  for (int t = 0; t < m; ++t)
    if (dt.alive (t) && !inside[t] && !marked[t])
    {
      std::vector<int> members = outsideRegion (t, marked);
      if (std::none_of (members.begin (), members.end (), [&] (int u) { return boundingCount (u) > 0; }))
        out.push_back (std::move (members));
    }
  return out;
}

// makeManifold settles each vertex's star by flipping groups of tetrahedra around it; a group that the solid
// encloses, flipped outside, is a bubble no vote asked for (measured: the plate at 1 % noise, 20 % outliers,
// tolerance 0.005, seed 1: a pocket of 14 tetrahedra in every round, a second component). The cavities carve kept
// stay; a new pocket is filled, fixed, and the stars around it settled again.
void RestrictedDelaunay::makeManifoldOpeningNoPocket ()
{
  std::vector<char> cavity (dt.tetCapacity (), 0);
  for (const auto &members : pockets ())
    for (const int t : members)
      cavity[t] = 1;
  makeManifold ();
  for (int pass = 0; pass < kPocketPasses; ++pass)
  {
    bool filled = false;
    for (const auto &members : pockets ())
    {
      if (std::any_of (members.begin (), members.end (), [&] (int u) { return cavity[u] != 0; }))
        continue;
      for (const int u : members)
        inside[u] = fixed[u] = 1;
      filled = true;
    }
    if (!filled)
      return;
    makeManifold ();
  }
}

// The outside, grown again from one tetrahedron of each of its regions, emptiest first (farthest from every
// point), taking a tetrahedron only where it meets the grown part in a disk of its own faces (a simple
// tetrahedron): the grown part stays a ball, so its surface gains no handle. Where two fronts meet, the
// tetrahedron that would join them is taken only in empty space, kTunnelNoise noise deviations from every point
// (the hole of a ring, the gap between objects, the far side of the hull); nearer, it is a tunnel that the
// points' planes voted open through a thin part as thick as the noise, and stays inside. Grown emptiest first,
// the fronts meet at the narrowest point of such a tunnel. Of what the growth leaves, only the plugs of tunnels
// and the groups whose return would pinch the surface stay inside (restoreAllButPlugs). Only on a closed surface,
// and only given the scan's noise.
void RestrictedDelaunay::keepTopology ()
{
  const float open_space = static_cast<float> (kTunnelNoise * o.noise_deviation);
  if (!(open_space > 0.0f))
    return;  // unknown noise: the votes' topology stands
  const int m = dt.tetCapacity ();
  for (int t = 0; t < m; ++t)
    if (dt.alive (t) && inside[t] && boundingCount (t) > 0)
      return;  // an open surface (a range scan's): no solid for a tunnel to pass through, and its gaps are real
  std::vector<char> grown (m, 0), region (m, 0);  // region: 1 the one being grown, 2 grown before
  std::vector<float> emptiness (m, 0.0f);
  std::vector<int> vertex_touched (dt.vertexCount (), 0);
  std::priority_queue<std::pair<float, int>> frontier;
  std::vector<int> left;
  auto add = [&] (int t) {
    grown[t] = 1;
    for (const int v : dt.tet (t))
      ++vertex_touched[v];
    for (const int u : dt.neighbours (t))
      if (u >= 0 && region[u] == 1 && !grown[u])
        frontier.push ({emptiness[u], u});
  };
  // Simple: the grown part meets it in one, two or three of its faces and in nothing else (the corner off a
  // single face, or the edge off two, untouched).
  auto simple = [&] (int t) {
    const auto &q = dt.tet (t);
    const auto &nb = dt.neighbours (t);
    int shared[4], count = 0;
    for (int i = 0; i < 4; ++i)
      if (nb[i] >= 0 && grown[nb[i]])
        shared[count++] = i;
    if (count == 3)
      return true;
    if (count == 1)
      return vertex_touched[q[shared[0]]] == 0;
    if (count == 2)  // around the edge between the corners off the shared faces, no grown tetrahedron
      return !ringGrown (t, shared[0], shared[1], grown);
    return false;
  };
  for (int seed = 0; seed < m; ++seed)
  {
    if (!dt.alive (seed) || inside[seed] || region[seed])
      continue;
    const std::vector<int> members = outsideRegion (seed, region);
    // The distance from the centroid to the nearest point; at the bounding vertices, far out, unbounded.
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
    for (std::size_t i = 0; i < members.size (); ++i)
    {
      const int t = members[i];
      if (boundingCount (t) > 0)
      {
        emptiness[t] = std::numeric_limits<float>::max ();
        continue;
      }
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
      for (const int v : dt.tet (t))
        centroid += dt.position (v);
      const Eigen::Vector3f c = (centroid / 4.0).cast<float> ();
      thread_local std::vector<int> near;
      sample_index->nearest (c, 1, near);
      emptiness[t] = near.empty () ? std::numeric_limits<float>::max () : (points[near[0]] - c).norm ();
    }
    int start = members[0];
    for (const int t : members)
      if (emptiness[t] > emptiness[start])
        start = t;
    add (start);
    while (!frontier.empty ())
    {
      const int t = frontier.top ().second;
      frontier.pop ();
      if (!grown[t] && (simple (t) || emptiness[t] >= open_space))
        add (t);
    }
    for (const int t : members)
    {
      region[t] = 2;
      if (!grown[t])
      {
        inside[t] = 1;
        left.push_back (t);
      }
    }
  }
  std::sort (left.begin (), left.end ());  // the groups decided in tetrahedron order
  // Groups whose return would pinch the surface are left to the 1-ring repair, as the votes had them, unless
  // keeping them inside makes a surface of fewer handles: the repair mends a pinch by opening it or by closing
  // it, and where the growth closed a tunnel the opening is the handle again (measured: the thin plate at 1 %
  // noise, tolerance 0.0005, Euler 2 from the growth, -8 after the repair of 163 pinched edges); where the votes
  // bridged a concave gap far from the points (fandisk, 0.5 % noise: the growth's Euler -4), the pinch is where
  // the repair cuts the bridge.
  const std::vector<char> grown_inside = inside;
  if (!restoreAllButPlugs (left, true))
    return;  // no pinch: the same labelling either way
  const std::vector<char> without_pinches = inside;
  const long handles_without = handlesAfterRepair ();
  inside = grown_inside;
  restoreAllButPlugs (left, false);
  if (handles_without < handlesAfterRepair ())
    inside = without_pinches;
}

// Whether a marked tetrahedron other than t has the edge of t between its corners i and j: the ring of
// tetrahedra around that edge, walked both ways from t through the faces that hold it.
bool RestrictedDelaunay::ringGrown (int t, int i, int j, const std::vector<char> &marked) const
{
  const int a = dt.tet (t)[i], b = dt.tet (t)[j];
  for (int side = 0; side < 2; ++side)
  {
    int previous = -1, current = t;
    for (;;)
    {
      // Of current's two faces with a and b, the one not back towards previous (leaving t: the first on side
      // 0, the second on side 1).
      const auto &q = dt.tet (current);
      int next = -1, faces_seen = 0;
      for (int f = 0; f < 4; ++f)
      {
        if (q[f] == a || q[f] == b)
          continue;
        const int u = dt.neighbours (current)[f];
        if (previous < 0 ? faces_seen++ == side : u != previous)
        {
          next = u;
          break;
        }
      }
      if (next == t)
        return false;  // round the whole ring
      if (next < 0)
        break;  // the hull: the other way round from t
      if (marked[next])
        return true;
      previous = current;
      current = next;
    }
  }
  return false;
}

// The tetrahedra keepTopology left inside, by groups joined through faces: a group that plugs a tunnel stays; one
// that joins two parts of the solid across the outside (where the fronts met around a part: a bridge, a handle
// of its own) or changes nothing goes back outside. The surface's Euler characteristic decides, taken over the
// faces, edges and vertices at the group's corners with the group inside and outside: outside, a plug's is 2
// lower (a tunnel), a bridge's 2 higher.
bool RestrictedDelaunay::restoreAllButPlugs (const std::vector<int> &left, bool keep_pinches)
{
  const int m = dt.tetCapacity ();
  std::vector<int> group_of (m, -1), stamp (m, -1);
  std::vector<int> vertex_stamp (dt.vertexCount (), -1);
  std::vector<char> is_left (m, 0);
  for (const int t : left)
    is_left[t] = 1;
  std::vector<int> members, corners, around, star_tets, plugs;
  Star corner_star;
  bool tunnel_found = false, pinch_kept = false;
  auto faceKey = [] (int a, int b, int c) {
    if (a > b) std::swap (a, b);
    if (b > c) std::swap (b, c);
    if (a > b) std::swap (a, b);
    return std::array<int, 3>{a, b, c};
  };
  for (const int seed : left)
  {
    if (group_of[seed] >= 0)
      continue;
    members.assign (1, seed);
    group_of[seed] = seed;
    for (std::size_t i = 0; i < members.size (); ++i)
      for (const int u : dt.neighbours (members[i]))
        if (u >= 0 && is_left[u] && group_of[u] < 0)
        {
          group_of[u] = seed;
          members.push_back (u);
        }
    corners.clear ();
    for (const int t : members)
      for (const int v : dt.tet (t))
        if (real (v) && vertex_stamp[v] != seed)
        {
          vertex_stamp[v] = seed;
          corners.push_back (v);
        }
    around.clear ();
    for (const int v : corners)
    {
      tetsAround (v, star_tets);
      for (const int t : star_tets)
      {
        star_mark[t] = -1;
        if (stamp[t] != seed)
        {
          stamp[t] = seed;
          around.push_back (t);
        }
      }
    }
    // The surface's faces, edges and vertices at the corners, with the group inside (as now) and outside.
    auto euler = [&] (bool group_inside) {
      auto label = [&] (int t) { return t < 0 ? false : (group_of[t] == seed ? group_inside : inside[t] != 0); };
      std::unordered_set<std::uint64_t> edges;
      std::set<std::array<int, 3>> faces;
      std::unordered_set<int> vertices;
      for (const int t : around)
        for (int f = 0; f < 4; ++f)
        {
          const auto &q = dt.tet (t);
          int c[3], k = 0;
          for (int j = 0; j < 4; ++j)
            if (j != f)
              c[k++] = q[j];
          if (!real (c[0]) || !real (c[1]) || !real (c[2]))
            continue;
          if (vertex_stamp[c[0]] != seed && vertex_stamp[c[1]] != seed && vertex_stamp[c[2]] != seed)
            continue;
          if (label (t) == label (dt.neighbours (t)[f]))
            continue;
          faces.insert (faceKey (c[0], c[1], c[2]));
          for (int j = 0; j < 3; ++j)
          {
            const int a = c[j], b = c[(j + 1) % 3];
            if (vertex_stamp[a] == seed || vertex_stamp[b] == seed)
              edges.insert (edgeKey (a, b));
            if (vertex_stamp[a] == seed)
              vertices.insert (a);
          }
        }
      return static_cast<long> (vertices.size ()) - static_cast<long> (edges.size ()) +
             static_cast<long> (faces.size ());
    };
    // Whether, with the group outside, the surface is a disk at each of its corners (star: the grown labelling's
    // surface is one, the growth took simple tetrahedra only).
    auto manifoldOutside = [&] () {
      for (const int t : members)
        inside[t] = 0;
      bool manifold = true;
      for (std::size_t i = 0; i < corners.size () && manifold; ++i)
      {
        star (corners[i], corner_star);
        manifold = corner_star.manifold;
      }
      for (const int t : members)
        inside[t] = 1;
      return manifold;
    };
    // Outside, the group must join the outside, not make a bubble within the solid, nor leave the surface
    // touching itself at an edge or a corner (measured: the 1-ring repair of such pinches opened handles, the
    // thin plate at 1 % noise closed with Euler -8 at tolerance 0.0005 where the grown labelling's was 2).
    bool joins = false;
    for (const int t : members)
      for (const int u : dt.neighbours (t))
        joins = joins || (u >= 0 && !inside[u]);
    if (!joins)
      continue;
    const long change = euler (false) - euler (true);
    const bool manifold = !keep_pinches || manifoldOutside ();
    pinch_kept = pinch_kept || !manifold;
    if (change >= 0 && manifold)
      for (const int t : members)
        inside[t] = 0;
    else if (manifold)
    {
      plugs.push_back (seed);
      tunnel_found = tunnel_found || change <= -2;
    }
  }
  // A group whose surface would only touch itself (a pinch, -1) plugs a tunnel only where the votes opened whole
  // ones (-2) too: a part as thin as the noise. Elsewhere the pinch is the 1-ring repair's, as without the noise.
  if (!tunnel_found)
  {
    std::vector<char> plug (m, 0);
    for (const int g : plugs)
      plug[g] = 1;
    for (const int t : left)
      if (plug[group_of[t]])
        inside[t] = 0;
  }
  return pinch_kept;
}

// The handles and components of the surface the 1-ring repair would make of the labelling now, as
// 2 x components - Euler characteristic (twice the summed genus); the labelling and the repair's counts are left
// as they were.
long RestrictedDelaunay::handlesAfterRepair ()
{
  const std::vector<char> inside_before = inside, fixed_before = fixed;
  const std::vector<std::uint8_t> flips_before = flips;
  const std::size_t repaired = mesh.repaired_vertices, unrepaired = mesh.unrepaired_vertices;
  makeManifoldOpeningNoPocket ();
  extract ();
  std::unordered_set<std::uint64_t> edges;
  std::vector<int> root (dt.vertexCount (), -1);
  auto find = [&] (int v) {
    while (root[v] != v)
      v = root[v] = root[root[v]];
    return v;
  };
  long vertices = 0;
  for (const Triangle &t : tris)
    for (int e = 0; e < 3; ++e)
    {
      edges.insert (edgeKey (t[e], t[(e + 1) % 3]));
      if (root[t[e]] < 0)
      {
        root[t[e]] = t[e];
        ++vertices;
      }
    }
  long components = vertices;
  for (const Triangle &t : tris)
    for (int e = 1; e < 3; ++e)
    {
      const int a = find (t[0]), b = find (t[e]);
      if (a != b)
      {
        root[a] = b;
        --components;
      }
    }
  inside = inside_before;
  fixed = fixed_before;
  flips = flips_before;
  mesh.repaired_vertices = repaired;
  mesh.unrepaired_vertices = unrepaired;
  const long euler = vertices - static_cast<long> (edges.size ()) + static_cast<long> (tris.size ());
  return 2 * components - euler;
}

void RestrictedDelaunay::tetsAround (int v, std::vector<int> &tets) const
{
  tets.clear ();
  const int first = dt.tetOf (v);
  tets.push_back (first);
  star_mark[first] = 0;
  for (std::size_t i = 0; i < tets.size (); ++i)
  {
    const int t = tets[i];
    for (int f = 0; f < 4; ++f)
    {
      if (dt.tet (t)[f] == v)
        continue;
      const int u = dt.neighbours (t)[f];
      if (u >= 0 && star_mark[u] < 0)
      {
        star_mark[u] = static_cast<int> (tets.size ());
        tets.push_back (u);
      }
    }
  }
}

// The tetrahedra around v, their groups (joined through faces at v when their labels agree) and the surface
// faces on each edge at v. The surface is a disk around v exactly when there is at most one group of each label
// and every edge has no or two faces.
void RestrictedDelaunay::star (int v, Star &s) const
{
  tetsAround (v, s.tets);
  auto &mark = star_mark;
  // Groups by union-find over the faces at v.
  const int k = static_cast<int> (s.tets.size ());
  std::vector<int> parent (k);
  std::iota (parent.begin (), parent.end (), 0);
  auto root = [&] (int x) {
    while (parent[x] != x)
      x = parent[x] = parent[parent[x]];
    return x;
  };
  s.edge_faces.clear ();
  s.faces.clear ();
  auto countEdge = [&] (int w) {
    for (auto &e : s.edge_faces)
      if (e.first == w)
      {
        ++e.second;
        return;
      }
    s.edge_faces.push_back ({w, 1});
  };
  for (int i = 0; i < k; ++i)
  {
    const int t = s.tets[i];
    for (int f = 0; f < 4; ++f)
    {
      if (dt.tet (t)[f] == v)
        continue;
      const int u = dt.neighbours (t)[f];
      if (u < 0)
        continue;
      const int j = mark[u];
      if (inside[t] == inside[u])
      {
        const int a = root (i), b = root (j);
        if (a != b)
          parent[a] = b;
      }
      else if (inside[t])
      {
        int others[2], count = 0;
        for (int e = 0; e < 4; ++e)
          if (e != f && dt.tet (t)[e] != v)
            others[count++] = dt.tet (t)[e];
        if (real (others[0]) && real (others[1]))
        {
          countEdge (others[0]);
          countEdge (others[1]);
          s.faces.push_back ({others[0], others[1]});
        }
      }
    }
  }
  s.component.assign (k, -1);
  s.component_inside.clear ();
  for (int i = 0; i < k; ++i)
  {
    const int r = root (i);
    if (s.component[r] < 0)
    {
      s.component[r] = static_cast<int> (s.component_inside.size ());
      s.component_inside.push_back (inside[s.tets[i]]);
    }
    s.component[i] = s.component[r];
  }
  for (const int t : s.tets)
    mark[t] = -1;
  // The real surface at v (faces through bounding vertices are never kept) must be one fan, open or closed,
  // with no edge in more than two faces.
  int fans = static_cast<int> (s.faces.size ());
  std::vector<int> fan (s.faces.size ());
  std::iota (fan.begin (), fan.end (), 0);
  auto top = [&] (int x) {
    while (fan[x] != x)
      x = fan[x] = fan[fan[x]];
    return x;
  };
  for (std::size_t a = 0; a < s.faces.size (); ++a)
    for (std::size_t b = a + 1; b < s.faces.size (); ++b)
      if (s.faces[a].first == s.faces[b].first || s.faces[a].first == s.faces[b].second ||
          s.faces[a].second == s.faces[b].first || s.faces[a].second == s.faces[b].second)
      {
        const int x = top (static_cast<int> (a)), y = top (static_cast<int> (b));
        if (x != y)
        {
          fan[x] = y;
          --fans;
        }
      }
  s.manifold = fans <= 1;
  for (const auto &e : s.edge_faces)
    s.manifold = s.manifold && e.second <= 2;
}

// (16)-(18) for the surface faces around v: D = |n(v) . N| of their area-weighted normal, and their fairness
// sum (l_j / theta_j) / sum (1 / theta_j), l_j the ratio of a face's longest to shortest edge, theta_j its area.
void RestrictedDelaunay::ringQuality (int v, const Star &s, float &deviation, float &fairness) const
{
  Eigen::Vector3d sum = Eigen::Vector3d::Zero ();
  double weighted = 0.0, weights = 0.0;
  for (const int t : s.tets)
  {
    if (!inside[t])
      continue;
    for (int f = 0; f < 4; ++f)
    {
      const int u = dt.neighbours (t)[f];
      if (dt.tet (t)[f] == v || u < 0 || inside[u])
        continue;
      const auto &q = dt.tet (t);
      if (!real (q[kFace[f][0]]) || !real (q[kFace[f][1]]) || !real (q[kFace[f][2]]))
        continue;
      const Eigen::Vector3d a = dt.position (q[kFace[f][0]]), b = dt.position (q[kFace[f][1]]),
                            c = dt.position (q[kFace[f][2]]);
      const Eigen::Vector3d an = areaNormal (a, b, c);
      const double area = 0.5 * an.norm ();
      if (!(area > 0.0))
        continue;
      sum += an;
      const double ab = (b - a).norm (), bc = (c - b).norm (), ca = (a - c).norm ();
      const double ratio = std::max ({ab, bc, ca}) / std::max (std::min ({ab, bc, ca}), 1e-300);
      weighted += ratio / area;
      weights += 1.0 / area;
    }
  }
  deviation = sum.squaredNorm () > 0.0 ? static_cast<float> (std::abs (normal[v].cast<double> ().dot (sum.normalized ()))) : 0.0f;
  fairness = weights > 0.0 ? static_cast<float> (weighted / weights) : std::numeric_limits<float>::infinity ();
}

// The tetrahedra around edge v-w in cyclic order, cut into runs of equal label.
std::vector<int> RestrictedDelaunay::edgeSectors (int v, int w, std::vector<std::vector<int>> &sectors) const
{
  std::vector<int> ring;
  sectors.clear ();
  // A first tetrahedron with both: search v's star.
  int first = -1;
  {
    std::vector<int> stack{dt.tetOf (v)}, seen{dt.tetOf (v)};
    while (!stack.empty () && first < 0)
    {
      const int t = stack.back ();
      stack.pop_back ();
      const auto &q = dt.tet (t);
      if (std::find (q.begin (), q.end (), w) != q.end ())
      {
        first = t;
        break;
      }
      for (int f = 0; f < 4; ++f)
      {
        const int u = dt.neighbours (t)[f];
        if (q[f] != v && u >= 0 && std::find (seen.begin (), seen.end (), u) == seen.end ())
        {
          seen.push_back (u);
          stack.push_back (u);
        }
      }
    }
  }
  if (first < 0)
    return ring;
  // Walk around the edge: from a tetrahedron, cross one of the two faces that hold v and w, never going back.
  int previous = -1, t = first;
  do
  {
    ring.push_back (t);
    const auto &q = dt.tet (t);
    int next = -1;
    for (int f = 0; f < 4 && next < 0; ++f)
      if (q[f] != v && q[f] != w)
      {
        const int u = dt.neighbours (t)[f];
        if (u != previous && u >= 0)
          next = u;
      }
    previous = t;
    t = next;
  } while (t >= 0 && t != first && ring.size () < 4096);
  // Runs of equal label, the last joined to the first when they agree.
  std::size_t start = 0;
  while (start < ring.size () && inside[ring[start]] == inside[ring[(start + ring.size () - 1) % ring.size ()]])
    ++start;
  if (start == ring.size ())
    return ring;  // one label all round
  for (std::size_t i = 0; i < ring.size (); ++i)
  {
    const int x = ring[(start + i) % ring.size ()];
    if (sectors.empty () || inside[sectors.back ().front ()] != inside[x])
      sectors.emplace_back ();
    sectors.back ().push_back (x);
  }
  return ring;
}

// Where the boundary is not a disk around a vertex, the labels of some tetrahedra around it change: the
// candidates are each group of the vertex's star (when its label has several) and each run of tetrahedra
// around an edge with four or more faces. A candidate that leaves a disk passing (17) is taken first, the
// cheapest within twice the cheapest such and then the fairest (18); otherwise the cheapest. A tetrahedron
// changes at most twice; a vertex no candidate mends has its star filled (or emptied, if it reaches the
// bounding vertices), for good, which ends every loop. No tetrahedron at the bounding vertices turns inside here:
// that opens the surface, and carve alone decides where it is open (at a rim of the points). A vertex's star with
// such a tetrahedron inside counts as a disk when its fan is open, so the repair took that for a mend: a 4-edge
// hole at a box corner (1 % noise, 20 % outliers, seed 10, tolerance 0.0005).
void RestrictedDelaunay::makeManifold ()
{
  const int n = dt.vertexCount ();
  std::deque<int> queue;
  std::vector<char> queued (n, 0);
  for (int v = DelaunayTetrahedralisation::kBoundingVertices; v < n; ++v)
  {
    queue.push_back (v);
    queued[v] = 1;
  }
  Star s, trial;
  std::vector<char> repaired (n, 0), failed (n, 0);
  auto push = [&] (int t) {
    for (const int w : dt.tet (t))
      if (real (w) && !queued[w])
      {
        queued[w] = 1;
        queue.push_back (w);
      }
  };
  while (!queue.empty ())
  {
    const int v = queue.front ();
    queue.pop_front ();
    queued[v] = 0;
    for (int attempt = 0; attempt < 12; ++attempt)
    {
      star (v, s);
      if (s.manifold)
      {
        failed[v] = 0;
        break;
      }
      repaired[v] = 1;
      // Candidates.
      std::vector<std::vector<int>> candidates;
      {
        int groups_in = 0, groups_out = 0;
        for (const char in : s.component_inside)
          (in ? groups_in : groups_out) += 1;
        for (std::size_t g = 0; g < s.component_inside.size (); ++g)
          if ((s.component_inside[g] ? groups_in : groups_out) > 1)
          {
            candidates.emplace_back ();
            for (std::size_t i = 0; i < s.tets.size (); ++i)
              if (s.component[i] == static_cast<int> (g))
                candidates.back ().push_back (s.tets[i]);
          }
        std::vector<std::vector<int>> sectors;
        for (const auto &e : s.edge_faces)
          if (e.second > 2)
          {
            edgeSectors (v, e.first, sectors);
            for (auto &sector : sectors)
              candidates.push_back (std::move (sector));
          }
        // Two fans joined through faces that are not kept (at the bounding vertices): any one tetrahedron.
        if (candidates.empty ())
          for (const int t : s.tets)
            candidates.push_back ({t});
      }
      int best = -1;
      bool best_good = false;
      float best_cost = std::numeric_limits<float>::infinity (), best_fair = best_cost;
      std::vector<float> costs (candidates.size ()), fairs (candidates.size ());
      std::vector<char> goods (candidates.size (), 0);
      for (std::size_t c = 0; c < candidates.size (); ++c)
      {
        float total = 0.0f;
        bool allowed = true;
        for (const int t : candidates[c])
        {
          allowed = allowed && !fixed[t] && flips[t] < 2 && (inside[t] || boundingCount (t) == 0);
          total += cost[t];
        }
        costs[c] = allowed ? total : std::numeric_limits<float>::infinity ();
        if (!allowed)
          continue;
        for (const int t : candidates[c])
          inside[t] = !inside[t];
        star (v, trial);
        float deviation = 0.0f, fairness = std::numeric_limits<float>::infinity ();
        if (trial.manifold)
          ringQuality (v, trial, deviation, fairness);
        for (const int t : candidates[c])
          inside[t] = !inside[t];
        goods[c] = trial.manifold && deviation >= kMinRingDeviation;
        fairs[c] = fairness;
      }
      float cheapest_good = std::numeric_limits<float>::infinity ();
      for (std::size_t c = 0; c < candidates.size (); ++c)
        if (goods[c])
          cheapest_good = std::min (cheapest_good, costs[c]);
      for (std::size_t c = 0; c < candidates.size (); ++c)
      {
        if (!std::isfinite (costs[c]))
          continue;
        if (std::isfinite (cheapest_good))
        {
          if (!goods[c] || costs[c] > 2.0f * cheapest_good + 1e-6f)
            continue;
          if (!best_good || fairs[c] < best_fair)
          {
            best = static_cast<int> (c);
            best_good = true;
            best_fair = fairs[c];
          }
        }
        else if (costs[c] < best_cost)
        {
          best = static_cast<int> (c);
          best_cost = costs[c];
        }
      }
      if (best < 0)
      {
        // Nothing may change: settle the vertex by filling its star, or emptying it where the bounding
        // tetrahedron's own are in it, for good.
        bool reaches_out = false;
        for (const int t : s.tets)
          reaches_out = reaches_out || boundingCount (t) > 0;
        const char target = reaches_out ? 0 : 1;
        for (const int t : s.tets)
        {
          if (fixed[t] && inside[t] != target)
            continue;  // settled the other way already: left as it is
          if (inside[t] != target)
          {
            inside[t] = target;
            push (t);
          }
          fixed[t] = 1;
        }
        failed[v] = 1;
        continue;
      }
      for (const int t : candidates[best])
      {
        inside[t] = !inside[t];
        ++flips[t];
        push (t);
      }
    }
  }
  for (int v = DelaunayTetrahedralisation::kBoundingVertices; v < n; ++v)
  {
    mesh.repaired_vertices += repaired[v];
    if (failed[v])
    {
      star (v, s);
      mesh.unrepaired_vertices += !s.manifold;
    }
  }
}

// Components of the inside: a few tetrahedra apart from the solid are noise. So are small pockets of the
// outside within the solid (reaching no bounding vertex), which the manifold repair can leave after carve:
// each a closed bubble of a few faces (measured: 3DBenchy at tolerance 0.0002, nine single tetrahedra).
void RestrictedDelaunay::dropSmallComponents ()
{
  const int m = dt.tetCapacity ();
  for (const char label : {char (1), char (0)})
  {
    std::vector<int> part (m, -1);
    std::vector<double> area;
    std::vector<std::size_t> faces;
    std::vector<char> open;  // reaches a bounding vertex
    for (int seed = 0; seed < m; ++seed)
    {
      if (!dt.alive (seed) || inside[seed] != label || part[seed] >= 0)
        continue;
      const int c = static_cast<int> (area.size ());
      area.push_back (0.0);
      faces.push_back (0);
      open.push_back (0);
      std::vector<int> stack{seed};
      part[seed] = c;
      while (!stack.empty ())
      {
        const int t = stack.back ();
        stack.pop_back ();
        open[c] |= dt.touchesBoundingVertex (t);
        for (int f = 0; f < 4; ++f)
        {
          const int u = dt.neighbours (t)[f];
          if (u >= 0 && inside[u] == label)
          {
            if (part[u] < 0)
            {
              part[u] = c;
              stack.push_back (u);
            }
            continue;
          }
          const auto &q = dt.tet (t);
          const int a = q[kFace[f][0]], b = q[kFace[f][1]], d = q[kFace[f][2]];
          if (real (a) && real (b) && real (d))
          {
            area[c] += 0.5 * areaNormal (dt.position (a), dt.position (b), dt.position (d)).norm ();
            ++faces[c];
          }
        }
      }
    }
    const double largest = area.empty () ? 0.0 : *std::max_element (area.begin (), area.end ());
    for (int t = 0; t < m; ++t)
      if (part[t] >= 0 && (label || !open[part[t]]) &&
          (faces[part[t]] < kMinComponentTriangles || area[part[t]] < kMinClosedFragment * largest))
        inside[t] = !label;
  }
}

void RestrictedDelaunay::extract ()
{
  tris.clear ();
  tri_tet.clear ();
  border_edges.clear ();
  for (int t = 0; t < dt.tetCapacity (); ++t)
  {
    if (!dt.alive (t) || !inside[t])
      continue;
    for (int f = 0; f < 4; ++f)
    {
      const int u = dt.neighbours (t)[f];
      if (u >= 0 && inside[u])
        continue;
      const auto &q = dt.tet (t);
      const Triangle tri = {q[kFace[f][0]], q[kFace[f][1]], q[kFace[f][2]]};
      if (real (tri[0]) && real (tri[1]) && real (tri[2]))
      {
        tris.push_back (tri);
        tri_tet.push_back (4 * t + f);
      }
      else
        for (int e = 0; e < 3; ++e)
          if (real (tri[e]) && real (tri[(e + 1) % 3]))
            border_edges[edgeKey (tri[e], tri[(e + 1) % 3])] = 1;
    }
  }
}

// Each point's distance to the surface and its nearest triangle, among the triangles of its four nearest
// vertices.
void RestrictedDelaunay::measure ()
{
  const int n = dt.vertexCount ();
  // The faces of each vertex as compressed rows (first[v] .. first[v + 1] of face_list).
  std::vector<int> first (n + 1, 0), face_list (3 * tris.size ());
  for (const Triangle &t : tris)
    for (const int v : t)
      ++first[v + 1];
  std::partial_sum (first.begin (), first.end (), first.begin ());
  {
    std::vector<int> at (first.begin (), first.end () - 1);
    for (std::size_t t = 0; t < tris.size (); ++t)
      for (const int v : tris[t])
        face_list[at[v]++] = static_cast<int> (t);
  }
  const std::size_t count = points.size ();
  // A point whose nearest vertices and their faces are those of the last measure keeps its nearest face
  // and distance: after the first round most of them (refinement adds vertices in a few places).
  std::vector<std::uint64_t> signature (n, 0);
  for (const Triangle &t : tris)
  {
    const Corners k = cornersKey (t);
    const std::uint64_t h = CornersHash () (k) * 0xD6E8FEB86659FD93ull + static_cast<std::uint64_t> (k.second);
    for (const int v : t)
      signature[v] += h;
  }
  std::vector<char> again (count, 1);
  if (!face_signature.empty ())
  {
    std::unordered_map<Corners, int, CornersHash> index_of;
    index_of.reserve (tris.size ());
    for (std::size_t t = 0; t < tris.size (); ++t)
      index_of.emplace (cornersKey (tris[t]), static_cast<int> (t));
    for (std::size_t i = 0; i < count; ++i)
    {
      if (rows_changed[i] || point_corners[i] == kNoCorners)
        continue;
      bool same = true;
      for (int j = 0; j < kNearestVertices && same; ++j)
      {
        const int row = point_vertex[i * kNearestVertices + j];
        if (row < 0)
          continue;
        const int v = vertex_ids[row];
        same = static_cast<std::size_t> (v) < face_signature.size () && face_signature[v] == signature[v];
      }
      const auto found = same ? index_of.find (point_corners[i]) : index_of.end ();
      if (found != index_of.end ())
      {
        point_triangle[i] = found->second;
        again[i] = 0;
      }
    }
  }
  face_signature.swap (signature);
  point_distance.resize (count, std::numeric_limits<float>::infinity ());
  point_triangle.resize (count, -1);
  point_corners.resize (count, kNoCorners);
  std::fill (rows_changed.begin (), rows_changed.end (), 0);
  // Each triangle's bounding sphere (its centroid and farthest corner): a triangle whose sphere lies farther
  // than the best distance yet cannot be nearer, and most of the neighbouring vertices' faces are skipped so.
  std::vector<Eigen::Vector4d> bound (tris.size ());
  for (std::size_t t = 0; t < tris.size (); ++t)
  {
    const Eigen::Vector3d a = dt.position (tris[t][0]), b = dt.position (tris[t][1]), c = dt.position (tris[t][2]);
    const Eigen::Vector3d centroid = (a + b + c) / 3.0;
    const double r = std::sqrt (std::max ({(a - centroid).squaredNorm (), (b - centroid).squaredNorm (),
                                           (c - centroid).squaredNorm ()}));
    bound[t] << centroid, r * (1.0 + 1e-9) + 1e-12;  // (rounding: never skip a triangle that could tie)
  }
  // The triangles of given vertices, nearest first.
  auto nearestTriangle = [&] (std::size_t i, const int *vertices, int k) {
    const Eigen::Vector3d p = points[i].cast<double> ();
    double best = std::numeric_limits<double>::infinity (), best_root = best;
    int best_t = -1;
    for (int j = 0; j < k; ++j)
    {
      if (vertices[j] < 0)
        continue;
      for (int at = first[vertices[j]]; at < first[vertices[j] + 1]; ++at)
      {
        const int t = face_list[at];
        const double reach = bound[t][3] + best_root;  // (beyond it the whole triangle is farther than best)
        if ((p - bound[t].head<3> ()).squaredNorm () > reach * reach)
          continue;
        const double d = squaredDistanceToTriangle (p, dt.position (tris[t][0]), dt.position (tris[t][1]),
                                                    dt.position (tris[t][2]));
        // (Ties, common where the nearest is a shared corner or edge, go by the corners, which unlike the
        // index are the same in every round.)
        if (d < best || (d == best && cornersKey (tris[t]) < cornersKey (tris[best_t])))
        {
          best = d;
          best_root = std::sqrt (d);
          best_t = t;
        }
      }
    }
    point_distance[i] = static_cast<float> (std::sqrt (best));
    point_triangle[i] = best_t;
    point_corners[i] = best_t >= 0 ? cornersKey (tris[best_t]) : kNoCorners;
  };
  // First the point's nearest vertices of this round's search (nearestVertices), then, for the few whose
  // nearest vertices all left the surface, the nearest ones that are on it.
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
  for (std::size_t i = 0; i < count; ++i)
  {
    if (!again[i])
      continue;
    int vertices[kNearestVertices];
    for (int j = 0; j < kNearestVertices; ++j)
    {
      const int row = point_vertex[i * kNearestVertices + j];
      vertices[j] = row < 0 ? -1 : vertex_ids[row];
    }
    nearestTriangle (i, vertices, kNearestVertices);
  }
  std::vector<std::size_t> lost;
  for (std::size_t i = 0; i < count; ++i)
    if (point_triangle[i] < 0)
      lost.push_back (i);
  if (lost.empty () || tris.empty ())
    return;
  std::vector<int> used;
  std::vector<float> xyz, query;
  for (int v = 0; v < n; ++v)
    if (first[v + 1] > first[v])
    {
      used.push_back (v);
      const Eigen::Vector3f p = dt.position (v).cast<float> ();
      xyz.insert (xyz.end (), {p.x (), p.y (), p.z ()});
    }
  for (const std::size_t i : lost)
    query.insert (query.end (), {points[i].x (), points[i].y (), points[i].z ()});
  std::vector<int> nearest;
  std::vector<float> d2;
  nearestTargets (xyz, query, kNearestVertices, o.threads, nearest, d2);
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
  for (std::size_t l = 0; l < lost.size (); ++l)
  {
    int vertices[kNearestVertices];
    for (int j = 0; j < kNearestVertices; ++j)
    {
      const int row = nearest[l * kNearestVertices + j];
      vertices[j] = row < 0 ? -1 : used[row];
    }
    nearestTriangle (lost[l], vertices, kNearestVertices);
    point_corners[lost[l]] = kNoCorners;  // (found among vertices elsewhere, whose faces may change)
  }
}

// Where the signed distance vanishes on the dual Voronoi edge of \a triangle (between the circumcentres of its
// two tetrahedra), or failing a change of sign there, on the line through its centroid along its normal.
bool RestrictedDelaunay::fillVertex (int triangle, Eigen::Vector3f &vertex) const
{
  const int t = tri_tet[triangle] / 4, f = tri_tet[triangle] % 4, u = dt.neighbours (t)[f];
  const Triangle &tri = tris[triangle];
  const Eigen::Vector3d a = dt.position (tri[0]), b = dt.position (tri[1]), c = dt.position (tri[2]);
  const Eigen::Vector3d centroid = (a + b + c) / 3.0, n = areaNormal (a, b, c).normalized ();
  const double size = std::max ({(a - centroid).norm (), (b - centroid).norm (), (c - centroid).norm ()});
  std::vector<int> near;
  auto zero = [&] (Eigen::Vector3d lo, Eigen::Vector3d hi) {
    double f_lo = signedDistance (lo, near), f_hi = signedDistance (hi, near);
    if (!(f_lo < 0.0 && f_hi > 0.0))
      return false;
    for (int step = 0; step < 30; ++step)
    {
      const Eigen::Vector3d mid = 0.5 * (lo + hi);
      (signedDistance (mid, near) < 0.0 ? lo : hi) = mid;
    }
    const Eigen::Vector3d found = 0.5 * (lo + hi);
    // Farther from the face than the face is large, the zero is the planes of points elsewhere continued
    // into the gap, not the surface over the hole (measured: spikes from the see-through curl of a single
    // dragon scan, test/data/dragonStandRight_0.ply).
    if ((found - centroid).norm () > size)
      return false;
    vertex = found.cast<float> ();
    return true;
  };
  if (u >= 0 && !dt.touchesBoundingVertex (t) && !dt.touchesBoundingVertex (u))
  {
    const Eigen::Vector3d in = dt.circumcentre (t), out = dt.circumcentre (u);
    if ((in - centroid).norm () < 4.0 * size && (out - centroid).norm () < 4.0 * size && zero (in, out))
      return true;
  }
  return zero (centroid - size * n, centroid + size * n);
}

// Points the surface misses by more than the tolerance allows get spheres of their own, in the cover's order,
// each claiming the missed points within its covering share; a sphere whose vertex the surface already passes
// near is noise, not missed surface. Returns the vertices added.
std::size_t RestrictedDelaunay::refine ()
{
  // Where to look: points the surface misses, then the points nearest to faces larger than their vertices'
  // spheres (the spheres that make a face should reach across it: where the vertices are too sparse for the
  // surface's shape, faces span what no sphere covers, e.g. webs in a coarse torus's hole).
  std::vector<std::pair<std::size_t, char>> candidates;  // (point, 1 when for a face)
  std::vector<int> fills;  // large faces of holes the surface closes over
  std::vector<float> fill_scales;
  // Within two spacings the points may be the shrink's rounding of a sharp edge that the vertices keep sharp
  // (measured: at tolerance 0.0005 the box's edges gave 400 missed points, and vertices made for them pulled
  // the edges round, normal error 5 -> 12 degrees).
  const float missed = std::max (far, 2.0f * cover.spacing ());  // the rounding is the shrink's, of all points
  for (std::size_t i = 0; i < points.size (); ++i)
    if (point_distance[i] > missed)
      candidates.push_back ({i, 0});
  std::vector<int> near;
  // The local edge length at each vertex: the mean of its edges on sampled faces, at most its sphere's radius (a
  // fill's own vertices carry the one they were made with). A rim vertex's few sampled edges run along the hole
  // and are long, and the fill's first vertices inherit their mean: measured on the capless sphere, rim 1.8x the
  // scanned part's mean edge (inner 0.85x the radius), so the fill stopped at edges twice the scanned ones.
  std::vector<float> scale (dt.vertexCount (), 0.0f);
  {
    std::vector<int> edges (dt.vertexCount (), 0);
    for (std::size_t t = 0; t < tris.size (); ++t)
      if (tri_state[t] == kSampled)
        for (int e = 0; e < 3; ++e)
        {
          const int a = tris[t][e], b = tris[t][(e + 1) % 3];
          const float length = static_cast<float> ((dt.position (a) - dt.position (b)).norm ());
          scale[a] += length;
          scale[b] += length;
          edges[a] += 1;
          edges[b] += 1;
        }
    for (int v = 0; v < dt.vertexCount (); ++v)
      scale[v] = edges[v] ? std::min (scale[v] / static_cast<float> (edges[v]), radius[v]) : fill_scale[v];
  }
  for (std::size_t f = 0; f < tris.size (); ++f)
  {
    const Triangle &t = tris[f];
    const Eigen::Vector3d a = dt.position (t[0]), b = dt.position (t[1]), c = dt.position (t[2]);
    const double face_circumradius = circumradius (a, b, c);
    if (tri_state[f] == kFill)
    {
      const float local = (scale[t[0]] + scale[t[1]] + scale[t[2]]) / 3.0f;
      if (local > 0.0f && face_circumradius > kOversizedFill * local)
      {
        fills.push_back (static_cast<int> (f));
        fill_scales.push_back (local);
      }
    }
    else if (tri_state[f] == kSampled && widerThanItsSpheres (t, face_circumradius))
    {
      sample_index->nearest (((a + b + c) / 3.0).cast<float> (), 1, near);
      if (!near.empty ())
        candidates.push_back ({static_cast<std::size_t> (near[0]), 1});
    }
  }
  if (candidates.empty () && fills.empty ())
    return 0;
  // Existing vertices, to orient the new normals from and to keep new ones apart from.
  std::vector<float> xyz;
  std::vector<int> ids;
  for (int v = DelaunayTetrahedralisation::kBoundingVertices; v < dt.vertexCount (); ++v)
  {
    const Eigen::Vector3f p = dt.position (v).cast<float> ();
    xyz.insert (xyz.end (), {p.x (), p.y (), p.z ()});
    ids.push_back (v);
  }
  std::vector<char> claimed (points.size (), 0);
  std::vector<float> near_d2;
  std::vector<CoverSphere> added, faces;
  for (const auto &[i, for_face] : candidates)
  {
    if (claimed[i])
      continue;
    claimed[i] = 1;
    CoverSphere s;
    if (!cover.sphereAt (sample[i], s))
      continue;
    sample_index->within (points[i], 0.7f * s.radius, near, near_d2);
    for (const int j : near)
      claimed[j] = 1;
    if (for_face)
    {
      faces.push_back (s);
      continue;
    }
    // The surface's distance to the new vertex, over the triangles near point i: near it, the point was noise.
    if (point_triangle[i] >= 0)
    {
      const Triangle &t = tris[point_triangle[i]];
      const double d = std::sqrt (squaredDistanceToTriangle (s.vertex.cast<double> (), dt.position (t[0]),
                                                             dt.position (t[1]), dt.position (t[2])));
      if (d < 0.5 * far)
        continue;
    }
    added.push_back (s);
  }
  // Large faces over a hole are split where the surface the points' planes continue into the hole (Hoppe's
  // signed distance) crosses their dual Voronoi edge: Delaunay refinement, so that the hole is closed at the
  // density around it (the paper's subdivision of large hole patches). The new vertex has the mean sphere of
  // the face's vertices.
  std::vector<float> added_scale;
  for (std::size_t i = 0; i < fills.size (); ++i)
  {
    const int f = fills[i];
    CoverSphere s;
    if (!fillVertex (f, s.vertex))
      continue;
    const Triangle &t = tris[f];
    const Eigen::Vector3d an = areaNormal (dt.position (t[0]), dt.position (t[1]), dt.position (t[2]));
    s.normal = an.normalized ().cast<float> ();
    s.radius = fill_scales[i];  // for the spacing test below: a fill vertex stands for no sphere
    s.centre = kFillVertex;
    s.error = 0.0f;
    faces.push_back (s);
  }
  // A sphere for a face adds a vertex only away from those there are (at a hole's rim the nearest points
  // already have theirs), and from the others added now.
  if (!faces.empty ())
  {
    std::vector<float> query;
    for (const auto &s : faces)
      query.insert (query.end (), {s.vertex.x (), s.vertex.y (), s.vertex.z ()});
    std::vector<int> nearest;
    std::vector<float> d2;
    nearestTargets (xyz, query, 1, o.threads, nearest, d2);
    const std::size_t before = added.size ();
    for (std::size_t f = 0; f < faces.size (); ++f)
    {
      bool apart = d2[f] > 0.25f * faces[f].radius * faces[f].radius;
      for (std::size_t a = before; a < added.size () && apart; ++a)
        apart = (added[a].vertex - faces[f].vertex).squaredNorm () > 0.25f * faces[f].radius * faces[f].radius;
      if (apart)
        added.push_back (faces[f]);
    }
  }
  if (added.empty ())
    return 0;
  // Their normals are oriented with the others' in the next round; a fill's vertex faces out with its face.
  std::size_t count = 0;
  for (std::size_t a = 0; a < added.size (); ++a)
  {
    const bool fill = added[a].centre == kFillVertex;
    const int before = dt.vertexCount ();
    const int v = addVertex (added[a]);
    if (v >= before)
    {
      ++count;
      if (fill)
        fill_scale[v] = added[a].radius;
    }
  }
  return count;
}

// Regions the points do not reach are where the surface closes over unsampled parts. Those with short borders
// are holes, filled; those along the open border (the surface reached the bounding vertices: it is open, as a
// single range scan) or with borders over max_hole_edges are removed. Vertices left with two fans keep the
// larger, and open fragments much smaller than the largest component go.
void RestrictedDelaunay::classifyUnsampled ()
{
  // A face is sampled when points lie near most of it: near its centroid or its edges' midpoints, two of the
  // four at least (a fan across a hole has points along one edge only), near being as near as a vertex may lie
  // to its points (a sharp edge's faces lie off the shrink's rounding of it).
  const std::size_t count = tris.size ();
  std::vector<char> supported (count, 2);  // 2: not known yet
  const float support = std::max (far, cover.reach ());
  // Whether a face is sampled depends on its corners only, which never move: a face the last round had
  // keeps its answer.
  for (std::size_t t = 0; t < count; ++t)
  {
    const auto known = face_sampled.find (cornersKey (tris[t]));
    if (known != face_sampled.end ())
      supported[t] = known->second;
  }
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
  for (std::size_t t = 0; t < count; ++t)
  {
    if (supported[t] != 2)
      continue;
    thread_local std::vector<int> near;
    const Eigen::Vector3f a = dt.position (tris[t][0]).cast<float> (), b = dt.position (tris[t][1]).cast<float> (),
                          c = dt.position (tris[t][2]).cast<float> ();
    const Eigen::Vector3f probes[4] = {(a + b + c) / 3.0f, 0.5f * (a + b), 0.5f * (b + c), 0.5f * (c + a)};
    int near_points = 0;
    for (const auto &probe : probes)
    {
      sample_index->nearest (probe, 1, near);
      near_points += !near.empty () && (points[near[0]] - probe).norm () <= support;
    }
    supported[t] = near_points >= 2;
  }
  for (std::size_t t = 0; t < count; ++t)
    face_sampled.emplace (cornersKey (tris[t]), supported[t]);
  // Faces some point has as its nearest (within far), and which of their corners hold such a point within
  // kServedCornerReach of their sphere's radius.
  std::vector<std::array<bool, 3>> served (count, {false, false, false});
  for (std::size_t i = 0; i < points.size (); ++i)
    if (point_triangle[i] >= 0 && point_distance[i] <= far)
    {
      const Triangle &tri = tris[point_triangle[i]];
      auto &corners = served[point_triangle[i]];
      for (int e = 0; e < 3; ++e)
      {
        const float d = (dt.position (tri[e]).cast<float> () - points[i]).norm ();
        corners[e] = corners[e] || d <= kServedCornerReach * radius[tri[e]];
      }
    }
  auto needed = [&] (int t) { return served[t][0] && served[t][1] && served[t][2]; };
  tri_state.assign (count, kSampled);
  kept_for_points.assign (count, 0);
  on_edge.clear ();
  for (std::size_t t = 0; t < count; ++t)
    for (int e = 0; e < 3; ++e)
      on_edge[edgeKey (tris[t][e], tris[t][(e + 1) % 3])].push_back (static_cast<int> (t));
  // Edges the labelling could not mend (mesh.unrepaired_vertices) lose their triangles.
  for (const auto &entry : on_edge)
    if (entry.second.size () > 2)
      for (const int t : entry.second)
        tri_state[t] = kRemoved;
  auto area = [&] (int t) {
    return 0.5 * areaNormal (dt.position (tris[t][0]), dt.position (tris[t][1]), dt.position (tris[t][2])).norm ();
  };
  // The sampled area of each connected surface, for the share an unsampled region may fill.
  std::vector<int> part (count, -1);
  std::vector<double> sampled_area;
  for (std::size_t seed = 0; seed < count; ++seed)
  {
    if (part[seed] >= 0)
      continue;
    const int c = static_cast<int> (sampled_area.size ());
    sampled_area.push_back (0.0);
    std::vector<int> stack{static_cast<int> (seed)};
    part[seed] = c;
    while (!stack.empty ())
    {
      const int t = stack.back ();
      stack.pop_back ();
      if (supported[t])
        sampled_area[c] += area (t);
      for (int e = 0; e < 3; ++e)
        for (const int u : on_edge[edgeKey (tris[t][e], tris[t][(e + 1) % 3])])
          if (part[u] < 0)
          {
            part[u] = c;
            stack.push_back (u);
          }
    }
  }
  mesh.holes_filled = mesh.open_borders = mesh.holes_over_limit = 0;
  // The limit counts edges as long as the default tolerance's; finer tolerances make them shorter, by about the
  // square root of the ratio (a sphere's radius on a curved part, sqrt (2 x curvature radius x tolerance)), so
  // that a hole is filled or not whatever the tolerance (measured: the merged dragon scans, closed at the
  // default, kept three holes of 200 to 632 edges at 0.0002, left open in 30 loops).
  const double tolerance_fraction = cover.diagonal () > 0.0f ? cover.tolerance () / cover.diagonal () : 0.0;
  const double hole_limit =
      o.max_hole_edges * std::sqrt (SphereCoverOptions ().tolerance / std::max (tolerance_fraction, 1e-12));
  std::vector<char> seen (count, 0);
  for (std::size_t seed = 0; seed < count; ++seed)
  {
    if (supported[seed] || seen[seed] || tri_state[seed] == kRemoved)
      continue;
    std::vector<int> region{static_cast<int> (seed)};
    seen[seed] = 1;
    std::size_t border = 0;
    bool open = false;
    double region_area = 0.0;
    for (std::size_t i = 0; i < region.size (); ++i)
    {
      const Triangle &tri = tris[region[i]];
      region_area += area (region[i]);
      for (int e = 0; e < 3; ++e)
      {
        const std::uint64_t key = edgeKey (tri[e], tri[(e + 1) % 3]);
        open = open || border_edges.count (key) > 0;
        for (const int u : on_edge[key])
        {
          if (u == region[i])
            continue;
          if (supported[u])
            ++border;
          else if (!seen[u] && tri_state[u] != kRemoved)
          {
            seen[u] = 1;
            region.push_back (u);
          }
        }
      }
    }
    // An unsampled region as large as a good share of what was sampled is the far side of an open surface
    // closed over (a scan's back, a dome's base), not a hole.
    open = open || region_area > kMaxFillShare * sampled_area[part[seed]];
    const bool remove = open || static_cast<double> (border) > hole_limit;
    // A removed region keeps the faces that some point has as its nearest (the rim of a scan's border): the
    // points stay on the mesh. But only faces that span those points, each corner's sphere holding one of them
    // (kServedCornerReach): a face with a corner beyond the spheres of all the points it serves is a flap from a
    // scan's rim across its unscanned back, a web from a thin part's rim to its tip, or a bridge to another piece.
    // Measured (mesher alone on the shrunk clouds of 8 real inputs, tolerances 0.002 and 0.0002; P the share of
    // the mesh's area within 0.5 % of the diagonal of a point, R the share of the points within that of the
    // mesh): the mean F-score of P and R 0.642 with every such face kept, 0.740 / 0.765 / 0.774 with corners
    // within 4 / 2 / 1 radii; a single dragon scan at 0.0002 P 0.50 -> 0.76 (R 0.990 -> 0.986), five_people
    // 0.32 -> 0.96 (R 0.926 -> 0.791: its sparse background was covered by flaps only). screwdriver.off at
    // 0.002: p99 distance 8.3 -> 0.5 % of the diagonal.
    for (const int t : region)
    {
      kept_for_points[t] = remove && needed (t);
      tri_state[t] = !remove ? kFill : kept_for_points[t] ? kSampled : kRemoved;
    }
    if (remove)
      (open ? mesh.open_borders : mesh.holes_over_limit) += 1;
    else if (region.size () >= 2)
      ++mesh.holes_filled;
  }
}

// Removes what classifyUnsampled marked; vertices left with two fans keep the larger, and open fragments much
// smaller than the largest component go.
void RestrictedDelaunay::openUnsampled ()
{
  const std::size_t count = tris.size ();
  std::vector<char> removed (count, 0);
  // Of the faces a removed region keeps for its points, those wider than their corners' spheres reach
  // (kOversizedFace) go: the faces over an unsampled disk with only its rim's vertices (a small dome's base) are
  // all served by the rim's points, and the rim's circle is their circumcircle. The refinement rounds before
  // this treated them as sampled faces.
  for (std::size_t t = 0; t < count; ++t)
  {
    removed[t] = tri_state[t] == kRemoved;
    if (kept_for_points[t])
    {
      const Triangle &tri = tris[t];
      removed[t] =
          widerThanItsSpheres (tri, circumradius (dt.position (tri[0]), dt.position (tri[1]), dt.position (tri[2])));
    }
  }

  // Vertices with more than one fan keep the one of most area; repeated, as removing a fan can split another.
  const int n = dt.vertexCount ();
  for (bool changed = true; changed;)
  {
    changed = false;
    std::vector<std::vector<int>> faces_of (n);
    for (std::size_t t = 0; t < count; ++t)
      if (!removed[t])
        for (const int v : tris[t])
          faces_of[v].push_back (static_cast<int> (t));
    for (int v = 0; v < n; ++v)
    {
      const auto &around = faces_of[v];
      if (around.size () < 2)
        continue;
      std::vector<int> fan (around.size (), -1);
      int fans = 0;
      for (std::size_t s = 0; s < around.size (); ++s)
      {
        if (fan[s] >= 0)
          continue;
        std::vector<std::size_t> stack{s};
        fan[s] = fans;
        while (!stack.empty ())
        {
          const std::size_t cur = stack.back ();
          stack.pop_back ();
          for (std::size_t x = 0; x < around.size (); ++x)
          {
            if (fan[x] >= 0)
              continue;
            int shared = 0;
            for (const int a : tris[around[cur]])
              for (const int b : tris[around[x]])
                shared += a == b && a != v;
            if (shared > 0)
            {
              fan[x] = fans;
              stack.push_back (x);
            }
          }
        }
        ++fans;
      }
      if (fans < 2)
        continue;
      std::vector<double> area (fans, 0.0);
      for (std::size_t s = 0; s < around.size (); ++s)
      {
        const Triangle &t = tris[around[s]];
        area[fan[s]] += areaNormal (dt.position (t[0]), dt.position (t[1]), dt.position (t[2])).norm ();
      }
      const int keep = static_cast<int> (std::max_element (area.begin (), area.end ()) - area.begin ());
      for (std::size_t s = 0; s < around.size (); ++s)
        if (fan[s] != keep)
        {
          removed[around[s]] = 1;
          changed = true;
        }
    }
  }

  // Open fragments: components with a border, under min_open_fragment of the largest component's area.
  {
    std::vector<int> part (count, -1);
    std::vector<double> area;
    std::vector<char> closed;
    std::vector<std::size_t> size;
    for (std::size_t seed = 0; seed < count; ++seed)
    {
      if (removed[seed] || part[seed] >= 0)
        continue;
      const int c = static_cast<int> (area.size ());
      area.push_back (0.0);
      closed.push_back (1);
      size.push_back (0);
      std::vector<int> stack{static_cast<int> (seed)};
      part[seed] = c;
      while (!stack.empty ())
      {
        const int t = stack.back ();
        stack.pop_back ();
        const Triangle &tri = tris[t];
        area[c] += 0.5 * areaNormal (dt.position (tri[0]), dt.position (tri[1]), dt.position (tri[2])).norm ();
        ++size[c];
        for (int e = 0; e < 3; ++e)
        {
          int alive = 0;
          for (const int u : on_edge[edgeKey (tri[e], tri[(e + 1) % 3])])
          {
            if (removed[u])
              continue;
            ++alive;
            if (part[u] < 0)
            {
              part[u] = c;
              stack.push_back (u);
            }
          }
          if (alive != 2)
            closed[c] = 0;
        }
      }
    }
    const double largest = area.empty () ? 0.0 : *std::max_element (area.begin (), area.end ());
    for (std::size_t t = 0; t < count; ++t)
      if (!removed[t] && !closed[part[t]] &&
          (area[part[t]] < o.min_open_fragment * largest || size[part[t]] < kMinComponentTriangles))
        removed[t] = 1;
  }
  std::vector<Triangle> kept;
  for (std::size_t t = 0; t < count; ++t)
    if (!removed[t])
      kept.push_back (tris[t]);
  tris.swap (kept);
}

// Sharp edges (mesh_sharpening.h). The vertices move and edges flip, so triangles could come to cut each other:
// moves and flips that do are undone.
void RestrictedDelaunay::sharpen ()
{
  vertex_out.resize (dt.vertexCount ());
  for (int v = 0; v < dt.vertexCount (); ++v)
    vertex_out[v] = dt.position (v).cast<float> ();
  if (!o.sharpen_creases || tris.empty ())
    return;
  std::vector<Triangle> sharpened = tris;
  std::vector<Eigen::Vector3f> moved = vertex_out;
  CreaseSharpeningOptions crease_options;
  crease_options.threads = o.threads;
  sharpenCreases (moved, sharpened, crease_options);
  // Edges by their triangles, for the patches of flipped triangles that are put back whole (each connected
  // group of changed triangles has the border it had, so restoring all of it restores the mesh there exactly).
  std::unordered_map<std::uint64_t, std::vector<int>> edge_faces;
  auto indexEdges = [&] {
    edge_faces.clear ();
    for (std::size_t t = 0; t < sharpened.size (); ++t)
      for (int e = 0; e < 3; ++e)
        edge_faces[edgeKey (sharpened[t][e], sharpened[t][(e + 1) % 3])].push_back (static_cast<int> (t));
  };
  indexEdges ();
  auto changed = [&] (std::size_t t) { return sharpened[t] != tris[t]; };
  std::vector<char> in_patch (sharpened.size (), 0);  // (a restored patch is unchanged: never entered again)
  auto restorePatch = [&] (std::size_t seed) {
    if (in_patch[seed] || !changed (seed))
      return;
    std::vector<std::size_t> patch{seed};
    in_patch[seed] = 1;
    for (std::size_t i = 0; i < patch.size (); ++i)
      for (int e = 0; e < 3; ++e)
        for (const int u : edge_faces[edgeKey (sharpened[patch[i]][e], sharpened[patch[i]][(e + 1) % 3])])
          if (!in_patch[u] && changed (u))
          {
            in_patch[u] = 1;
            patch.push_back (u);
          }
    for (const auto t : patch)
    {
      for (const int v : sharpened[t])
        moved[v] = vertex_out[v];
      sharpened[t] = tris[t];
      for (const int v : sharpened[t])
        moved[v] = vertex_out[v];
    }
  };
  // A vertex moved away from the points it stands for (a coarse mesh of a smooth part has false creases,
  // measured: a torus's vertices pulled 0.15 of the diagonal into its hole) goes back, as the cover would never
  // have put it there.
  {
    std::vector<int> near;
    const float reach = cover.reach () + sample_spacing;  // (the nearest sample point may be a spacing off)
    // Neither a move nor a flip may take a vertex's fan farther from the points it stands for than the shrink's
    // rounding of a crease (kCreaseRounding): a move that does goes back, a flip that does is undone with its
    // patch.
    {
      const std::vector<std::vector<int>> fan_before = facesOfVertices (tris, moved.size ()),
                                          fan_after = facesOfVertices (sharpened, moved.size ());
      std::vector<std::vector<int>> cell (moved.size ());
      for (std::size_t i = 0; i < points.size (); ++i)
      {
        const int row = point_vertex[i * kNearestVertices];
        if (row >= 0)
          cell[vertex_ids[row]].push_back (static_cast<int> (i));
      }
      auto meanDistance = [&] (int v, const std::vector<Eigen::Vector3f> &pos, const std::vector<Triangle> &tt,
                               const std::vector<int> &fan) {
        double sum = 0.0;
        for (const int i : cell[v])
        {
          const Eigen::Vector3d p = points[i].cast<double> ();
          double best = std::numeric_limits<double>::infinity ();
          for (const int t : fan)
            best = std::min (best, squaredDistanceToTriangle (p, pos[tt[t][0]].cast<double> (),
                                                            pos[tt[t][1]].cast<double> (), pos[tt[t][2]].cast<double> ()));
          sum += std::sqrt (best);
        }
        return sum / static_cast<double> (cell[v].size ());
      };
      std::vector<char> back (moved.size (), 0);
#pragma omp parallel for schedule(dynamic, 64) num_threads(threadCount (o.threads))
      for (std::size_t v = 0; v < moved.size (); ++v)
      {
        bool flipped = false;
        for (const int t : fan_after[v])
          flipped = flipped || changed (t);
        if ((moved[v] != vertex_out[v] || flipped) && !cell[v].empty () && !fan_after[v].empty ())
          back[v] = meanDistance (static_cast<int> (v), moved, sharpened, fan_after[v]) >
                    meanDistance (static_cast<int> (v), vertex_out, tris, fan_before[v]) + kCreaseRounding * sample_spacing;
      }
      for (std::size_t v = 0; v < moved.size (); ++v)
        if (back[v])
        {
          moved[v] = vertex_out[v];
          for (const int t : fan_after[v])
            restorePatch (t);
        }
    }
    for (std::size_t v = 0; v < moved.size (); ++v)
    {
      if (moved[v] == vertex_out[v])
        continue;
      sample_index->nearest (moved[v], 1, near);
      if (near.empty () || (points[near[0]] - moved[v]).norm () > reach)
        moved[v] = vertex_out[v];
    }
  }
  // Where triangles now cut each other, their vertices go back, and where that is not enough, the flips
  // around them, patch by patch. A few rounds; if cuts are left, no crease pass.
  indexEdges ();
  // The surface before is free of cuts (its faces are Delaunay faces): only moved or flipped triangles can cut.
  auto cuts = [&] {
    std::vector<char> touched (sharpened.size (), 0);
    for (std::size_t t = 0; t < sharpened.size (); ++t)
    {
      touched[t] = changed (t);
      for (const int v : sharpened[t])
        touched[t] = touched[t] || moved[v] != vertex_out[v];
    }
    return findSelfIntersections (moved, sharpened, touched, o.threads);
  };
  for (int round = 0; round < 8; ++round)
  {
    const auto pairs = cuts ();
    if (pairs.empty ())
    {
      if (sameBorders (tris, sharpened))
      {
        vertex_out.swap (moved);
        tris.swap (sharpened);
      }
      return;
    }
    bool moved_back = false;
    for (const auto &pr : pairs)
      for (const auto t : {pr.first, pr.second})
        for (const int v : sharpened[t])
          if (moved[v] != vertex_out[v])
          {
            moved[v] = vertex_out[v];
            moved_back = true;
          }
    if (moved_back && round < 4)
      continue;
    for (const auto &pr : pairs)
      for (const auto seed : {pr.first, pr.second})
        restorePatch (seed);
    indexEdges ();
  }
  if (cuts ().empty () && sameBorders (tris, sharpened))
  {
    vertex_out.swap (moved);
    tris.swap (sharpened);
  }
}

// What stays open, the used vertices, and vertex normals from the oriented triangles.
void RestrictedDelaunay::output ()
{
  std::unordered_map<std::uint64_t, int> uses;
  for (const auto &t : tris)
    for (int e = 0; e < 3; ++e)
      ++uses[edgeKey (t[e], t[(e + 1) % 3])];
  std::unordered_map<int, int> next;
  for (const auto &t : tris)
    for (int e = 0; e < 3; ++e)
      if (uses[edgeKey (t[e], t[(e + 1) % 3])] == 1)
        next[t[(e + 1) % 3]] = t[e];
  std::vector<int> starts;
  for (const auto &entry : next)
    starts.push_back (entry.first);
  std::sort (starts.begin (), starts.end ());
  std::unordered_map<int, char> walked;
  std::size_t loops = 0;
  for (const int s : starts)
  {
    if (walked.count (s))
      continue;
    ++loops;
    for (int v = s; !walked.count (v) && next.count (v); v = next[v])
      walked[v] = 1;
  }
  const std::size_t explained = mesh.open_borders + mesh.holes_over_limit;
  if (loops < explained)
  {
    // Removed regions can share a loop: count the loops there are.
    mesh.open_borders = std::min (mesh.open_borders, loops);
    mesh.holes_over_limit = loops - mesh.open_borders;
  }
  mesh.holes_unfilled = loops - mesh.open_borders - mesh.holes_over_limit;
  mesh.holes_left = loops;

  std::vector<int> index (vertex_out.size (), -1);
  for (const auto &t : tris)
  {
    Triangle out;
    for (int e = 0; e < 3; ++e)
    {
      const int v = t[e];
      if (index[v] < 0)
      {
        index[v] = static_cast<int> (mesh.vertices.size ());
        mesh.vertices.push_back (vertex_out[v]);
        mesh.normals.push_back (Eigen::Vector3f::Zero ());
      }
      out[e] = index[v];
    }
    const Eigen::Vector3f an =
        (vertex_out[t[1]] - vertex_out[t[0]]).cross (vertex_out[t[2]] - vertex_out[t[0]]);
    for (const int v : out)
      mesh.normals[v] += an;
    mesh.triangles.push_back (out);
  }
  for (auto &nv : mesh.normals)
    nv.normalize ();
}

void RestrictedDelaunay::run ()
{
  CoverMeshTimings &t = mesh.timings;
  auto lap = [last = std::chrono::steady_clock::now ()] (double &into) mutable {
    const auto now = std::chrono::steady_clock::now ();
    into += std::chrono::duration<double> (now - last).count ();
    last = now;
  };
  for (int round = 0;; ++round)
  {
    t.rounds = round + 1;
    nearestVertices ();
    orientNormals ();
    lap (t.orient);
    label ();
    lap (t.label);
    carve ();
    keepTopology ();
    makeManifoldOpeningNoPocket ();
    dropSmallComponents ();
    extract ();
    lap (t.manifold);
    measure ();
    classifyUnsampled ();
    lap (t.measure);
    if (round >= o.refinement_rounds)
      break;
    const std::size_t added = refine ();
    lap (t.refine);
    mesh.vertices_added += added;
    if (added == 0)
      break;
    mesh.repaired_vertices = mesh.unrepaired_vertices = 0;  // counted afresh by the next round
  }
  openUnsampled ();
  sharpen ();
  output ();
  lap (t.finish);
}

}  // namespace

CoverMesh meshSphereCover (const SphereCover &cover, const std::vector<CoverSphere> &spheres,
                           const CoverMeshOptions &o)
{
  CoverMesh mesh;
  if (spheres.size () < 4 || cover.points ().empty ())
    return mesh;
  const auto start = std::chrono::steady_clock::now ();
  RestrictedDelaunay connect (cover, spheres, o, mesh);
  mesh.timings.setup = std::chrono::duration<double> (std::chrono::steady_clock::now () - start).count ();
  connect.run ();
  return mesh;
}

}  // namespace bayesmesh
