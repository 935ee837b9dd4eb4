/* Horizontally averaged RANS column: see rans_column_solver.h.
 * Equation numbers refer to Duran, Andreotti & Claudin, Phys. Fluids 24,
 * 103306 (2012). */
#include "rans_column_solver.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace rans_column {

namespace {

const double kInf = std::numeric_limits<double>::infinity();
// Grains over the lowest `bed_average` of the column make it a bed when their
// mean volume fraction exceeds this; below it zlo is a smooth no-slip wall.
const double kBedPhi = 0.05;
// Convergence: Newton on u for fixed l (to near round-off, so that the discrete momentum
// balance holds with the l it used), then l and u alternated (a fixed-point iteration that
// converges linearly) until the last relative change c of either is below kOuterRelTol and
// the distance left to the fixed point, estimated from the contraction q = c / c_before as
// c q / (1 - q), is below kFixedPointTol.  A warm start contracts by ~1/40 per iteration
// (paper-size bed load: changes ~5e-3, 2e-4, 7e-7, 1.5e-8), where it stops after the
// change of 1.5e-8 with ~3e-10 left; at the slowest contraction seen (0.976, a cold start
// at R_e = 1000) it goes on to a change of ~2.5e-11.  1e-9 is far below the RK4 error of
// the mixing length (~1e-6, dz_fraction).  (Until 2026-12-20 every change had to fall
// below 1e-11: one or two more mixing integrations per solve, u within 1e-9 of this.)
const double kNewtonRelTol = 1e-13;
const double kOuterRelTol = 1e-7;
const double kFixedPointTol = 1e-9;
const double kNewtonEarly = 1e-3;
// the change expected of a warm start's first outer iteration (~4e-3 in paper-size bed load)
const double kWarmChange = 1e-3;
const int kMaxNewton = 60;
// The outer (Picard) iteration between l and u converges linearly.  At R_e = 1000 on an
// 18,401-cell column it can be slow: a cold start from a stress-map failure (12 d box,
// sedtrans.stress case Re1000) took 740 iterations, at 0.976 per iteration, where 400 had
// been the limit.  An iteration costs ~1 ms on such a column, and a warm start takes a few.
const int kMaxOuter = 4000;
const int kMaxNodes = 10000000;
// State layout version for restart files; after a solve_step, the step's inertia (its
// rate and start profile) follows the version-1 layout under version 2.
const double kStateVersion = 1.0;
const double kStateVersionInertia = 2.0;

}  // namespace

std::string format_number(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

const std::vector<RealParam> &real_params() {
  static const std::vector<RealParam> table = {
#define RANS_COLUMN_ENTRY(name, keyword, value, lo, lo_ok, required, doc) \
  {#name, keyword, &Params::name, lo, lo_ok, required, doc},
      RANS_COLUMN_REAL_PARAMS(RANS_COLUMN_ENTRY)
#undef RANS_COLUMN_ENTRY
  };
  return table;
}

void validate(const Params &p) {
  for (const RealParam &q : real_params()) {
    const double v = p.*q.member;
    const bool ok = std::isfinite(v) && (q.lower_allowed ? v >= q.lower : v > q.lower);
    if (!ok)
      throw std::invalid_argument(std::string(*q.keyword ? q.keyword : q.name) + " = " + format_number(v) +
                                  " is out of range: must be " + (q.lower_allowed ? ">= " : "> ") +
                                  format_number(q.lower));
  }
}

std::string check_fix_options(int update, int sample, int hold, double window) {
  const struct {
    const char *keyword;
    int value;
  } counts[] = {{"update", update}, {"sample", sample}, {"hold", hold}};
  for (const auto &c : counts)
    if (c.value < 1) return std::string(c.keyword) + " = " + std::to_string(c.value) + " is out of range: must be >= 1";
  if (update % sample != 0)
    return "update = " + std::to_string(update) + " must be a multiple of sample = " + std::to_string(sample) +
           " (every block between two solves holds the same samples)";
  if (sample % hold != 0)
    return "sample = " + std::to_string(sample) + " must be a multiple of hold = " + std::to_string(hold) +
           " (the samples are taken by the evaluations of the force)";
  if (!(window >= 1.0))
    return "window = " + format_number(window) + " is out of range: must be >= 1 (a block's weight is 1/window)";
  return "";
}

SolverError::SolverError(const std::string &q, double z, double v, const std::string &why)
    : std::runtime_error(q + " = " + format_number(v) + " at z = " + format_number(z) + ": " + why),
      quantity(q), height(z), value(v) {}

// ---------------------------------------------------------------------------
// Grid (Sec. II.D.2c): linear inside and just above the bed, geometric above.

Grid::Grid(double zlo, double zhi, double dz, double fine, double stretch, double dzmax) {
  if (!(std::isfinite(zlo) && std::isfinite(zhi) && zhi > zlo))
    throw std::invalid_argument("grid: need zhi > zlo, got zlo = " + format_number(zlo) +
                                ", zhi = " + format_number(zhi));
  if (!(dz > 0.0) || !std::isfinite(dz))
    throw std::invalid_argument("grid: dz must be > 0, got " + format_number(dz));
  if (!(fine >= 0.0))
    throw std::invalid_argument("grid: fine must be >= 0, got " + format_number(fine));
  if (!(stretch >= 1.0) || !std::isfinite(stretch))
    throw std::invalid_argument("grid: stretch must be >= 1, got " + format_number(stretch));
  if (!(dzmax >= dz))
    throw std::invalid_argument("grid: dzmax must be >= dz, got dzmax = " + format_number(dzmax) +
                                ", dz = " + format_number(dz));
  if ((zhi - zlo) / dz > kMaxNodes && stretch == 1.0)
    throw std::invalid_argument("grid: more than 1e7 cells; increase dz or stretch");

  z_.push_back(zlo);
  double step = dz;
  while (z_.back() < zhi) {
    if (z_.back() - zlo >= fine) step = std::min(step * stretch, dzmax);
    z_.push_back(z_.back() + step);
    if (static_cast<int>(z_.size()) > kMaxNodes)
      throw std::invalid_argument("grid: more than 1e7 cells; increase dz or stretch");
  }
  z_.back() = zhi;
  // A last cell shorter than half its neighbour is merged into it.
  const int n = static_cast<int>(z_.size());
  if (n > 2 && (z_[n - 1] - z_[n - 2]) < 0.5 * (z_[n - 2] - z_[n - 3])) z_.erase(z_.end() - 2);
  build_lookup();
}

Grid::Grid(const std::vector<double> &nodes) : z_(nodes) {
  if (z_.size() < 2) throw std::invalid_argument("grid: need at least two nodes");
  for (size_t i = 0; i + 1 < z_.size(); ++i)
    if (!(z_[i + 1] > z_[i]) || !std::isfinite(z_[i + 1]))
      throw std::invalid_argument("grid: node heights must be finite and strictly increasing");
  build_lookup();
}

void Grid::build_lookup() {
  const double zlo = z_.front(), zhi = z_.back();
  dmin_ = kInf;
  for (int k = 0; k < cells(); ++k) dmin_ = std::min(dmin_, h(k));
  inv_dmin_ = 1.0 / dmin_;
  const int nlook = static_cast<int>(std::ceil((zhi - zlo) / dmin_)) + 2;
  nlook_ = nlook;
  lookup_.resize(nlook);
  int k = 0;
  for (int j = 0; j < nlook; ++j) {
    const double zz = zlo + j * dmin_;
    while (k < cells() - 1 && zz >= z_[k + 1]) ++k;
    lookup_[j] = k;
  }
}


// ---------------------------------------------------------------------------
// Grain-scale formulas

void drag_linearised(const Params &p, double d, double u0, const double v[3], double &beta, double &force) {
  const double dx = u0 - v[0];
  const double slip = std::sqrt(dx * dx + v[1] * v[1] + v[2] * v[2]);
  // d f_x/du = c + |du| dc/d|du| (du_x/|du|)^2 (Eqs. 3-4)
  const DragLaw law(p);
  const double c = law.coefficient(d, slip);
  beta = DragLaw::derivative(c, law.slope(d, slip), dx, slip);
  force = c * dx;
}

// ---------------------------------------------------------------------------
// Column

Column::Column(const Params &params, const Grid &grid) : p_(params), g_(grid) {
  validate(p_);
  const int nc = g_.cells(), nn = g_.nodes();
  for (auto *v : {&phi_, &beta_, &gamma_, &b_phi_, &b_beta_, &b_gamma_}) v->assign(nc, 0.0);
  sample_.assign(3 * nc, 0.0);
  pending_.assign(4 * (nn + 1), 0.0);
  pending_ends_.assign(nc, 0.0);
  pending_count_.assign(nn + 1, 0);
  for (auto *v : {&u_, &dudz_, &ell_, &tauf_, &taup_, &src_a_, &src_b_, &res_, &jl_, &jd_, &ju_})
    v->assign(nn, 0.0);
  for (auto *v : {&ellc_, &tauc_, &dtauc_}) v->assign(nc, 0.0);
}

void Column::add_grain(double zc, double r, double beta, double force) {
  const double zb = std::max(zc - r, g_.zlo()), zt = std::min(zc + r, g_.zhi());
  if (zt <= zb) return;
  const int k0 = g_.locate(zb), k1 = g_.locate(zt), nc = g_.cells();
  double *vol = sample_.data(), *bet = vol + nc, *gam = bet + nc;
  // Volume (Eq. 10) by exact slices: a smooth phi that stays below 1 on fine grids.
  if (k1 - k0 <= 3) {
    double below = sphere_volume_below(zc, r, zb);
    for (int k = k0; k <= k1; ++k) {
      const double top = sphere_volume_below(zc, r, std::min(g_.z(k + 1), zt));
      vol[k] += top - below;
      below = top;
    }
  } else {
    // Many cells (the fine zone): O(1) per grain.  The volume below y = z - zlo is the
    // cubic V(y) = c0 + c1 y + c2 y^2 + c3 y^3 between the sphere's bottom and top; cell k
    // gets Q(k+1) - Q(k) + E(k), with Q(i) the sum of V over the grains whose span holds
    // node i strictly inside (difference arrays of the coefficients, summed up in
    // flush_volumes) and E the partial first and last cells.
    const double a = zc - r - g_.zlo();
    const double c3 = -kPi / 3.0, c2 = kPi * (r + a), c1 = -kPi * (2.0 * a * r + a * a),
                 c0 = kPi * (r * a * a + a * a * a / 3.0);
    double *d0 = &pending_[4 * (k0 + 1)], *d1 = &pending_[4 * (k1 + 1)];
    d0[0] += c0, d0[1] += c1, d0[2] += c2, d0[3] += c3;
    d1[0] -= c0, d1[1] -= c1, d1[2] -= c2, d1[3] -= c3;
    pending_ends_[k0] -= sphere_volume_below(zc, r, zb);
    pending_ends_[k1] += sphere_volume_below(zc, r, zt);
    ++pending_count_[k0 + 1];
    --pending_count_[k1 + 1];
    has_pending_ = true;
  }
  // Drag (Eq. 8) in the cell of the grain's centre, the paper's "grains at altitude z":
  // the sink stays local in u (spread over the sphere, the exponential bed profile would
  // feed the sink of a slice from the faster fluid above it, which has no decaying
  // solution), and gamma is such that at the current profile the cell takes exactly
  // the grain's force.
  if (zc <= g_.zlo() || zc >= g_.zhi()) return;
  const int kc = g_.locate(zc);
  bet[kc] += beta;
  gam[kc] += beta * 0.5 * (u_[kc] + u_[kc + 1]) - force;
}

void Column::flush_volumes() {
  if (!has_pending_) return;
  const int nc = g_.cells(), nn = g_.nodes();
  double *vol = sample_.data();
  double c[4] = {0.0, 0.0, 0.0, 0.0}, q_prev = 0.0;
  int active = 0;
  for (int i = 0; i < nn; ++i) {
    for (int j = 0; j < 4; ++j) c[j] += pending_[4 * i + j];
    active += pending_count_[i];
    // where no grain's span holds the node the sum is exactly 0 (no round-off carried up)
    if (active == 0) c[0] = c[1] = c[2] = c[3] = 0.0;
    const double y = g_.z(i) - g_.zlo();
    const double q = c[0] + y * (c[1] + y * (c[2] + y * c[3]));
    if (i > 0) vol[i - 1] += q - q_prev;
    q_prev = q;
  }
  for (int k = 0; k < nc; ++k) {
    vol[k] += pending_ends_[k];
    if (vol[k] < 0.0) vol[k] = 0.0;  // round-off of an empty cell
  }
  std::fill(pending_.begin(), pending_.end(), 0.0);
  std::fill(pending_ends_.begin(), pending_ends_.end(), 0.0);
  std::fill(pending_count_.begin(), pending_count_.end(), 0);
  has_pending_ = false;
}

void Column::end_sample(double area) {
  flush_volumes();
  const int nc = g_.cells();
  for (int k = 0; k < nc; ++k) {
    const double vol = area * g_.h(k);
    b_phi_[k] += sample_[k] / vol;
    b_beta_[k] += sample_[nc + k] / vol;
    b_gamma_[k] += sample_[2 * nc + k] / vol;
  }
  std::fill(sample_.begin(), sample_.end(), 0.0);
  ++nsamples_;
}

void Column::end_block(double weight) {
  if (nsamples_ == 0) return;
  const double w = have_average_ ? weight : 1.0;
  const double inv = 1.0 / nsamples_;
  for (int k = 0; k < g_.cells(); ++k) {
    phi_[k] = (1.0 - w) * phi_[k] + w * b_phi_[k] * inv;
    beta_[k] = (1.0 - w) * beta_[k] + w * b_beta_[k] * inv;
    gamma_[k] = (1.0 - w) * gamma_[k] + w * b_gamma_[k] * inv;
    b_phi_[k] = b_beta_[k] = b_gamma_[k] = 0.0;
  }
  nsamples_ = 0;
  have_average_ = true;
}

void Column::set_cells(const std::vector<double> &phi, const std::vector<double> &beta,
                       const std::vector<double> &gamma) {
  const size_t nc = static_cast<size_t>(g_.cells());
  if (phi.size() != nc || beta.size() != nc || gamma.size() != nc)
    throw std::invalid_argument("set_cells: arrays must have one value per cell (" +
                                std::to_string(nc) + ")");
  phi_ = phi;
  beta_ = beta;
  gamma_ = gamma;
  have_average_ = true;
}

void Column::check_cells() const {
  for (int k = 0; k < g_.cells(); ++k) {
    const double zm = 0.5 * (g_.z(k) + g_.z(k + 1));
    if (!std::isfinite(phi_[k])) throw SolverError("phi", zm, phi_[k], "non-finite volume fraction");
    if (phi_[k] < 0.0) throw SolverError("phi", zm, phi_[k], "negative volume fraction");
    if (phi_[k] >= 1.0)
      throw SolverError("phi", zm, phi_[k], "volume fraction >= 1 (overlapping grains?)");
    if (!std::isfinite(beta_[k]) || beta_[k] < 0.0)
      throw SolverError("beta", zm, beta_[k], "drag coefficient density must be finite and >= 0");
    if (!std::isfinite(gamma_[k])) throw SolverError("gamma", zm, gamma_[k], "non-finite grain momentum term");
  }
}

// Eq. 19 solved for du/dz: tau/rho = (nu + l^2 |u'|) u'.  This root form is
// exact as l -> 0 (u' = tau/(rho nu)) and holds for either sign of tau.
double Column::closure_dudz(double tau, double ell) const {
  const double s = tau / p_.rho;
  return 2.0 * s / (p_.nu + std::sqrt(p_.nu * p_.nu + 4.0 * ell * ell * std::fabs(s)));
}

// Eq. 21 (van Driest), distance measured from zlo.
double Column::mixing_vandriest(double zz) const {
  const double y = zz - g_.zlo();
  return p_.kappa * y * (-std::expm1(-y * p_.ustar / (p_.nu * p_.R_vd)));
}

namespace {
// dl/dz of Eq. 20, kappa [1 - exp(-sqrt(|u| l / (nu R_c)))], inline in compute_mixing's
// loop (a member function of a -fPIC library is not inlined), with 1/(nu R_c) set once.
// 1 - exp(-y) is formed with exp where y > 0.7 (exp(-y) < 0.5: no cancellation, within
// 2 ulp of expm1's value, and exp costs about half of expm1), with expm1 below.
struct MixingRate {
  double kappa, inv_nu_rc;
  double operator()(double u, double ell) const {
    const double y = std::sqrt(std::fabs(u) * std::max(ell, 0.0) * inv_nu_rc);
    return y > 0.7 ? kappa * (1.0 - std::exp(-y)) : -kappa * std::expm1(-y);
  }
};
}  // namespace

void Column::prepare_bottom() {
  // Bed or wall at zlo, from the grains in [zlo + a/2, zlo + 3a/2], a = bed_average: one
  // layer of the deep bed, clear of the grains centred below zlo that add volume but no drag.
  double hsum = 0.0, phis = 0.0, betas = 0.0, gammas = 0.0;
  const double lo = g_.zlo() + 0.5 * p_.bed_average, hi = g_.zlo() + 1.5 * p_.bed_average;
  for (int k = 0; k < g_.cells(); ++k) {
    const double zm = 0.5 * (g_.z(k) + g_.z(k + 1));
    if (zm > hi && hsum > 0.0) break;
    if (zm < lo && p_.bed_average > 0.0 && g_.z(k + 1) < hi) continue;
    hsum += g_.h(k);
    phis += phi_[k] * g_.h(k);
    betas += beta_[k] * g_.h(k);
    gammas += gamma_[k] * g_.h(k);
  }
  phis /= hsum;
  betas /= hsum;
  gammas /= hsum;
  bed_mode_ = phis > kBedPhi && betas > 0.0;
  if (bed_mode_) {
    // Eq. 23 generalised to the measured drag: u'' = beta/(rho nu (1-phi)) (u - u_inf);
    // for Stokes drag on monodisperse grains beta = 18 rho nu phi/d^2 and this is Eq. 23.
    const double ratio = p_.archimedes ? (1.0 - phis) : 1.0;
    lambda_b_ = std::sqrt(p_.rho * p_.nu * ratio / betas);
    u_inf_ = gammas / betas;
    if (!std::isfinite(lambda_b_) || !(lambda_b_ > 0.0))
      throw SolverError("lambda_b", g_.zlo(), lambda_b_, "bed penetration length (Eq. 23) is not positive");
  } else {
    lambda_b_ = 0.0;
    u_inf_ = 0.0;
  }
}

// Mixing length for the current u: Eq. 21 where asked, else Eq. 20 integrated upwards
// (one RK4 step per cell, u linear within a cell as in the finite volumes), from
// Eq. 26 on a bed or from the near-wall asymptote on a wall.
void Column::compute_mixing() {
  const int nc = g_.cells();
  if (p_.mixing == Mixing::vandriest) {
    for (int i = 0; i <= nc; ++i) ell_[i] = mixing_vandriest(g_.z(i));
    for (int k = 0; k < nc; ++k) ellc_[k] = mixing_vandriest(0.5 * (g_.z(k) + g_.z(k + 1)));
    return;
  }
  int k0 = 0;
  if (bed_mode_) {
    ell_[0] = p_.kappa * p_.kappa * lambda_b_ * lambda_b_ * std::fabs(u_[0]) / (p_.nu * p_.Rc);  // Eq. 26
  } else {
    // Near-wall asymptote of Eq. 20 in the viscous sub-layer u = a y:
    // dl/dy ~ kappa sqrt(a y l/(nu Rc))  =>  l = kappa^2 a y^3/(9 nu Rc).  Used over the first
    // cell, because l = 0 is also a solution of Eq. 20 and would stay laminar.
    const double h = g_.h(0), a = std::fabs(u_[1] - u_[0]) / h;
    const double c = p_.kappa * p_.kappa * a / (9.0 * p_.nu * p_.Rc);
    ell_[0] = 0.0;
    ellc_[0] = c * 0.125 * h * h * h;
    ell_[1] = c * h * h * h;
    k0 = 1;
  }
  const MixingRate mixing_rate{p_.kappa, 1.0 / (p_.nu * p_.Rc)};
  // One RK4 step per cell: the rate at the cell's top is the next cell's first stage, so a
  // cell costs four rates, and l at the cell centre (the finite-volume face, ellc_) is the
  // cubic Hermite interpolant of the step's ends and rates (fourth order, as the step).
  // Against 32 RK4 steps per cell on 48 paper-size bed-load solves, u is within 7.1e-6
  // (two half steps per cell, the scheme until 2026-12-20, at twice the cost: 4.7e-6),
  // l within 1.2e-6 of its maximum.
  double f0 = mixing_rate(u_[k0], ell_[k0]);
  for (int k = k0; k < nc; ++k) {
    const double h = g_.h(k), u1 = u_[k + 1], um = 0.5 * (u_[k] + u1), l0 = ell_[k];
    const double k1 = f0;
    const double k2 = mixing_rate(um, l0 + 0.5 * h * k1);
    const double k3 = mixing_rate(um, l0 + 0.5 * h * k2);
    const double k4 = mixing_rate(u1, l0 + h * k3);
    const double l1 = l0 + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    f0 = mixing_rate(u1, l1);
    ellc_[k] = 0.5 * (l0 + l1) + 0.125 * h * (k1 - f0);
    ell_[k + 1] = l1;
  }
}

// Finite volumes for Eq. 15 with the closure Eq. 19: u at nodes, tau^f at cell centres
// from the cell's slope, one control volume per node (between the neighbouring cell
// centres).  Node i balances  tau_i - tau_{i-1} = S_i = a_i u_i - b_i,  the force density of
// Eqs. 8-9 (divided by 1 - phi, Eq. 18b) integrated over its control volume.  Top: tau = rho u_*^2
// (Eq. 16).  Bottom: no slip on a wall (Sec. II.D.1), or on a bed the asymptote of Eqs. 22-24,
// tau = rho nu (u - u_inf)/lambda_b.  Solved by Newton's method (tridiagonal) for fixed l.
void Column::newton_velocity(double T, double rel_tol) {
  const int nc = g_.cells(), nn = g_.nodes();
  const int first = bed_mode_ ? 0 : 1;
  if (!bed_mode_) u_[0] = 0.0;
  for (int it = 0;; ++it) {
    if (it > kMaxNewton)
      throw SolverError("u", g_.zhi(), u_.back(), "profile fails to converge (Newton iterations exhausted)");
    double rmax = 0.0;
    for (int k = 0; k < nc; ++k) {
      const double g = (u_[k + 1] - u_[k]) / g_.h(k), l2 = ellc_[k] * ellc_[k];
      tauc_[k] = p_.rho * (p_.nu + l2 * std::fabs(g)) * g;  // Eq. 19
      dtauc_[k] = p_.rho * (p_.nu + 2.0 * l2 * std::fabs(g)) / g_.h(k);
    }
    for (int i = first; i < nn; ++i) {
      const double upper = (i == nn - 1) ? T : tauc_[i];
      double lower, dlower;
      if (i == 0) {
        lower = p_.rho * p_.nu * (u_[0] - u_inf_) / lambda_b_;
        dlower = p_.rho * p_.nu / lambda_b_;
      } else {
        lower = tauc_[i - 1];
        dlower = 0.0;
      }
      res_[i] = upper - lower - (src_a_[i] * u_[i] - src_b_[i]);
      rmax = std::max(rmax, std::fabs(res_[i]));
      // Jacobian row: d/du_{i-1}, d/du_i, d/du_{i+1}
      jl_[i] = (i > 0) ? dtauc_[i - 1] : 0.0;
      ju_[i] = (i < nn - 1) ? dtauc_[i] : 0.0;
      jd_[i] = -((i < nn - 1) ? dtauc_[i] : 0.0) - ((i > 0) ? dtauc_[i - 1] : 0.0) - dlower - src_a_[i];
    }
    if (!std::isfinite(rmax)) throw SolverError("tau_f", g_.zhi(), rmax, "non-finite momentum residual");
    // Thomas algorithm on rows first..nn-1 (diagonally dominant: jd < 0, |jd| >= |jl| + |ju|).
    for (int i = first + 1; i < nn; ++i) {
      const double m = jl_[i] / jd_[i - 1];
      jd_[i] -= m * ju_[i - 1];
      res_[i] -= m * res_[i - 1];
    }
    double dmax = 0.0, umax = 0.0;
    res_[nn - 1] /= jd_[nn - 1];
    for (int i = nn - 2; i >= first; --i) res_[i] = (res_[i] - ju_[i] * res_[i + 1]) / jd_[i];
    for (int i = first; i < nn; ++i) {
      u_[i] -= res_[i];
      dmax = std::max(dmax, std::fabs(res_[i]));
      umax = std::max(umax, std::fabs(u_[i]));
    }
    ++iterations_;
    if (!std::isfinite(dmax)) throw SolverError("u", g_.zhi(), dmax, "non-finite Newton update");
    if (dmax <= rel_tol * std::max(umax, std::numeric_limits<double>::min()) || dmax == 0.0) break;
  }
}

void Column::solve() {
  inertia_.stop();
  solve_profile();
}

void Column::solve_step(double dt) {
  inertia_.start(dt, u_);
  solve_profile();
}

double Column::fluid_momentum() const { return rans_column::fluid_momentum(g_, p_.rho, phi_, u_); }

void Column::solve_profile() {
  check_cells();
  prepare_bottom();
  const double T = p_.rho * p_.ustar * p_.ustar;  // Eq. 16: tau^f -> rho u_*^2 above the grains
  const int nc = g_.cells(), nn = g_.nodes();
  // Control-volume integrals of F_x/(1 - phi): S_i = a_i u_i - b_i.
  for (int i = 0; i < nn; ++i) src_a_[i] = src_b_[i] = 0.0;
  for (int k = 0; k < nc; ++k) {
    const double w = 0.5 * g_.h(k) / (p_.archimedes ? 1.0 - phi_[k] : 1.0);
    src_a_[k] += w * beta_[k];
    src_a_[k + 1] += w * beta_[k];
    src_b_[k] += w * gamma_[k];
    src_b_[k + 1] += w * gamma_[k];
    // the fluid's inertia over a step (rans_column_unsteady.h), joining the sink F_x
    if (inertia_.on()) inertia_.add_sources(k, w * p_.rho * (1.0 - phi_[k]), src_a_, src_b_);
  }
  iterations_ = 0;
  std::vector<double> u_prev, ell_prev;
  const double tiny = std::numeric_limits<double>::min();
  double change = solves_ > 0 ? kWarmChange : 1.0;  // relative change of u or l in the last outer iteration
  for (int outer = 0;; ++outer) {
    if (outer > kMaxOuter)
      throw SolverError("ell", g_.zhi(), ell_.back(),
                        "profile fails to converge (mixing length and velocity do not settle)");
    ell_prev = ell_;
    // A warm start's first Newton uses the l of the last solve (what its last Newton used)
    // rather than l recomputed from the last solve's u: the same fixed point, one mixing
    // integration fewer.
    if (outer > 0 || solves_ == 0) compute_mixing();
    u_prev = u_;
    // While l is still moving, Newton stops once its step is 1e-3 of the last outer change
    // (finer digits would be overwritten by the next l); the l that ends the iteration
    // gets a Newton to kNewtonRelTol below.
    const double newton_tol = std::max(kNewtonRelTol, kNewtonEarly * change);
    newton_velocity(T, newton_tol);
    double du = 0.0, umax = 0.0, dl = 0.0, lmax = 0.0;
    for (int i = 0; i < nn; ++i) {
      du = std::max(du, std::fabs(u_[i] - u_prev[i]));
      umax = std::max(umax, std::fabs(u_[i]));
      dl = std::max(dl, std::fabs(ell_[i] - ell_prev[i]));
      lmax = std::max(lmax, ell_[i]);
    }
    const double before = change;
    change = std::max(du / std::max(umax, tiny), dl / std::max(lmax, tiny));
    // contraction of the last iteration (at most 0.999: a change that did not shrink
    // leaves ~1000 c to go); none after the first, whose change has no predecessor
    const double q = outer > 0 && before > 0.0 ? std::min(change / before, 0.999) : 0.999;
    if (outer > 0 && change <= kOuterRelTol && change * q / (1.0 - q) <= kFixedPointTol) {
      if (newton_tol > kNewtonRelTol) newton_velocity(T, kNewtonRelTol);
      break;
    }
  }
  // l is kept as Newton used it, so the discrete momentum balance holds exactly.
  finish_profile(T);
  prepare_forces();
  ++solves_;
}

double Column::cell_force_density(int k) const {
  return beta_[k] * 0.5 * (u_[k] + u_[k + 1]) - gamma_[k];  // Eqs. 8-9, cell mean of u
}

// dtau^f/dz per cell as in the discrete balance (Eq. 15, or Eq. 18a's F_x alone with
// archimedes off), and what the per-grain lookups evaluate in cell k: the moments
// G_n(y) = int_0^y g y'^n dy' (y = z - zlo) as e_n + g y^(n+1)/(n+1), from the running
// moments M_n up to node k, and the Hermite cubic of u in s = z - z_k (expanded from
// t = s/h), so the per-grain work has no division and reads one table row.
void Column::prepare_forces() {
  const int nc = g_.cells();
  gcell_.assign(nc, 0.0);
  cellpoly_.assign(4 * static_cast<size_t>(nc), 0.0);
  ucubic_.assign(4 * static_cast<size_t>(nc), 0.0);
  double m0 = 0.0, m1 = 0.0, m2 = 0.0;  // M_n(z_k)
  for (int k = 0; k < nc; ++k) {
    double fx = cell_force_density(k);
    if (inertia_.on()) fx += inertia_.cell_rate(k, p_.rho, phi_[k], u_);  // d_z tau^f of a step
    const double g = p_.archimedes ? fx / (1.0 - phi_[k]) : fx;
    gcell_[k] = g;
    const double y0 = g_.z(k) - g_.zlo(), y1 = g_.z(k + 1) - g_.zlo();
    double *e = &cellpoly_[4 * static_cast<size_t>(k)];
    e[0] = g;
    e[1] = m0 - g * y0;
    e[2] = m1 - g * 0.5 * y0 * y0;
    e[3] = m2 - g * y0 * y0 * y0 / 3.0;
    m0 += g * (y1 - y0);
    m1 += g * 0.5 * (y1 * y1 - y0 * y0);
    m2 += g * (y1 * y1 * y1 - y0 * y0 * y0) / 3.0;
    const double h = g_.h(k), u0 = u_[k], u1 = u_[k + 1], s0 = h * dudz_[k], s1 = h * dudz_[k + 1];
    double *c = &ucubic_[4 * static_cast<size_t>(k)];
    c[0] = u0;
    c[1] = dudz_[k];
    c[2] = (3.0 * (u1 - u0) - 2.0 * s0 - s1) / (h * h);
    c[3] = (2.0 * (u0 - u1) + s0 + s1) / (h * h * h);
  }
}

double Column::archimedes_force(double zc, double r) const {
  if (!p_.archimedes || gcell_.empty()) return 0.0;
  const double a = std::max(zc - r, g_.zlo()), b = std::min(zc + r, g_.zhi());
  if (b <= a) return 0.0;
  return lookups().sphere_integral(zc, r, a, b);
}

Column::Budget Column::momentum_budget() const {
  Budget b;
  for (int k = 0; k < g_.cells(); ++k) {
    const double fx = cell_force_density(k) * g_.h(k);
    b.drag += fx;
    if (!inertia_.on()) {
      if (p_.archimedes) b.archimedes += phi_[k] * fx / (1.0 - phi_[k]);
      continue;
    }
    const double gain = inertia_.cell_rate(k, p_.rho, phi_[k], u_) * g_.h(k);
    b.inertia += gain;
    if (p_.archimedes) b.archimedes += phi_[k] * (fx + gain) / (1.0 - phi_[k]);  // phi_k g_k h_k
  }
  b.loss = p_.rho * p_.ustar * p_.ustar - tauf_[0];
  return b;
}

void Column::finish_profile(double T) {
  const int nc = g_.cells(), nn = g_.nodes();
  for (int k = 0; k < nc; ++k) {
    const double g = (u_[k + 1] - u_[k]) / g_.h(k);
    tauc_[k] = p_.rho * (p_.nu + ellc_[k] * ellc_[k] * std::fabs(g)) * g;
  }
  // tau^p (Eq. 18b) at cell centres, summed from the top over the control volumes above:
  // with the discrete balance satisfied, tau^f + tau^p = rho u_*^2 (Eq. 16) to round-off.
  // After a step, what the grains receive only: the fluid's own momentum gain is taken out
  // of each node's source, and tau^f + tau^p + that gain above = rho u_*^2.
  auto grains_share = [&](int i) {
    const double s = src_a_[i] * u_[i] - src_b_[i];
    return inertia_.on() ? s - inertia_.node_rate(g_, i, p_.rho, phi_, u_) : s;
  };
  std::vector<double> taupc(nc);
  double sum = grains_share(nn - 1);
  for (int k = nc - 1; k >= 0; --k) {
    taupc[k] = sum;
    sum += grains_share(k);
  }
  // At nodes: linear interpolation between cell centres; the ends take the boundary values.
  tauf_[nn - 1] = T;
  taup_[nn - 1] = 0.0;
  const double s0 = src_a_[0] * u_[0] - src_b_[0];
  tauf_[0] = tauc_[0] - s0;
  taup_[0] = taupc[0] + grains_share(0);
  for (int i = 1; i < nn - 1; ++i) {
    const double hl = g_.h(i - 1), hr = g_.h(i);
    tauf_[i] = (tauc_[i - 1] * hr + tauc_[i] * hl) / (hl + hr);
    taup_[i] = (taupc[i - 1] * hr + taupc[i] * hl) / (hl + hr);
  }
  for (int i = 0; i < nn; ++i) {
    dudz_[i] = closure_dudz(tauf_[i], ell_[i]);
    if (!std::isfinite(u_[i])) throw SolverError("u", g_.z(i), u_[i], "non-finite fluid velocity");
    if (!std::isfinite(tauf_[i])) throw SolverError("tau_f", g_.z(i), tauf_[i], "non-finite fluid stress");
    if (!std::isfinite(dudz_[i])) throw SolverError("dudz", g_.z(i), dudz_[i], "non-finite shear rate");
    if (!(ell_[i] >= 0.0) || !std::isfinite(ell_[i]))
      throw SolverError("ell", g_.z(i), ell_[i], "mixing length must be finite and >= 0");
  }
}

namespace {
// Cubic Hermite interpolation in cell k from the node values and slopes.
inline double hermite(const Grid &g, const std::vector<double> &u, const std::vector<double> &dudz, int k,
                      double zz) {
  const double h = g.h(k), t = (zz - g.z(k)) / h, t2 = t * t, t3 = t2 * t;
  return (2.0 * t3 - 3.0 * t2 + 1.0) * u[k] + (t3 - 2.0 * t2 + t) * h * dudz[k] +
         (-2.0 * t3 + 3.0 * t2) * u[k + 1] + (t3 - t2) * h * dudz[k + 1];
}
}  // namespace

double Column::velocity(double zz) const {
  if (zz <= g_.zlo()) return 0.0;
  if (zz >= g_.zhi()) return u_.back();
  const int k = g_.locate(zz);
  if (ucubic_.empty()) return hermite(g_, u_, dudz_, k, zz);  // before the first solve
  return lookups().cubic_u(k, zz);
}

double Column::dtau_dz(double zz) const {
  if (zz <= g_.zlo() || zz >= g_.zhi() || gcell_.empty()) return 0.0;
  return gcell_[g_.locate(zz)];
}

namespace {
// Half-cell weighted average at nodes of a per-cell quantity q(k).
template <class F>
std::vector<double> to_nodes(const Grid &g, F q) {
  std::vector<double> out(g.nodes());
  const int nc = g.cells();
  out[0] = q(0, 0);
  out[nc] = q(nc - 1, nc);
  for (int i = 1; i < nc; ++i) {
    const double hl = g.h(i - 1), hr = g.h(i);
    out[i] = (q(i - 1, i) * hl + q(i, i) * hr) / (hl + hr);
  }
  return out;
}
}  // namespace

std::vector<double> Column::node_phi() const {
  return to_nodes(g_, [&](int k, int) { return phi_[k]; });
}

std::vector<double> Column::node_fx() const {
  return to_nodes(g_, [&](int k, int i) { return beta_[k] * u_[i] - gamma_[k]; });
}

// The state after its layout version and the grid (node count, then heights), in the order
// of the restart file: member, name, what it is.  pack_state, unpack_state and state_parts
// (the restart list of fix_rans_column/README.md) all come from this list.
#define RANS_COLUMN_STATE(X)                                                                              \
  X(have_average_, "have_average", "whether the running cell averages hold data (0 before the first block)") \
  X(nsamples_, "samples", "number of samples in the open block")                                          \
  X(solves_, "solves", "number of fluid solves so far (a restarted fix with solves > 0 does not re-solve at setup)") \
  X(phi_, "phi", "running cell averages: volume fraction phi_k (Eq. 10), per cell")                       \
  X(beta_, "beta", "running cell averages: beta_k, the drag's derivative in u per volume, per cell")     \
  X(gamma_, "gamma", "running cell averages: gamma_k, per cell (F_x = beta_k ubar_k - gamma_k, Eqs. 8-9)") \
  X(b_phi_, "block_phi", "the open block's sum of closed samples: volume fraction, per cell")           \
  X(b_beta_, "block_beta", "the open block's sum of closed samples: beta, per cell")                    \
  X(b_gamma_, "block_gamma", "the open block's sum of closed samples: gamma, per cell")                 \
  X(u_, "u", "fluid velocity u at the nodes (the profile of the last solve)")                            \
  X(dudz_, "dudz", "du/dz at the nodes")                                                                  \
  X(ell_, "ell", "mixing length l at the nodes (Eq. 20 or 21)")                                           \
  X(ellc_, "ell_centres", "mixing length at the cell centres (the finite-volume faces)")                 \
  X(tauf_, "tau_f", "fluid-borne shear stress tau_f at the nodes (Eq. 19)")                               \
  X(taup_, "tau_p", "grain-borne shear stress tau_p at the nodes (Eq. 18b)")                              \
  X(bed_mode_, "bed_mode", "bottom condition of the last solve: 1 bed (Eqs. 22-26), 0 smooth wall")      \
  X(lambda_b_, "lambda_b", "penetration length of the bed asymptote (Eq. 23)")                            \
  X(u_inf_, "u_inf", "the bed asymptote's velocity gamma/beta at zlo")

namespace {
void put(std::vector<double> &b, double v) { b.push_back(v); }
void put(std::vector<double> &b, const std::vector<double> &v) { b.insert(b.end(), v.begin(), v.end()); }
template <class Next>
void get(Next &next, double &v) {
  v = next();
}
template <class Next>
void get(Next &next, int &v) {
  v = static_cast<int>(next());
}
template <class Next>
void get(Next &next, bool &v) {
  v = next() != 0.0;
}
template <class Next>
void get(Next &next, std::vector<double> &v) {
  for (double &x : v) x = next();
}
}  // namespace

const std::vector<Column::StatePart> &Column::state_parts() {
  static const std::vector<StatePart> parts = {
      {"version", "layout version of the state"},
      {"grid", "number of grid nodes, then their heights z_0 .. z_N"},
#define RANS_COLUMN_STATE_PART(member, name, doc) {name, doc},
      RANS_COLUMN_STATE(RANS_COLUMN_STATE_PART)
#undef RANS_COLUMN_STATE_PART
  };
  return parts;
}

std::vector<double> Column::pack_state() const {
  std::vector<double> b;
  b.push_back(inertia_.on() ? kStateVersionInertia : kStateVersion);
  b.push_back(g_.nodes());
  b.insert(b.end(), g_.nodes_z().begin(), g_.nodes_z().end());
#define RANS_COLUMN_PACK(member, name, doc) put(b, member);
  RANS_COLUMN_STATE(RANS_COLUMN_PACK)
#undef RANS_COLUMN_PACK
  if (inertia_.on()) {  // version 2: the step's inertia follows (its rate and start profile)
    b.push_back(inertia_.dt());
    b.insert(b.end(), inertia_.u_start().begin(), inertia_.u_start().end());
  }
  return b;
}

Grid Column::state_grid(const std::vector<double> &b) {
  if (b.size() < 2 || (b[0] != kStateVersion && b[0] != kStateVersionInertia))
    throw std::invalid_argument("restart state has an unknown layout version");
  const size_t nn = static_cast<size_t>(b[1]);
  if (b.size() < 2 + nn) throw std::invalid_argument("restart state is truncated");
  return Grid(std::vector<double>(b.begin() + 2, b.begin() + 2 + nn));
}

void Column::unpack_state(const std::vector<double> &b) {
  size_t n = 0;
  auto next = [&]() {
    if (n >= b.size()) throw std::invalid_argument("restart state is truncated");
    return b[n++];
  };
  const double version = next();
  if (version != kStateVersion && version != kStateVersionInertia)
    throw std::invalid_argument("restart state has an unknown layout version");
  const int nn = static_cast<int>(next());
  if (nn != g_.nodes())
    throw std::invalid_argument("restart grid has " + std::to_string(nn) + " nodes, this fix's grid " +
                                std::to_string(g_.nodes()) + ": grid keywords changed since the restart");
  for (int i = 0; i < nn; ++i) {
    const double zz = next();
    if (std::fabs(zz - g_.z(i)) > 1e-12 * (std::fabs(g_.zhi()) + std::fabs(g_.zlo()) + 1.0))
      throw std::invalid_argument("restart grid node " + std::to_string(i) + " differs from this fix's grid");
  }
#define RANS_COLUMN_UNPACK(member, name, doc) get(next, member);
  RANS_COLUMN_STATE(RANS_COLUMN_UNPACK)
#undef RANS_COLUMN_UNPACK
  inertia_.stop();
  if (version == kStateVersionInertia) {
    const double dt = next();
    std::vector<double> u0(nn);
    for (auto &x : u0) x = next();
    inertia_.start(dt, u0);
  }
  if (n != b.size()) throw std::invalid_argument("restart state has trailing data");
  if (solves_ > 0) prepare_forces();
}

}  // namespace rans_column
