/* C API of the column solver (rans_column_solver.h), for Python (ctypes) and
 * any other caller that cannot use C++.  Built as build/librans_column.so.
 *
 * Parameters travel as an array of doubles, in the order rc_param_name(0 ..
 * rc_param_count() - 1) gives: the real parameters of RANS_COLUMN_REAL_PARAMS,
 * then "mixing" (0 differential, 1 vandriest) and "archimedes" (0 or 1).  The
 * names, defaults and descriptions come from the solver, so a caller never
 * retypes them.
 *
 * Functions that can fail return 0 on success and 1 on failure, with a
 * message (naming the quantity, height and value) written to err[0..errlen).
 * Arrays are caller-allocated: per node (rc_nodes) or per cell (rc_cells). */
#ifndef SEDTRANS_RANS_COLUMN_CAPI_H
#define SEDTRANS_RANS_COLUMN_CAPI_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct rc_grid {
  double zlo, zhi, dz, fine, stretch, dzmax;
} rc_grid;

typedef struct rc_column rc_column;

/* The parameter table. */
int rc_param_count(void);
const char *rc_param_name(int i);     /* field name, as in the failure file */
const char *rc_param_keyword(int i);  /* the fix's keyword ("" if none) */
const char *rc_param_doc(int i);
int rc_param_required(int i);         /* 1: no default (the fix requires it) */
/* Defaults of every parameter (0 for the required ones). */
void rc_default_params(double *p);
/* Defaults of the fix's numerical keywords (RANS_COLUMN_FIX_DEFAULTS). */
int rc_fix_default_count(void);
const char *rc_fix_default_name(int i);
const char *rc_fix_default_keyword(int i);  /* the fix's keyword ("" if none) */
double rc_fix_default_value(int i);
const char *rc_fix_default_doc(int i);
/* The rules between the fix's keywords update, sample, hold and window
   (rans_column::check_fix_options, the one place they are written): 0 when they hold
   (message set to ""), 1 otherwise with a message naming the keyword, its value and the
   rule written to message (NUL-terminated, truncated to length bytes). */
int rc_check_fix_options(int update, int sample, int hold, double window, char *message, int length);
/* The parts of the fluid state a restart file keeps, in their order (Column::state_parts). */
int rc_state_part_count(void);
const char *rc_state_part_name(int i);
const char *rc_state_part_doc(int i);

rc_column *rc_create(const double *p, const rc_grid *g, char *err, int errlen);
/* The same, on explicit node heights (strictly increasing). */
rc_column *rc_create_nodes(const double *p, int n, const double *z, char *err, int errlen);
void rc_destroy(rc_column *c);

int rc_nodes(const rc_column *c);
int rc_cells(const rc_column *c);
void rc_node_heights(const rc_column *c, double *z);

int rc_set_cells(rc_column *c, const double *phi, const double *beta, const double *gamma, char *err,
                 int errlen);
/* Grains with their drag f_x at the current profile and its derivative beta in u
   (see rc_drag_linearised). */
void rc_add_grains(rc_column *c, int n, const double *zc, const double *radius, const double *beta,
                   const double *force);
void rc_end_sample(rc_column *c, double area);
void rc_end_block(rc_column *c, double weight);
void rc_cell_data(const rc_column *c, double *phi, double *beta, double *gamma);

int rc_solve(rc_column *c, char *err, int errlen);
/* Profiles at nodes; any pointer may be NULL. */
void rc_profile(const rc_column *c, double *u, double *dudz, double *ell, double *tau_f, double *tau_p,
                double *phi, double *fx);
double rc_velocity(const rc_column *c, double z);
double rc_dtau_dz(const rc_column *c, double z);
/* Horizontal Archimedes force on each of n spheres (Eqs. 5, 14), written to out. */
void rc_archimedes_force(const rc_column *c, int n, const double *zc, const double *radius, double *out);
// What the fix applies to each grain (Column::fluid_on_grain): the fluid velocity at its
// centre and its Archimedes force.
void rc_fluid_on_grain(const rc_column *c, int n, const double *zc, const double *radius, double *u,
                       double *arch);
// The same through the fix's batched loop (Column::fluid_on_grains): the same numbers, bit
// for bit (u and arch must not overlap zc or radius).
void rc_fluid_on_grains(const rc_column *c, int n, const double *zc, const double *radius, double *u,
                        double *arch);
/* Momentum the fluid gives the grains per unit area: out[0] drag, out[1] Archimedes,
   out[2] rho u_*^2 - tau_f(zlo) (see Column::momentum_budget). */
void rc_momentum_budget(const rc_column *c, double *out);
int rc_bed_mode(const rc_column *c);
double rc_lambda_b(const rc_column *c);
int rc_iterations(const rc_column *c);

/* Eqs. 3-4: c with f_drag = c (u - u^p), for a grain of diameter d at slip speed |u - u^p|. */
double rc_drag_coefficient(const double *p, double diameter, double slip_speed);
/* The same coefficient for n grains at once from the squared slip speeds slip2 (the
   fix's path: two grains per instruction where SSE2 is there, bit for bit the same). */
void rc_drag_coefficients(const double *p, int n, const double *diameter, const double *slip2, double *c);
/* Horizontal drag at fluid velocity u0 for grain velocity v, and its derivative in u:
   f_x(u) ~ force + beta (u - u0). */
void rc_drag_linearised(const double *p, double diameter, double u0, double vx, double vy, double vz,
                        double *beta, double *force);

/* ---- The fluid's inertia: the unsteady column (rans_column_unsteady.h) ---------------- */
/* One backward-Euler step of dt of Eq. 7 from the current profile with the current cell
   data (Column::solve_step); dt = infinity is rc_solve. */
int rc_solve_step(rc_column *c, double dt, char *err, int errlen);
/* The time step of the last solve (0 after rc_solve). */
double rc_step_dt(const rc_column *c);
/* int rho_f (1 - phi) u dz per unit area at the current profile and cell data. */
double rc_fluid_momentum(const rc_column *c);
/* The fluid's momentum gain rate over the last step (Column::Budget::inertia; 0 after
   rc_solve): rc_momentum_budget's loss = drag + archimedes + this. */
double rc_fluid_inertia(const rc_column *c);
/* The solver's restart state (Column::pack_state): its length, a copy, and a column set
   from one (grid checked). */
int rc_state_size(const rc_column *c);
void rc_pack_state(const rc_column *c, double *out);
int rc_unpack_state(rc_column *c, int n, const double *state, char *err, int errlen);

/* ---- Turbulent fluctuations seen by the grains (rans_column_fluct.h) ------------------- */
/* Parameters travel as an array in the order rc_fluct_param_name(0 .. count - 1) gives
   (RANS_COLUMN_FLUCT_PARAMS). */
int rc_fluct_param_count(void);
const char *rc_fluct_param_name(int i);
const char *rc_fluct_param_doc(int i);
void rc_fluct_default_params(double *p);
/* Philox4x64-10: out[0..3] = the block of counter ctr[0..3] under key[0..1]. */
void rc_philox4x64(const unsigned long long *key, const unsigned long long *ctr, unsigned long long *out);
/* The standard normal quantile of each of n words (fluct::normal_quantile) to out. */
void rc_normal_quantile(int n, const unsigned long long *words, double *out);
/* Four standard normals per (tag[j], index[j]) of stream 0 (updates) or 1 (first states),
   to out[4j .. 4j + 3]. */
void rc_fluct_normals(unsigned long long seed, int n, const unsigned long long *tag, const unsigned long long *index,
                      int stream, double *out);
typedef struct rc_fluct rc_fluct;
/* The model's profile from a solved column, or from node heights z and per node
   u_t = l du/dz and du/dz; NULL on failure (message in err). */
rc_fluct *rc_fluct_create(const double *fp, const rc_column *c, char *err, int errlen);
rc_fluct *rc_fluct_create_nodes(const double *fp, int n, const double *z, const double *ut, const double *dudz,
                                char *err, int errlen);
void rc_fluct_destroy(rc_fluct *f);
int rc_fluct_nodes(const rc_fluct *f);
/* Per node: u_t and 1/T_L; either pointer may be NULL. */
void rc_fluct_node_data(const rc_fluct *f, double *ut, double *rate);
/* At each of n heights: sigma[3j .. 3j + 2] = (sigma_x, sigma_y, sigma_z), the correlation
   of u' with w', d sigma_z/dz and 1/T_L; any pointer may be NULL. */
void rc_fluct_local(const rc_fluct *f, int n, const double *z, double *sigma, double *corr, double *dsigma_dz,
                    double *rate);
/* FluctProfile::advance for n grains at heights z (states and fluctuations 3 per grain);
   fails naming dt unless dt > 0. */
int rc_fluct_advance(const rc_fluct *f, int n, const double *z, double dt, unsigned long long seed,
                     const unsigned long long *tag, const unsigned long long *index, const double *eta_in,
                     double *eta_out, double *v, char *err, int errlen);
/* FluctProfile::initial_state for n grains, to eta[3j .. 3j + 2]. */
void rc_fluct_initial(unsigned long long seed, int n, const unsigned long long *tag, const unsigned long long *index,
                      double *eta);

/* ---- Unsteady forcing: u_* as a function of time (rans_column_forcing.h) ------------ */
/* Sets u_* imposed at zhi (Eq. 16) on a live column, for its next solve and its budget
   (Column::set_ustar).  Returns 1 with a message naming ustar when it is out of range. */
int rc_set_ustar(rc_column *c, double ustar, char *err, int errlen);
/* u_* of a schedule at n times t (out[j]): kind 0 steady (the ustar keyword), 1 table
   (values t_1 u_1 ... t_N u_N, nvalues = 2N), 2 periodic (values PERIOD AMPLITUDE PHASE), as
   fix rans/column's keyword schedule.  Returns 1 with a message naming the bad value. */
int rc_forcing_ustar(int kind, int nvalues, const double *values, double ustar_keyword, int n, const double *t,
                     double *out, char *err, int errlen);

#ifdef __cplusplus
}
#endif
#endif
