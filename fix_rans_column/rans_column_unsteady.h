/* The fluid's inertia in the column: one implicit time step of the horizontal momentum
 * balance, Eq. 7 of Duran, Andreotti & Claudin, Phys. Fluids 24, 103306 (2012), of which
 * the steady column (Eqs. 15-20, rans_column_solver.h) is the limit dt -> infinity.
 * Pure C++, as the steady solver.
 *
 * Equation.  The x component of Eq. 7 for a horizontally homogeneous flow with no mean
 * vertical fluid velocity and no horizontal pressure gradient (D_t u = d_t u), per unit
 * volume:
 *   rho_f (1 - phi) d_t u = (1 - phi) d_z tau^f - F_x                      (archimedes on)
 * with F_x = beta ubar - gamma the drag force density on the grains (Eqs. 8-9, linearised
 * as in rans_column_solver.h).  Divided by 1 - phi it is Eq. 15 plus the inertia.  With
 * archimedes off (Eq. 18a without the horizontal Archimedes force) the fluid's stress
 * divergence is not shared with the grains: rho_f (1 - phi) d_t u = d_z tau^f - F_x.  Both:
 *   d_z tau^f = w [F_x + rho_f (1 - phi) d_t u],   w = 1/(1 - phi) (on) or 1 (off),
 * the steady solver's balance with its sink F_x joined by the fluid's own acceleration.
 * The grains take F_x and, with archimedes on, A = phi d_z tau^f (Eq. 14 with the unsteady
 * d_z tau^f: Eq. 5's stress divergence now includes rho_f d_t u).  Integrated over the
 * column:
 *   d/dt int rho_f (1 - phi) u dz = rho_f u_*^2 - tau^f(zlo) - int (F_x + A) dz.
 *
 * Discretisation: the steady solver's finite volumes (u at nodes, one control volume per
 * node made of the half cells beside it) and backward Euler in time.  A step of dt from the
 * node velocities u0 solves, at every node i,
 *   tau_{i+1/2} - tau_{i-1/2} = sum over its half cells k of (h_k/2) w_k
 *                               [beta_k u_i - gamma_k + rho_f (1 - phi_k) (u_i - u0_i)/dt]
 * with tau_{i+1/2} from Eq. 19 at the new u and the mixing length of Eq. 20 at the new u
 * (the steady solve's l-u iteration to its fixed point: the closure is implicit, not
 * lagged), tau^f(zhi) = rho_f u_*^2 (Eq. 16) and the steady solver's bottom (no slip on a
 * wall; on a bed its asymptote of Eqs. 22-24, which neglects the pore fluid's inertia below
 * zlo: its relaxation time there is lambda_b^2/nu, and u ~ exp(-depth/lambda_b)).  Backward
 * Euler is L-stable (no time step limit, no ringing after an impulsive start) and first
 * order in dt.
 *
 * Exact per step (to round-off): summing the nodes' balances,
 *   (P - P0)/dt = rho_f u_*^2 - tau^f(zlo) - sum_k h_k (F_k + A_k),
 *   P = sum_k h_k rho_f (1 - phi_k) ubar_k, ubar_k = (u_k + u_{k+1})/2,
 *   A_k = phi_k g_k (0 with archimedes off),
 *   g_k = w_k [F_k + rho_f (1 - phi_k) (ubar_k - ubar0_k)/dt],
 * g_k the cell's d_z tau^f, which Column::archimedes_force integrates over each grain, so
 * the grains receive exactly sum_k h_k A_k.  The cell data (phi, beta, gamma) are those of
 * the step; a change of phi between steps moves P by sum_k h_k rho_f (phi_old - phi_new)
 * ubar_k without a flux, the momentum of the fluid the grains displace (in Eq. 7 it leaves
 * through the vertical fluid flux the column does not resolve).
 *
 * Top boundary: a prescribed shear stress rho_f u_*^2, the steady column's (the inner,
 * constant-stress layer of a deep boundary layer: wind tunnels and the atmospheric surface
 * layer of aeolian saltation).  A change of u_* then reaches the bed by turbulent diffusion
 * from zhi, in a time ~(zhi - zlo)/(kappa u_*), so the column's height becomes a physical
 * parameter of an unsteady run.  A flume (open channel of depth H) would instead need a
 * free-slip top, tau^f(H) = 0, and a body force G = -d_x p^f (or rho_f g sin(slope)) acting
 * on the fluid, (1 - phi) G per volume, and on the grains through the Archimedes force
 * (phi G): not implemented.
 */
#ifndef SEDTRANS_RANS_COLUMN_UNSTEADY_H
#define SEDTRANS_RANS_COLUMN_UNSTEADY_H

#include <vector>

namespace rans_column {

class Grid;

// The inertia term of one backward-Euler step, held by Column (Column::solve_step): the step's
// rate 1/dt and the node velocities u0 it starts from.  rate 0 is the steady solve.
class Inertia {
 public:
  // A step of dt (> 0; infinity: the steady solve) from the node velocities u0.  Throws
  // std::invalid_argument naming dt when it is not > 0.
  void start(double dt, const std::vector<double> &u0);
  void stop();
  bool on() const { return rate_ > 0.0; }
  double rate() const { return rate_; }
  double dt() const { return dt_; }
  const std::vector<double> &u_start() const { return u0_; }
  // rho_f (1 - phi_k) (ubar_k - ubar0_k)/dt: the fluid's momentum gained per volume and time
  // in cell k at the node velocities u (the left side of Eq. 7)
  double cell_rate(int k, double rho, double phi, const std::vector<double> &u) const {
    return rho * (1.0 - phi) * rate_ * 0.5 * ((u[k] - u0_[k]) + (u[k + 1] - u0_[k + 1]));
  }
  // Adds cell k's inertia to its two half cells' control-volume sources S_i = a_i u_i - b_i,
  // with half_weight = (h_k/2) w_k rho_f (1 - phi_k) (see the equation above).
  void add_sources(int k, double half_weight, std::vector<double> &a, std::vector<double> &b) const {
    const double c = half_weight * rate_;
    a[k] += c;
    a[k + 1] += c;
    b[k] += c * u0_[k];
    b[k + 1] += c * u0_[k + 1];
  }
  // The fluid's own momentum gain rate in node i's control volume, sum over its half cells of
  // (h_k/2) rho_f (1 - phi_k) (u_i - u0_i)/dt: what node i's source holds besides what its
  // grains receive (for the grain-borne stress tau^p, Eq. 17).
  double node_rate(const Grid &g, int i, double rho, const std::vector<double> &phi,
                   const std::vector<double> &u) const;

 private:
  double rate_ = 0.0, dt_ = 0.0;  // 0: off
  std::vector<double> u0_;
};

// The fluid's momentum per unit area, P = sum_k h_k rho_f (1 - phi_k) ubar_k (the integral of
// rho_f (1 - phi) u dz with u linear in each cell), from cell volume fractions and node velocities.
double fluid_momentum(const Grid &g, double rho, const std::vector<double> &phi, const std::vector<double> &u);

}  // namespace rans_column

#endif
