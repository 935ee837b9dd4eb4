/* The fluid's inertia in the column: see rans_column_unsteady.h. */
#include "rans_column_unsteady.h"

#include <cmath>
#include <stdexcept>

#include "rans_column_solver.h"

namespace rans_column {

void Inertia::start(double dt, const std::vector<double> &u0) {
  if (!(dt > 0.0))
    throw std::invalid_argument("dt = " + format_number(dt) +
                                " is out of range: the fluid's time step must be > 0 (infinity: the steady solve)");
  if (std::isinf(dt)) {
    stop();
    return;
  }
  dt_ = dt;
  rate_ = 1.0 / dt;
  u0_ = u0;
}

void Inertia::stop() {
  rate_ = dt_ = 0.0;
  u0_.clear();
}

double Inertia::node_rate(const Grid &g, int i, double rho, const std::vector<double> &phi,
                          const std::vector<double> &u) const {
  double mass = 0.0;  // sum of (h_k/2) rho_f (1 - phi_k) over node i's half cells
  if (i > 0) mass += 0.5 * g.h(i - 1) * rho * (1.0 - phi[i - 1]);
  if (i < g.cells()) mass += 0.5 * g.h(i) * rho * (1.0 - phi[i]);
  return mass * rate_ * (u[i] - u0_[i]);
}

double fluid_momentum(const Grid &g, double rho, const std::vector<double> &phi, const std::vector<double> &u) {
  double p = 0.0;
  for (int k = 0; k < g.cells(); ++k) p += g.h(k) * rho * (1.0 - phi[k]) * 0.5 * (u[k] + u[k + 1]);
  return p;
}

}  // namespace rans_column
