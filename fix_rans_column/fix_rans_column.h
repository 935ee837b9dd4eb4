/* fix rans/column: LIGGGHTS glue around the column solver
 * (rans_column_solver.h).  Documentation: fix_rans_column/README.md.
 * Duran, Andreotti & Claudin, Phys. Fluids 24, 103306 (2012), Eqs. 2-26. */

#ifdef FIX_CLASS

FixStyle(rans/column,FixRansColumn)

#else

#ifndef LMP_FIX_RANS_COLUMN_H
#define LMP_FIX_RANS_COLUMN_H

#include <cstdio>
#include <vector>

#include <cstdint>
#include <memory>

#include "fix.h"
#include "rans_column_fluct.h"
#include "rans_column_forcing.h"
#include "rans_column_solver.h"

namespace LAMMPS_NS {

class FixRansColumn : public Fix {
 public:
  FixRansColumn(class LAMMPS *, int, char **);
  ~FixRansColumn();
  int setmask();
  void post_create();
  void pre_delete(bool unfixflag);
  void init();
  void setup(int);
  void post_integrate();
  void post_force(int);
  void post_run();
  double compute_array(int, int);
  double compute_vector(int);
  void write_restart(FILE *);
  void restart(char *);

  // Number of columns of the global array and the output table.
  static const int kColumns = 7;
  // Length of the global vector (the momentum budget and the applied u_*, see compute_vector).
  static const int kBudget = 9;

 private:
  void parse(int narg, char **arg);
  double keyword_number(int narg, char **arg, int iarg, const char *name);
  void build_column(const rans_column::Grid &grid);
  void grain_stats(double &dmean, double &ztop, double &count);
  void sample();
  void close_sample();
  void finish_sample();
  void close_block(double weight);
  void build_list();
  void refresh_list();
  bool atoms_changed() const;
  bool sums_due(bigint step) const;
  void solve_fluid(bool step);
  double fluid_time(bigint step) const;
  void refresh_table();
  void non_finite(int i, double u);
  void apply_forces(bool feed_sample);
  void fluctuation(int i, double z, double up[3]);
  double force_before();
  void apply_held();
  void write_profile();
  double area() const;
  void fail(const char *what);

  rans_column::Params params_;
  // schedule: u_*(t) of the fluid time t (rans_column_forcing.h; steady: the ustar keyword)
  rans_column::Forcing forcing_;
  // the fix's clock: t = clock_time_ + (step - clock_step_) clock_dt_, from the step the fix
  // was first created on (kept in the restart file with a schedule; rebased when dt changes)
  bigint clock_step_ = 0;
  double clock_time_ = 0.0, clock_dt_ = 0.0;
  // inertia on: each solve after setup is one backward-Euler step of update x dt (Eq. 7,
  // Column::solve_step); off: the steady solve (Eqs. 15-20), the paper's
  bool inertia_ = false;
  // lid Z: a moving grain whose centre passes above Z (zlo < Z <= zhi) after the position
  // update is reflected back below it, its vertical velocity reversed (a frictionless,
  // elastic lid for the grains: no x momentum exchanged, energy kept); NAN: no lid
  double lid_ = NAN;
  bigint lid_reflections_ = 0;  // this rank's reflections since the fix was created (for the log)
  rans_column::Column *column_;
  // grid keywords (negative = derive the default in the constructor)
  double zlo_, zhi_, dz_, dz_fraction_, fine_, stretch_, dzmax_;
  int update_every_, sample_every_;
  // hold N: the whole fluid force on each grain is evaluated every N steps (and in setup)
  // and applied again, unchanged, at the steps in between
  int hold_every_;
  // the samples offset, on exactly when hold > 1 and sample > hold: the samples are taken by
  // the evaluations N steps before the multiples of sample (steps = sample - N mod sample), so
  // that the last one before a solve is N steps old and none needs a pass of its own, and each
  // is summed over the ranks while the run goes on (MPI_Iallreduce, completed before the column
  // next reads it: finish_sample); off: on the multiples of sample, the one at a solve in a
  // pass of its own
  bool offset_ = false;
  int sample_phase() const { return offset_ ? sample_every_ - hold_every_ : 0; }
  MPI_Request sample_request_ = MPI_REQUEST_NULL;
  bool sample_pending_ = false;
  double sample_area_ = 0.0;
  double window_;
  // moving GROUP: the grains the integrator moves (default: the fix group); the budget's
  // force before (vector 6) sums over these, its vector 7 the fluid force on the others
  int moving_bit_ = 0;
  bool buoyancy_;
  // shortcuts off: the per-step work without its exact shortcuts (every grain visited, the
  // budget's sums every step, samples in their own pass), for checking that they change no number
  bool shortcuts_ = true;
  double gravity_[3];
  class FixGravity *gravity_fix_ = NULL;
  int gravity_fixes_ = 0;
  char *output_name_;
  int output_every_;
  FILE *out_;
  // budget N: the steps the budget's sums are kept on (the fix's global_freq; default update)
  int budget_every_;
  // per-step sums over the local grains (drag, Archimedes, x force before this fix on the
  // moving grains, fluid x force on the others), reduced over ranks on demand
  static const int kSums = 4;
  double local_sums_[kSums], global_sums_[kSums];
  bigint summed_step_;
  std::vector<double> table_;  // node rows x kColumns, refreshed after each solve
  bigint sums_step_ = -1;  // the step local_sums_ were last kept on (sums_due)
  // hold N > 1: per grain (a per-atom property with ID rans_column_hold_ID, so that they
  // survive neighbour-list builds and follow the grains between ranks) the force applied to
  // the grain at the last evaluation (x, y, z); whether they are valid (from setup on), and
  // the evaluation's drag, Archimedes and held sums (the budget's, between evaluations; only
  // their sum over the ranks is read)
  static const int kHoldValues = 3;
  class FixPropertyAtom *hold_store_ = NULL;
  char *hold_id_ = NULL;
  bool hold_valid_ = false;
  double hold_sums_[3] = {0.0, 0.0, 0.0};
  // fluctuations on SEED: the fluid velocity each grain sees is u(z) + u' (rans_column_fluct.h),
  // u' from a normalised state eta per grain, advanced once per evaluation of its force over
  // the time since its last one, with the draws of (seed, atom tag, step).  Per grain (a
  // per-atom property with ID rans_column_fluct_ID, written to restart files, which follows the
  // grains between ranks): eta_x, eta_y, eta_z and 1 + the step of its last update (0: none
  // yet, so the grain takes FluctProfile::initial_state).  off: none of it exists.
  static const int kFluctValues = 4;
  bool fluct_ = false;
  uint64_t fluct_seed_ = 0;
  rans_column::FluctParams fluct_params_;
  std::unique_ptr<rans_column::FluctProfile> fluct_profile_;  // of the last solve (refresh_table)
  class FixPropertyAtom *fluct_store_ = NULL;
  char *fluct_id_ = NULL;
  // build_list: local indices of the group's grains the per-step work visits, which atoms
  // are in it, and the atom count and neighbour-list build it was made for
  std::vector<int> list_;
  std::vector<char> listed_;
  int list_nlocal_ = -1;
  bigint list_lastcall_ = -1;
  // wall time spent in post_force since the end of setup, and when setup ended (MPI_Wtime):
  // post_run reports the fix's own share of the run (bench cost reads it from the log)
  double own_time_ = 0.0, run_start_ = 0.0;
  // parts of own_time_ (post_run): samples in their own pass, solves, the profile file
  double part_time_[3] = {0.0, 0.0, 0.0};
};

}  // namespace LAMMPS_NS

#endif
#endif
