/* Horizontally averaged RANS column with a mixing-length closure.
 *
 * The fluid part of Duran, Andreotti & Claudin, "Numerical simulation of
 * turbulent sediment transport, from bed load to saltation", Phys. Fluids 24,
 * 103306 (2012), Secs. II.B-II.D (Eqs. 2-26).  Pure C++: no LIGGGHTS type
 * appears here, so the solver is tested on its own and called from Python
 * through rans_column_capi.h.
 *
 * Units: whatever consistent units the caller uses (the deck's own).  Below,
 * "stress" is force/area, "force density" force/volume, rho the fluid density,
 * nu the kinematic viscosity.
 *
 * The column spans [zlo, zhi] on a grid of nodes z_0 = zlo < ... < z_N = zhi;
 * cell k is [z_k, z_{k+1}].  Per cell the grains enter through three averages
 * (Eqs. 8-11, with the drag linearised in the fluid velocity so the coupling
 * is implicit in u):
 *   phi_k    volume fraction of grains (Eq. 10)
 *            (each grain's volume shared among the cells by exact slice volumes)
 *   beta_k   sum over the grains centred in cell k of beta_p / (cell volume),
 *            where beta_p = d f_x/du is the derivative of the grain's horizontal
 *            drag (Eq. 3) at the profile of the last solve, u0
 *   gamma_k  sum over the same grains of (beta_p ubar0_k - f_p) / (cell volume),
 *            with f_p the grain's drag at u0(z_p) and ubar0_k the mean of u0 over
 *            cell k
 * so that the horizontal drag force density on the grains is
 *   F_x = beta_k ubar_k - gamma_k  (Eqs. 8-9; ubar_k the cell mean of u).
 * This form is conservative: at the profile the drag was linearised at, cell k
 * takes exactly the forces f_p of its grains, so the fluid loses exactly the force
 * the grains receive (Eqs. 15-18); the linearisation only governs how the sink
 * responds to a change of u within one solve, which keeps the coupling
 * implicit.  The horizontal Archimedes force (Eq. 14) on a grain is the
 * integral of dtau_f/dz over its sphere (archimedes_force), so it too equals
 * what the fluid's 1/(1 - phi) term (Eqs. 15, 18b) takes from the column.
 */
#ifndef SEDTRANS_RANS_COLUMN_SOLVER_H
#define SEDTRANS_RANS_COLUMN_SOLVER_H

#include <algorithm>
#include <cmath>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <stdexcept>
#include <string>
#include <vector>

#include "rans_column_unsteady.h"

namespace rans_column {

enum class Mixing { differential, vandriest };

// The column's real-valued parameters, declared once: field, fix keyword (empty: not a
// keyword of its own), default, lower bound, whether the bound is allowed, whether the
// fix requires it, and what it is.  Params, the range check (validate), the fix's
// keywords, the failure file and the C API (hence Python's ColumnParams) all come
// from this list.
#define RANS_COLUMN_REAL_PARAMS(X)                                                                       \
  X(rho, "density", 0.0, 0.0, false, true, "fluid density rho_f (mass/length^3)")                       \
  X(nu, "viscosity", 0.0, 0.0, false, true, "kinematic viscosity nu (length^2/time)")                   \
  X(ustar, "ustar", 0.0, 0.0, true, true,                                                                \
    "shear velocity u_* imposed at zhi, tau_f = rho_f u_*^2 (Eq. 16); 0 = still fluid")                  \
  X(kappa, "kappa", 0.4, 0.0, false, false, "von Karman constant (Eqs. 20, 21, 26): the paper's 0.4")   \
  X(Rc, "Rc", 7.0, 0.0, false, false,                                                                    \
    "critical mixing-length Reynolds number R_c (Eq. 20): the paper's fit to van Driest (Fig. 1)")       \
  X(R_vd, "mixing vandriest RVD", 26.0, 0.0, false, false,                                               \
    "van Driest constant (Eq. 21), used with mixing vandriest: the paper's 26")                          \
  X(cd_inf, "cdinf", 0.5, 0.0, true, false, "C_d^infinity of Eq. 4: the paper's 0.5")                    \
  X(Ru_c, "Ruc", 24.0, 0.0, true, false,                                                                 \
    "R_u^c of Eq. 4: the paper's 24, the Stokes drag 3 pi rho_f nu d as R_u -> 0")                       \
  X(bed_average, "", 0.0, 0.0, true, false,                                                              \
    "thickness a of the layer [zlo + a/2, zlo + 3a/2] whose mean grain data set the bed asymptote "      \
    "(Eqs. 22-26); 0: the lowest cell alone (the fix uses the mean diameter)")

struct Params {
#define RANS_COLUMN_MEMBER(name, keyword, value, lo, lo_ok, required, doc) double name = value;
  RANS_COLUMN_REAL_PARAMS(RANS_COLUMN_MEMBER)
#undef RANS_COLUMN_MEMBER
  Mixing mixing = Mixing::differential;  // Eq. 20 (the paper's) or Eq. 21
  // true: tau^p = int phi/(1-phi) F dz (Eq. 18b), i.e. the horizontal
  // Archimedes term of Eq. 14 is applied to the grains; false: Eq. 18a without it.
  bool archimedes = true;
};

// One entry of RANS_COLUMN_REAL_PARAMS, for callers that loop over the parameters.
struct RealParam {
  const char *name, *keyword;
  double Params::*member;
  double lower;
  bool lower_allowed, required;
  const char *doc;
};
const std::vector<RealParam> &real_params();
// Throws std::invalid_argument "KEYWORD = VALUE is out of range: must be > LOWER" for the
// first parameter outside its range (the one place the ranges are checked).
void validate(const Params &p);
// v as every error message prints it (10 significant digits).
std::string format_number(double v);

// Defaults of the fix's numerical keywords, declared once with their reasons: field, fix
// keyword (empty: not a keyword of its own), default, what it is and why.  They reach Python
// through the C API and fix_rans_column/README.md lists them (a test compares the two).
#define RANS_COLUMN_FIX_DEFAULTS(X)                                                                      \
  X(dz_fraction, "dzfraction", 0.2, "dz = this x min(lambda_b d_mean, nu/u_*) (Sec. II.D.2c): 0.2 keeps " \
    "the RK4 error of the mixing length ~1e-6 of its maximum (1.2e-6 at the paper's size against 32 "    \
    "steps per cell)")                                                                                   \
  X(phi_bed_ref, "", 0.6, "phi_b of lambda_b in the default dz: the paper's phi_b = 0.6 (Eq. 23)")       \
  X(stretch, "stretch", 1.05, "cell growth above the fine zone: the paper's exponential steps (Sec. II.D.2c)") \
  X(fine_margin, "", 2.0, "fine zone: top of the highest grain at creation + this many mean diameters") \
  X(update, "update", 100, "steps between fluid solves: ~0.06 sqrt(d/g) at dt = t_c/50, far below a "  \
    "grain's drag relaxation time (>~ 1 sqrt(d/g)); the drag is implicit in u")                          \
  X(sample, "sample", 10, "steps between drag samples: 10 per solve")                                   \
  X(hold, "hold", 1, "steps the whole fluid force on a grain (drag included) is held between two "      \
    "evaluations; 1: evaluated every step, the paper's scheme")                                          \
  X(window, "window", 1.0, "blocks in the running average of the cell data: the latest block only")

namespace fix_defaults {
#define RANS_COLUMN_DEFAULT(name, keyword, value, doc) constexpr double name = value;
RANS_COLUMN_FIX_DEFAULTS(RANS_COLUMN_DEFAULT)
#undef RANS_COLUMN_DEFAULT
}  // namespace fix_defaults

// The rules between the fix's sampling keywords, written once: update, sample and hold whole
// numbers >= 1, update a multiple of sample (every block between two solves holds the same
// samples), sample a multiple of hold (the samples are taken by the force evaluations), and
// window >= 1 (a block's weight 1/window in the running average).  Returns "" when they hold,
// else a message naming the keyword, its value and the rule, e.g. "update = 15 must be a
// multiple of sample = 10 (...)".  The fix's parse and, through rc_check_fix_options, Python
// call it.
std::string check_fix_options(int update, int sample, int hold, double window);

// Raised for any non-finite or unphysical value; names height and quantity.
class SolverError : public std::runtime_error {
 public:
  SolverError(const std::string &quantity, double height, double value, const std::string &why);
  std::string quantity;
  double height;
  double value;
};

constexpr double kPi = 3.14159265358979323846;

// Grid of Sec. II.D.2c: uniform spacing dz from zlo up to zlo + fine, then
// growing geometrically by `stretch` per cell up to at most dzmax, ending
// exactly at zhi.
class Grid {
 public:
  Grid(double zlo, double zhi, double dz, double fine, double stretch, double dzmax);
  // A grid from explicit node heights (strictly increasing), e.g. from a restart file.
  explicit Grid(const std::vector<double> &nodes);
  int cells() const { return static_cast<int>(z_.size()) - 1; }
  int nodes() const { return static_cast<int>(z_.size()); }
  double z(int i) const { return z_[i]; }
  double h(int k) const { return z_[k + 1] - z_[k]; }
  double zlo() const { return z_.front(); }
  double zhi() const { return z_.back(); }
  // Cell containing height zz (zlo <= zz <= zhi), O(1): a lookup table on the finest
  // spacing, then at most a step or two.
  int locate(double zz) const {
    int j = static_cast<int>((zz - z_.front()) * inv_dmin_);
    j = j < 0 ? 0 : (j >= nlook_ ? nlook_ - 1 : j);
    int k = lookup_[j];
    const int last = static_cast<int>(z_.size()) - 2;
    while (k < last && zz >= z_[k + 1]) ++k;
    while (k > 0 && zz < z_[k]) --k;
    return k;
  }
  const std::vector<double> &nodes_z() const { return z_; }
  // the lookup table (cell at zlo + j dmin), for the per-grain lookups (Column::Lookups)
  const int *lookup_table() const { return lookup_.data(); }
  int lookup_size() const { return nlook_; }
  double inv_dmin() const { return inv_dmin_; }

 private:
  void build_lookup();
  std::vector<double> z_;
  std::vector<int> lookup_;  // cell at zlo + j*dmin_
  double dmin_, inv_dmin_;
  int nlook_;
};

// Drag coefficient c_p with f_drag = c_p (u - u^p) (Eqs. 3-4), written in a
// form that stays finite as the slip speed -> 0 (Stokes: 3 pi rho nu d):
// f = (pi/8) rho d^2 C_d |du| du with C_d = (sqrt(Cd_inf) + sqrt(Ru_c/R_u))^2,
// R_u = |du| d / nu, so C_d |du| = (sqrt(Cd_inf |du|) + sqrt(Ru_c nu / d))^2, and
// c_p = (pi/8) rho d [Cd_inf d |du| + 2 sqrt(Cd_inf Ru_c nu) sqrt(d |du|) + Ru_c nu]:
// one square root and no division per grain once the constants are set.  The fix
// evaluates it for every grain at every evaluation of the forces (every step at hold 1).
class DragLaw {
 public:
  explicit DragLaw(const Params &p)
      : k_(0.125 * kPi * p.rho), cd_(p.cd_inf),
        cross_(2.0 * std::sqrt(p.cd_inf * p.Ru_c * p.nu)), stokes_(p.Ru_c * p.nu) {}
  double coefficient(double d, double slip) const {
    return k_ * d * (cd_ * d * slip + cross_ * std::sqrt(d * slip) + stokes_);
  }
  // |du| dc_p/d|du|: the drag's derivative in u is c_p + slope (du_x/|du|)^2, finite as
  // |du| -> 0
  double slope(double d, double slip) const { return k_ * d * (cd_ * d * slip + 0.5 * cross_ * std::sqrt(d * slip)); }
  // The drag's derivative in u from its coefficient c and slope at slip speed |du| with
  // x slip dx: beta = c + slope (dx/|du|)^2 (Eqs. 3-4; drag_linearised and the fix's sample)
  static double derivative(double c, double slope, double dx, double slip) {
    const double cos2 = slip > 0.0 ? (dx / slip) * (dx / slip) : 0.0;
    return c + slope * cos2;
  }
  // c[k] = coefficient(d[k], sqrt(slip2[k])) for k < n, slip2 the squared slip speed: the
  // same operations in the same order, two grains per instruction where SSE2 is there
  // (x86-64), so that the square roots of successive grains share one instruction.
  // IEEE add, multiply and square root are correctly rounded in each lane: the result is
  // bit for bit the scalar one (tests/test_column.py).
  // With `slope` given, also slope[k] = slope(d[k], sqrt(slip2[k])) (bit for bit too), and
  // slip[k] = sqrt(slip2[k]), for the linearised drag of the fluid's sample (drag_linearised).
  void coefficients(int n, const double *d, const double *slip2, double *c, double *slope = nullptr,
                    double *slip = nullptr) const {
    int k = 0;
#if defined(__SSE2__)
    const __m128d k2 = _mm_set1_pd(k_), cd2 = _mm_set1_pd(cd_), cross2 = _mm_set1_pd(cross_),
                  half_cross2 = _mm_set1_pd(0.5 * cross_), stokes2 = _mm_set1_pd(stokes_);
    for (; k + 1 < n; k += 2) {
      const __m128d dd = _mm_loadu_pd(d + k);
      const __m128d s = _mm_sqrt_pd(_mm_loadu_pd(slip2 + k));
      const __m128d linear = _mm_mul_pd(_mm_mul_pd(cd2, dd), s), root = _mm_sqrt_pd(_mm_mul_pd(dd, s));
      const __m128d kd = _mm_mul_pd(k2, dd);
      const __m128d inner = _mm_add_pd(_mm_add_pd(linear, _mm_mul_pd(cross2, root)), stokes2);
      _mm_storeu_pd(c + k, _mm_mul_pd(kd, inner));
      if (slope) {
        _mm_storeu_pd(slope + k, _mm_mul_pd(kd, _mm_add_pd(linear, _mm_mul_pd(half_cross2, root))));
        _mm_storeu_pd(slip + k, s);
      }
    }
#endif
    for (; k < n; ++k) {
      const double s = std::sqrt(slip2[k]);
      c[k] = coefficient(d[k], s);
      if (slope) {
        slope[k] = this->slope(d[k], s);
        slip[k] = s;
      }
    }
  }

 private:
  double k_, cd_, cross_, stokes_;
};

inline double drag_coefficient(const Params &p, double d, double slip) { return DragLaw(p).coefficient(d, slip); }

// A grain's horizontal drag at fluid velocity u0 and its derivative in u:
// f_x(u) ~ force + beta (u - u0), beta = d f_x/du at u0 (Newton), so the implicit
// fluid solve sees the drag's true sensitivity (for quadratic drag twice the
// secant c_p).  v is the grain velocity.
void drag_linearised(const Params &p, double diameter, double u0, const double v[3], double &beta,
                     double &force);

// Volume of the part of a sphere (centre zc, radius r) below height zz.  Inline: the
// samples call it for every grain (Column::add_grain).
inline double sphere_volume_below(double zc, double r, double zz) {
  const double h = zz - (zc - r);
  if (h <= 0.0) return 0.0;
  if (h >= 2.0 * r) return 4.0 / 3.0 * kPi * r * r * r;
  return kPi * h * h * (3.0 * r - h) / 3.0;
}

class Column {
 public:
  Column(const Params &params, const Grid &grid);

  const Params &params() const { return p_; }
  const Grid &grid() const { return g_; }

  // ---- grain sampling (Eqs. 8-11) --------------------------------------
  // Add one grain to the current sample: its volume is shared among the cells its
  // sphere crosses by exact slice volumes (the part outside [zlo, zhi] is not
  // counted); its drag `force` with the derivative `beta` (drag_linearised at
  // the current profile) goes to the cell of its centre (Eq. 8), none for a
  // grain centred outside the column.
  void add_grain(double zc, double radius, double beta, double force);
  // The open sample as one contiguous array of 3*cells() sums (volume, beta share,
  // gamma share per cell), for summing it over MPI ranks before end_sample().
  double *sample_data() {
    flush_volumes();
    return sample_.data();
  }
  int sample_size() const { return static_cast<int>(sample_.size()); }
  // Close the current sample (area = horizontal extent of the domain).
  void end_sample(double area);
  // Close an averaging block: the block mean of the samples is blended into
  // the running average with weight `weight` (1 = block average only).
  void end_block(double weight);
  // Set the averaged cell data directly (for validation and Python).
  void set_cells(const std::vector<double> &phi, const std::vector<double> &beta,
                 const std::vector<double> &gamma);
  int samples_in_block() const { return nsamples_; }

  // ---- fluid solve -----------------------------------------------------
  // Solve Eqs. 15-20 for u, l, tau^f on the grid from the averaged cell data,
  // with tau^f(zhi) = rho u_*^2 (Eq. 16).  Throws SolverError.
  void solve();
  bool bed_mode() const { return bed_mode_; }
  double lambda_b() const { return lambda_b_; }
  int last_iterations() const { return iterations_; }
  int solves() const { return solves_; }

  // ---- profile access --------------------------------------------------
  // Fluid velocity at zz by cubic Hermite interpolation (node values and
  // slopes of the solve); 0 below zlo (fluid at rest), u(zhi) above zhi.
  double velocity(double zz) const;
  // d tau^f / dz at zz (Eq. 15): F_x/(1 - phi) of the cell containing zz (F_x
  // alone with archimedes off), constant per cell as in the discrete balance;
  // 0 outside [zlo, zhi].
  double dtau_dz(double zz) const;
  // Horizontal Archimedes force on a sphere (Eqs. 5, 14): the integral of
  // dtau^f/dz over its volume, sum over cells of (slice volume) x dtau_dz.  Its
  // sum over the grains of the column equals momentum_budget().archimedes times
  // the area.  0 with archimedes off.
  double archimedes_force(double zc, double radius) const;
  // What the fix applies to a grain at each evaluation: the fluid velocity at its centre (velocity)
  // and its horizontal Archimedes force (archimedes_force), by the same formulas.  Inline,
  // for the fix's loop over the grains (three branch-free cell lookups, no division).
  inline void fluid_on_grain(double zc, double radius, double &u, double &archimedes) const;
  // fluid_on_grain for n grains (zc[j], radius[j] -> u[j], archimedes[j]), bit for bit the
  // same numbers: a loop with nothing else in it, its tables in locals, so that the
  // dependent loads of the cell lookups of successive grains overlap.
  inline void fluid_on_grains(int n, const double *zc, const double *radius, double *__restrict u,
                              double *__restrict archimedes) const;

  // Momentum the fluid gives the grains per unit area at the current profile
  // and cell data (Eqs. 15-18): drag = int F_x dz, archimedes = int phi
  // dtau/dz dz (0 with archimedes off), and loss = rho u_*^2 - tau^f(zlo),
  // which equals drag + archimedes when the profile was solved with these cell
  // data (to the Newton tolerance).  After solve_step, inertia is the fluid's own
  // momentum gain rate over the step (rans_column_unsteady.h; 0 after solve()) and
  // loss = drag + archimedes + inertia.
  struct Budget {
    double drag = 0.0, archimedes = 0.0, loss = 0.0, inertia = 0.0;
  };
  Budget momentum_budget() const;

  const std::vector<double> &u() const { return u_; }
  const std::vector<double> &dudz() const { return dudz_; }
  const std::vector<double> &ell() const { return ell_; }
  const std::vector<double> &tau_f() const { return tauf_; }
  const std::vector<double> &tau_p() const { return taup_; }
  const std::vector<double> &cell_phi() const { return phi_; }
  const std::vector<double> &cell_beta() const { return beta_; }
  const std::vector<double> &cell_gamma() const { return gamma_; }
  // Cell values at nodes: average over [z_i - h_{i-1}/2, z_i + h_i/2].
  std::vector<double> node_phi() const;
  // Horizontal fluid force density on the grains, F_x = beta u - gamma, at nodes.
  std::vector<double> node_fx() const;

  // ---- state for restart files -----------------------------------------
  // Everything needed to continue bit for bit: grid, profiles, running
  // averages and the open block.  Layout is private to this class; the grid
  // of a state is read back with state_grid().
  std::vector<double> pack_state() const;
  void unpack_state(const std::vector<double> &buf);
  static Grid state_grid(const std::vector<double> &buf);
  // What pack_state writes, part by part in its order: name and what it is (the restart
  // file's list in fix_rans_column/README.md; both come from one table in the .cpp).
  struct StatePart {
    const char *name, *doc;
  };
  static const std::vector<StatePart> &state_parts();

  // ---- the fluid's inertia (rans_column_unsteady.h) -----------------------
  // One backward-Euler step of dt of Eq. 7 from the current profile, with the
  // current cell data: solve() with the fluid's inertia added to every control
  // volume.  dt = infinity is solve().  Throws SolverError, or std::invalid_argument
  // naming dt when it is not > 0.
  void solve_step(double dt);
  // The inertia of the last solve: its rate 1/dt (0 after solve()) and start profile.
  const Inertia &inertia() const { return inertia_; }
  // The fluid's momentum per unit area, int rho_f (1 - phi) u dz, at the current profile
  // and cell data (fluid_momentum in rans_column_unsteady.h).
  double fluid_momentum() const;

  // ---- unsteady forcing (rans_column_forcing.h) -----------------------------
  // Sets the shear velocity u_* imposed at zhi (Eq. 16) for the next solve and the budget;
  // the profile changes at the next solve.  Throws std::invalid_argument naming ustar when
  // it is out of its range (validate).
  void set_ustar(double ustar);

 private:
  void solve_profile();
  void prepare_bottom();
  void compute_mixing();
  // Newton until its step is below rel_tol of max |u|
  void newton_velocity(double T, double rel_tol);
  double closure_dudz(double tau, double ell) const;
  double mixing_vandriest(double zz) const;
  void check_cells() const;
  void finish_profile(double T);
  void prepare_forces();
  void flush_volumes();
  double cell_force_density(int k) const;
  // What the per-grain formulas read once the solve has prepared the per-cell polynomials
  // (prepare_forces), as a value: a loop over grains keeps it in registers, since stores to
  // the grains' arrays cannot alias it (fluid_on_grains).
  struct Lookups {
    const double *zn, *cu, *cp;  // node heights, u's cubics, the moment polynomials
    const int *look;             // Grid's lookup table
    double zlo, zhi, inv_dmin;
    int nlast, klast;            // last lookup entry, last cell
    bool archimedes;
    // The cell holding zz (zlo <= zz <= zhi) without loops or branches: every cell is at
    // least dmin tall, so the cell at the lookup point or the next one holds zz.  Where
    // (zz - zlo)/dmin rounds across a lookup point it may return the cell beside zz's, by a
    // round-off distance; the per-cell polynomials evaluated are continuous across nodes,
    // so their value is the same to round-off.
    inline int near(double zz) const;
    // u at zz in cell k from its Hermite cubic
    inline double cubic_u(int k, double zz) const;
    // archimedes_force's integral over [a, b] (zlo <= a <= b <= zhi) of a sphere centred at zc
    inline double sphere_integral(double zc, double r, double a, double b) const;
    // fluid_on_grain for a grain centred below zhi
    inline void fluid(double zc, double r, double &u, double &arch) const;
  };
  Lookups lookups() const;

  Params p_;
  Grid g_;
  // averaged cell data used by the solve
  std::vector<double> phi_, beta_, gamma_;
  // current sample, and the sum of closed samples in the open block
  std::vector<double> sample_;
  // volumes of the open sample not yet spread over the cells (add_grain, flush_volumes)
  std::vector<double> pending_, pending_ends_;
  std::vector<int> pending_count_;
  bool has_pending_ = false;
  std::vector<double> b_phi_, b_beta_, b_gamma_;
  int nsamples_ = 0;
  bool have_average_ = false;
  // profile at nodes
  std::vector<double> u_, dudz_, ell_, tauf_, taup_;
  // mixing length and fluid stress at cell centres (the finite-volume faces)
  std::vector<double> ellc_, tauc_, dtauc_;
  // dtau^f/dz per cell at the solved profile, and per cell k what the per-grain lookups
  // evaluate (prepare_forces): its moments int_0^y g y'^n dy' (y = z - zlo, n = 0, 1, 2)
  // as polynomials in y valid inside the cell, e_n + g y^(n+1)/(n+1) (layout g, e0, e1,
  // e2), and the Hermite cubic of u in s = z - z_k (layout c0..c3).
  std::vector<double> gcell_, cellpoly_, ucubic_;
  // control-volume source S_i = src_a_ u_i - src_b_, Newton work arrays
  std::vector<double> src_a_, src_b_, res_, jl_, jd_, ju_;
  bool bed_mode_ = false;
  double lambda_b_ = 0.0, u_inf_ = 0.0;
  int iterations_ = 0, solves_ = 0;
  Inertia inertia_;  // of the last solve (solve_step); off after solve()
};

inline Column::Lookups Column::lookups() const {
  const std::vector<double> &nodes = g_.nodes_z();
  return {nodes.data(), ucubic_.data(), cellpoly_.data(), g_.lookup_table(), nodes.front(), nodes.back(),
          g_.inv_dmin(), g_.lookup_size() - 1, static_cast<int>(nodes.size()) - 2, p_.archimedes};
}

__attribute__((always_inline)) inline int Column::Lookups::near(double zz) const {
  int j = static_cast<int>((zz - zlo) * inv_dmin);
  j = j < nlast ? j : nlast;
  const int k = look[j];
  return k + ((k < klast) & (zz >= zn[k + 1]));
}

__attribute__((always_inline)) inline double Column::Lookups::cubic_u(int k, double zz) const {
  const double *c = cu + 4 * static_cast<size_t>(k), s = zz - zn[k];
  return c[0] + s * (c[1] + s * (c[2] + s * c[3]));
}

// The sphere's cross-section pi (r^2 - (y - yc)^2) (y = z - zlo) integrated against the
// piecewise-constant dtau/dz from the cells' moment polynomials G_n(y) = int_0^y g y'^n dy'
// (prepare_forces): pi [(r^2 - yc^2) dG_0 + 2 yc dG_1 - dG_2] over [a, b], O(1) per grain
// however many cells the sphere crosses.  The moments about zlo cancel by ~(yc/r)^2 in
// relative terms, an absolute error ~1e-16 G y^2 (1e-10 of rho u_*^2 at 1000 d).
__attribute__((always_inline)) inline double Column::Lookups::sphere_integral(double zc, double r, double a,
                                                                              double b) const {
  const double ya = a - zlo, yb = b - zlo, yc = zc - zlo, third = 1.0 / 3.0;
  const double *ea = cp + 4 * static_cast<size_t>(near(a)), *eb = cp + 4 * static_cast<size_t>(near(b));
  const double j0 = (eb[1] + eb[0] * yb) - (ea[1] + ea[0] * ya);
  const double j1 = (eb[2] + eb[0] * 0.5 * yb * yb) - (ea[2] + ea[0] * 0.5 * ya * ya);
  const double j2 = (eb[3] + eb[0] * third * yb * yb * yb) - (ea[3] + ea[0] * third * ya * ya * ya);
  return kPi * ((r * r - yc * yc) * j0 + 2.0 * yc * j1 - j2);
}

__attribute__((always_inline)) inline void Column::Lookups::fluid(double zc, double r, double &u,
                                                                  double &arch) const {
  u = zc > zlo ? cubic_u(near(zc), zc) : 0.0;  // at rest below the column (velocity)
  arch = archimedes && zc + r > zlo ? sphere_integral(zc, r, std::max(zc - r, zlo), std::min(zc + r, zhi))
                                    : 0.0;  // archimedes_force, inline
}

__attribute__((always_inline)) inline void Column::fluid_on_grain(double zc, double r, double &u, double &arch) const {
  if (ucubic_.empty() || !(zc < g_.zhi())) {  // before the first solve, or above the column
    u = velocity(zc);
    arch = archimedes_force(zc, r);
    return;
  }
  lookups().fluid(zc, r, u, arch);
}

inline void Column::fluid_on_grains(int n, const double *zc, const double *radius, double *__restrict u,
                                    double *__restrict arch) const {
  if (ucubic_.empty()) {  // before the first solve
    for (int j = 0; j < n; ++j) fluid_on_grain(zc[j], radius[j], u[j], arch[j]);
    return;
  }
  const Lookups t = lookups();
  for (int j = 0; j < n; ++j) {
    if (zc[j] < t.zhi)
      t.fluid(zc[j], radius[j], u[j], arch[j]);
    else  // at the column's top (the fix stops a run with a grain above it)
      fluid_on_grain(zc[j], radius[j], u[j], arch[j]);
  }
}

}  // namespace rans_column

#endif
