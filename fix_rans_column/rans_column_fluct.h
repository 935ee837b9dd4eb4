/* Turbulent velocity fluctuations seen by the grains: a Lagrangian stochastic
 * (Ornstein-Uhlenbeck) model whose amplitude and lifetime come from the column's
 * mixing-length closure (Eqs. 19-20 of Duran, Andreotti & Claudin, Phys. Fluids 24,
 * 103306 (2012)), and the counter-based random numbers that drive it.  Pure C++, as the
 * steady solver; fix rans/column applies it with `fluctuations on SEED` (its page).
 *
 * Amplitude.  Eq. 19's turbulent part is the Reynolds shear stress,
 *   -<u'w'> = l^2 |du/dz| du/dz = u_t |u_t|,   u_t = l du/dz,
 * so u_t is the local friction velocity of the turbulence (u_* in the constant-stress
 * layer, 0 at a wall and deep in a bed).  The normal stresses are not in a mixing-length
 * closure; they are taken proportional to u_t^2 with the constants of open-channel
 * turbulence near the bed (Nezu 1977; Nezu & Nakagawa, Turbulence in Open-Channel Flows,
 * 1993: the intensities 2.30, 1.27, 1.63 u_* exp(-z/h), streamwise, vertical, spanwise,
 * at z/h -> 0; the neutral atmospheric surface layer has sigma_w ~ 1.25 u_*, e.g. Wilson
 * & Sawford, Boundary-Layer Meteorol. 78, 191, 1996):
 *   sigma_x = C_x |u_t|, sigma_y = C_y |u_t|, sigma_z = C_z |u_t|,
 * and u' is correlated with w' so that <u'w'> is exactly Eq. 19's -u_t |u_t|:
 * correlation -sign(u_t)/(C_x C_z) (needs C_x C_z >= 1).
 *
 * Lifetime.  The Lagrangian integral time T_L makes the model's tracer diffusivity equal
 * to the column's eddy viscosity nu_t = l^2 |du/dz| (Eq. 19) over a turbulent Schmidt
 * number Sc (Rouse's assumption: Sc = 1):
 *   K = sigma_z^2 T_L = nu_t / Sc   =>   1/T_L = Sc C_z^2 |du/dz|.
 * In the log layer T_L = kappa z/(Sc C_z^2 u_*) = 0.25 z/u_* (Sc = 1); at a wall
 * T_L = nu/(Sc C_z^2 u_*^2) (finite while sigma -> 0).  The three components share T_L.
 *
 * Model.  Each grain carries a normalised state eta = (eta_x, eta_y, eta_z), stationary
 * N(0, 1) each, and sees the fluid velocity u(z) + u' with
 *   w' = sigma_z eta_z,  v' = sigma_y eta_y,
 *   u' = sigma_x (c eta_z + sqrt(1 - c^2) eta_x),  c the correlation above.
 * eta follows the normalised Langevin equation (Thomson 1987's well-mixed model for
 * Gaussian inhomogeneous turbulence in one dimension, in the form of Wilson, Legg &
 * Thomson 1983 for w/sigma_w):
 *   d eta_z = -eta_z dt/T_L + (d sigma_z/dz) dt + sqrt(2/T_L) dW_z,
 *   d eta_x = -eta_x dt/T_L + sqrt(2/T_L) dW_x,   the same for eta_y,
 * whose drift d sigma_z/dz keeps fluid tracers well mixed where sigma_z varies (the
 * buffer layer, the transport layer): without it they would collect where sigma_z is
 * small.  One update over dt with the coefficients frozen at the grain's height is exact
 * for an Ornstein-Uhlenbeck process (no time-step limit):
 *   eta_z' = a eta_z + g (d sigma_z/dz) + sqrt(1 - a^2) xi_z,   a = exp(-dt/T_L),
 *   g = T_L (1 - a)  (-> dt as T_L -> infinity),
 * with xi three standard normals drawn for (seed, grain tag, index).  A tracer following
 * w' spreads as 2 K t for t >> T_L (Taylor 1921: 2 sigma_z^2 T_L [t - T_L (1 - e^{-t/T_L})]).
 * Yade's HydroForceEngine (turbulentFluctuation, after Maurin et al., Phys. Fluids 27,
 * 113302, 2015) draws a discrete random walk instead, amplitude sqrt(Reynolds
 * stress/rho_f), renewed after a fixed or height-dependent lifetime; a random walk of that
 * kind does not satisfy the well-mixed condition in inhomogeneous turbulence (MacInnes &
 * Bracco, Phys. Fluids A 4, 2809, 1992).  Not modelled: the grain's inertia in the
 * fluid velocity it sees (crossing trajectories, Csanady 1963), which would shorten T_L
 * for grains that slip through the eddies.
 *
 * Profile.  Per node of the column, u_t = l du/dz and 1/T_L from the solve's l and
 * du/dz; between nodes both are linear, so sigma_z = C_z |u_t| is continuous and its
 * slope constant per cell.  Below zlo (inside the bed, where the column has no
 * turbulence) sigma = 0; above zhi, the top node's values.
 *
 * Random numbers.  Philox4x64-10 (Salmon, Moraes, Dror & Shaw, "Parallel random
 * numbers: as easy as 1, 2, 3", SC11, 2011), a counter-based generator: a block of four
 * 64-bit words is a pure function of a 128-bit key (the seed) and a 256-bit counter (the
 * grain's tag, the draw's index and a stream word), so a grain's draws depend on neither
 * the MPI rank that holds it nor the order of the grains nor a restart.  Uniforms in
 * (0, 1) from the top 52 bits of each word, normals by the inverse of the normal
 * distribution function (Wichura's AS 241).  The same build gives the same bits; another
 * libm may differ in the last bits of log.
 */
#ifndef SEDTRANS_RANS_COLUMN_FLUCT_H
#define SEDTRANS_RANS_COLUMN_FLUCT_H

#include <cstdint>
#include <vector>

#include "rans_column_solver.h"

namespace rans_column {

// The fluctuation model's parameters, declared once: field, default, lower bound, whether
// the bound is allowed, and what it is (the C API and Python's FluctParams come from here).
#define RANS_COLUMN_FLUCT_PARAMS(X)                                                                       \
  X(sigma_x, 2.30, 0.0, true,                                                                             \
    "C_x = sigma_x/|u_t|, u_t = l du/dz (Eq. 19): Nezu & Nakagawa's streamwise 2.30 near the bed")        \
  X(sigma_y, 1.63, 0.0, true, "C_y = sigma_y/|u_t|, spanwise: Nezu & Nakagawa's 1.63")                     \
  X(sigma_z, 1.27, 0.0, false, "C_z = sigma_z/|u_t|, wall-normal: Nezu & Nakagawa's 1.27")                \
  X(schmidt, 1.0, 0.0, false,                                                                             \
    "turbulent Schmidt number Sc: the tracer diffusivity sigma_z^2 T_L = nu_t/Sc; 1: Rouse's assumption")

struct FluctParams {
#define RANS_COLUMN_FLUCT_MEMBER(name, value, lo, lo_ok, doc) double name = value;
  RANS_COLUMN_FLUCT_PARAMS(RANS_COLUMN_FLUCT_MEMBER)
#undef RANS_COLUMN_FLUCT_MEMBER
};

struct FluctParam {
  const char *name;
  double FluctParams::*member;
  double value, lower;
  bool lower_allowed;
  const char *doc;
};
const std::vector<FluctParam> &fluct_params();
// Throws std::invalid_argument naming the first parameter out of range, or C_x C_z < 1
// (no correlation reproduces Eq. 19's shear stress then) with both values.
void validate(const FluctParams &p);

namespace fluct {

// Philox4x64-10: out = the block of counter ctr under key (Salmon et al. 2011).
void philox4x64(const uint64_t key[2], const uint64_t ctr[4], uint64_t out[4]);

// The standard normal quantile of the uniform (k + 1/2) 2^-52 in (0, 1), k the word's top 52
// bits (exact, symmetric about 1/2): Wichura's algorithm AS 241 (PPND16, Applied Statistics
// 37, 477, 1988), relative error ~1e-16; |result| <= 8.21.
double normal_quantile(uint64_t word);

// What a block of draws is for, the counter's third word: a grain's first state and its
// updates never share a block, even at the same index.
enum class Stream : uint64_t { update = 0, initial = 1 };

// Four standard normals, a pure function of (seed, tag, index, stream): the Philox block
// of key (seed, 0) and counter (index, tag, stream, 0), each word's top 52 bits as a
// uniform in (0, 1), through the normal quantile (AS 241).
void normals(uint64_t seed, uint64_t tag, uint64_t index, Stream stream, double out[4]);

}  // namespace fluct

// The model's coefficients at one height.
struct FluctLocal {
  double ut = 0.0;        // u_t = l du/dz (signed), interpolated
  double dsigma_dz = 0.0; // d sigma_z/dz, the drift of eta_z
  double rate = 0.0;      // 1/T_L
};

class FluctProfile {
 public:
  // From node heights (strictly increasing) and, per node, u_t = l du/dz and du/dz.
  FluctProfile(const FluctParams &p, const std::vector<double> &z, const std::vector<double> &ut,
               const std::vector<double> &dudz);
  // From a solved column's l and du/dz at its nodes (Column::ell, Column::dudz).
  FluctProfile(const FluctParams &p, const Column &column);

  const FluctParams &params() const { return p_; }
  const Grid &grid() const { return g_; }
  const std::vector<double> &ut() const { return ut_; }
  const std::vector<double> &rate() const { return rate_; }

  // The coefficients at height zz (linear in each cell; sigma = 0 below zlo).
  FluctLocal local(double zz) const;
  // The r.m.s. fluctuations (sigma_x, sigma_y, sigma_z) and the correlation of u' with w'
  // at coefficients q.
  void sigmas(const FluctLocal &q, double sigma[3], double &corr) const;
  // The fluctuation (u', v', w') at coefficients q and state eta.
  void velocity(const FluctLocal &q, const double eta[3], double v[3]) const;
  // One update of a state over dt (> 0) at coefficients q with the normals xi[0..2]
  // (exact Ornstein-Uhlenbeck step, see the top of this file): state in, state out.
  static void update(const FluctLocal &q, double dt, const double xi[3], const double in[3], double out[3]);
  // What the fix calls per grain at an evaluation of its force (index: the step): the update
  // of the grain's state eta_in over dt at height zc with the draws of (seed, tag, index),
  // then the fluctuation at the new state.
  // A pure function: the same arguments give the same bits in any order, on any rank.
  void advance(double zc, double dt, uint64_t seed, uint64_t tag, uint64_t index, const double eta_in[3],
               double eta_out[3], double v[3]) const;
  // A grain's first state: three standard normals of the initial stream of (seed, tag, index).
  static void initial_state(uint64_t seed, uint64_t tag, uint64_t index, double eta[3]);

 private:
  FluctParams p_;
  Grid g_;
  std::vector<double> ut_, rate_;
  double corr_ = 0.0, uncorr_ = 1.0;  // |correlation| of u' with w', 1/(C_x C_z), and sqrt(1 - its square)
};

}  // namespace rans_column

#endif
