#include <bayesmesh/unit_frame.h>

#include <cmath>
#include <stdexcept>

namespace bayesmesh {

bool UnitFrame::floatKeepsDetail () const
{
  const double offset = centre.cwiseAbs ().maxCoeff ();
  return offset <= 256.0 * scale && offset + 2.0 * scale <= std::ldexp (1.0, 126) && scale >= std::ldexp (1.0, -100);
}

UnitFrame Bounds::unitFrame () const
{
  UnitFrame f;
  if (empty_)
    return f;
  const Eigen::Vector3d side = hi_ - lo_;
  if (!side.allFinite ())
    throw std::range_error ("the coordinates span more than the range of double: the cloud cannot be normalised");
  const double half = 0.5 * side.maxCoeff ();
  const Eigen::Vector3d middle = 0.5 * lo_ + 0.5 * hi_;
  if (!(half > 0.0))
  {
    f.centre = lo_;  // a single position: moved to the origin, not scaled
    return f;
  }
  f.scale = half;
  const double grid = std::ldexp (1.0, std::ilogb (half));
  for (int a = 0; a < 3; ++a)
  {
    // Far from the origin against a tiny spread (a constant 1e300 beside a spread of 1e-300) the quotient overflows;
    // the centre is then the middle itself (found by fuzzing: an infinite centre).
    const double steps = middle[a] / grid;
    f.centre[a] = std::isfinite (steps) ? std::round (steps) * grid : middle[a];
  }
  return f;
}

UnitFrame Bounds::workingFrame () const
{
  if (empty_)
    return UnitFrame ();
  const Eigen::Vector3d side = hi_ - lo_;
  const double half = 0.5 * side.maxCoeff ();
  const double offset = (0.5 * lo_ + 0.5 * hi_).cwiseAbs ().maxCoeff ();
  if (half >= std::ldexp (1.0, -10) && half <= std::ldexp (1.0, 10) && offset <= 16.0 * half)
    return UnitFrame ();
  return unitFrame ();
}

UnitFrame toWorkingFrame (std::vector<Eigen::Vector3f> &points)
{
  Bounds bounds;
  for (const auto &p : points)
    bounds.add (p);
  const UnitFrame frame = bounds.workingFrame ();
  if (!frame.isIdentity ())
    for (auto &p : points)
      p = frame.toUnitFloat (p.cast<double> ());
  return frame;
}

}  // namespace bayesmesh
