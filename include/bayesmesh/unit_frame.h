#pragma once
// Scale and offset invariance. The stages compute in float (memory), and float keeps 24 bits: squared distances
// of a cloud at 1e30 overflow it, at 1e-30 they underflow, and georeferenced coordinates (UTM: x ~ 5e5, y ~ 5e6
// metres) keep only ~0.5 m of resolution unless the offset is removed before the cast. So every stage, and the
// readers, work in a frame centred on the cloud and scaled to unit size, the transform itself taken in double.
// This header is that one shared transform.

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <vector>

namespace bayesmesh {

/** Double to float; a value beyond float's range gives NaN (the conversion itself would be undefined). */
inline float toFloat (double v)
{
  return std::abs (v) <= std::numeric_limits<float>::max () ? static_cast<float> (v)
                                                             : std::numeric_limits<float>::quiet_NaN ();
}

/** The similarity u = (p - centre) / scale, and back p = centre + scale u, both in double. */
struct UnitFrame
{
  Eigen::Vector3d centre = Eigen::Vector3d::Zero ();
  double scale = 1.0;

  bool isIdentity () const { return scale == 1.0 && centre == Eigen::Vector3d::Zero (); }

  Eigen::Vector3d toUnit (const Eigen::Vector3d &p) const { return (p - centre) / scale; }
  Eigen::Vector3f toUnitFloat (const Eigen::Vector3d &p) const
  {
    const Eigen::Vector3d u = toUnit (p);
    return {toFloat (u.x ()), toFloat (u.y ()), toFloat (u.z ())};
  }
  Eigen::Vector3d fromUnit (const Eigen::Vector3f &u) const { return centre + scale * u.cast<double> (); }
  /** fromUnit rounded to float (NaN where beyond float's range). */
  Eigen::Vector3f fromUnitFloat (const Eigen::Vector3f &u) const
  {
    const Eigen::Vector3d p = fromUnit (u);
    return {toFloat (p.x ()), toFloat (p.y ()), toFloat (p.z ())};
  }

  /** Whether float still holds the cloud in its own coordinates to 2^-16 of its size or better: false far from
    * the origin (more than 256 sizes away: UTM coordinates), beyond float's range, or below 2^-100 (float's tiny
    * numbers lose bits). Writers store double coordinates when it is false. */
  bool floatKeepsDetail () const;
};

/** The bounding box of the finite points added (non-finite ones are skipped), in double. */
class Bounds
{
public:
  void add (double x, double y, double z)
  {
    if (!(std::isfinite (x) && std::isfinite (y) && std::isfinite (z)))
      return;
    const Eigen::Vector3d p (x, y, z);
    lo_ = lo_.cwiseMin (p);
    hi_ = hi_.cwiseMax (p);
    empty_ = false;
  }
  void add (const Eigen::Vector3f &p) { add (p.x (), p.y (), p.z ()); }

  bool empty () const { return empty_; }
  const Eigen::Vector3d &min () const { return lo_; }
  const Eigen::Vector3d &max () const { return hi_; }

  /** The frame that maps the box to unit size: scale its largest half side (1 when every point is the same),
    * centre its middle rounded to a multiple of the largest power of two not above that scale, so that
    * subtracting it is exact for every coordinate it came from (a cloud moved by such a multiple maps to the
    * same unit cloud bit for bit). Identity for an empty box. Throws std::range_error when a side of the box
    * overflows double: such a cloud cannot be normalised. */
  UnitFrame unitFrame () const;

  /** The frame a stage works in: the identity when the box is already near unit size about the origin (half
    * side from 2^-10 to 2^10, middle within 16 half sides of the origin), so that results there are bit for
    * bit those of the points as given; unitFrame () otherwise. */
  UnitFrame workingFrame () const;

private:
  Eigen::Vector3d lo_ = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ());
  Eigen::Vector3d hi_ = -lo_;
  bool empty_ = true;
};

/** Moves \a points into their working frame (Bounds::workingFrame ()) in place and returns that frame. */
UnitFrame toWorkingFrame (std::vector<Eigen::Vector3f> &points);

}  // namespace bayesmesh
