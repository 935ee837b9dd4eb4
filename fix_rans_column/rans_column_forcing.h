/* Unsteady forcing of the column: the driving shear velocity u_*(t) imposed at zhi
 * (tau^f(zhi) = rho_f u_*^2, Eq. 16 of Duran, Andreotti & Claudin, Phys. Fluids 24, 103306
 * (2012)), as a function of the simulated time.  The paper drives every run with a constant
 * u_*; a schedule lets one study the grains' (and, with the fluid's inertia, the fluid's)
 * response to a change of it (issue 29).  Pure C++, as the steady solver.
 *
 * A schedule is one of
 *   steady     u_* is the fix's ustar keyword at every time (the paper's, the default)
 *   table      points (t_1, u_1) ... (t_N, u_N), t non-decreasing: u_*^2 linear in t between
 *              two points (the imposed stress rho_f u_*^2, hence the Shields number, is
 *              piecewise linear), u_1 before t_1, u_N after t_N.  Two points at the same
 *              time are a jump: the second value holds from that time on.  A step and a
 *              ramp are tables of two points.
 *   periodic   u_*^2 = U^2 (1 + A sin(2 pi t / P + phase)), U the fix's ustar keyword,
 *              0 <= A <= 1 (the stress, hence Theta, oscillates about its mean: a gust, a tide)
 * Times are in the deck's time units, counted from the fix's clock origin (the step at which
 * the fix was first created; fix_rans_column/README.md, Restart). */
#ifndef SEDTRANS_RANS_COLUMN_FORCING_H
#define SEDTRANS_RANS_COLUMN_FORCING_H

#include <vector>

namespace rans_column {

class Forcing {
 public:
  enum class Kind { steady, table, periodic };
  Forcing() = default;  // steady
  // Throws std::invalid_argument naming the offending value: fewer than 1 point, a time not
  // finite or below the one before, more than two points at one time, a u_* negative or not finite.
  static Forcing table(const std::vector<double> &t, const std::vector<double> &ustar);
  // Throws std::invalid_argument naming the offending value: period > 0, 0 <= amplitude <= 1,
  // phase finite.
  static Forcing periodic(double period, double amplitude, double phase);
  Kind kind() const { return kind_; }
  bool steady() const { return kind_ == Kind::steady; }
  // u_* at time t; ustar_keyword is the fix's ustar (the steady value, and U of periodic)
  double ustar(double t, double ustar_keyword) const;

 private:
  Kind kind_ = Kind::steady;
  std::vector<double> t_, u2_;  // table: times and u_*^2
  double period_ = 0.0, amplitude_ = 0.0, phase_ = 0.0;
};

}  // namespace rans_column

#endif
