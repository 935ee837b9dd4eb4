/* Unsteady forcing of the column: see rans_column_forcing.h. */
#include "rans_column_forcing.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "rans_column_solver.h"

namespace rans_column {

namespace {
[[noreturn]] void refuse(const std::string &what) { throw std::invalid_argument("schedule: " + what); }
std::string number(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}
}  // namespace

Forcing Forcing::table(const std::vector<double> &t, const std::vector<double> &ustar) {
  if (t.empty() || t.size() != ustar.size()) refuse("table needs N >= 1 points (t u_*)");
  Forcing f;
  f.kind_ = Kind::table;
  for (size_t i = 0; i < t.size(); ++i) {
    const std::string at = "point " + std::to_string(i + 1) + ": ";
    if (!std::isfinite(t[i])) refuse(at + "t = " + number(t[i]) + " is not finite");
    if (i > 0 && t[i] < t[i - 1])
      refuse(at + "t = " + number(t[i]) + " is below the time before it, " + number(t[i - 1]) +
             " (the times must not decrease)");
    if (i > 1 && t[i] == t[i - 2])
      refuse(at + "t = " + number(t[i]) + " is the time of two points before it (a jump is two points)");
    if (!(std::isfinite(ustar[i]) && ustar[i] >= 0.0))
      refuse(at + "u_* = " + number(ustar[i]) + " is out of range: must be a finite number >= 0");
    f.t_.push_back(t[i]);
    f.u2_.push_back(ustar[i] * ustar[i]);
  }
  return f;
}

Forcing Forcing::periodic(double period, double amplitude, double phase) {
  if (!(std::isfinite(period) && period > 0.0)) refuse("period = " + number(period) + " is out of range: must be > 0");
  if (!(amplitude >= 0.0 && amplitude <= 1.0))
    refuse("amplitude = " + number(amplitude) + " is out of range: must be between 0 and 1 (of the mean stress)");
  if (!std::isfinite(phase)) refuse("phase = " + number(phase) + " is not finite");
  Forcing f;
  f.kind_ = Kind::periodic;
  f.period_ = period;
  f.amplitude_ = amplitude;
  f.phase_ = phase;
  return f;
}

double Forcing::ustar(double t, double ustar_keyword) const {
  switch (kind_) {
    case Kind::steady:
      return ustar_keyword;
    case Kind::periodic:  // the stress rho_f u_*^2 oscillates about rho_f U^2
      return ustar_keyword * std::sqrt(1.0 + amplitude_ * std::sin(2.0 * kPi * t / period_ + phase_));
    case Kind::table:
      break;
  }
  const size_t n = t_.size();
  if (t < t_[0]) return std::sqrt(u2_[0]);
  // the last point at or before t (of two at one time, the second: a jump holds from t on)
  size_t i = 0;
  while (i + 1 < n && t_[i + 1] <= t) ++i;
  if (i + 1 == n) return std::sqrt(u2_[n - 1]);
  const double w = (t - t_[i]) / (t_[i + 1] - t_[i]);  // t_[i+1] > t >= t_[i]
  return std::sqrt(u2_[i] + w * (u2_[i + 1] - u2_[i]));
}

void Column::set_ustar(double ustar) {
  Params p = p_;
  p.ustar = ustar;
  validate(p);  // names ustar and its range
  p_.ustar = ustar;
}

}  // namespace rans_column
