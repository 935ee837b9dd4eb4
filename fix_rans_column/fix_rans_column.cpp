/* fix rans/column: see fix_rans_column.h and fix_rans_column/README.md.
 *
 * The fix keeps the LAMMPS fix shape: the constructor parses and checks the
 * keywords (from tables: the solver's parameter list and the fix's own), init()
 * checks the system (gravity), setup()/post_force() do per-atom work.
 * All numerics live in rans_column::Column.  Equations: Duran, Andreotti &
 * Claudin, Phys. Fluids 24, 103306 (2012). */

#include "fix_rans_column.h"

#include <mpi.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <type_traits>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_gravity.h"
#include "fix_property_atom.h"
#include "group.h"
#include "modify.h"
#include "neighbor.h"
#include "output.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

const double kPi = 3.14159265358979323846;
namespace defaults = rans_column::fix_defaults;  // the fix's defaults and their reasons

}  // namespace

/* ---------------------------------------------------------------------- */

FixRansColumn::FixRansColumn(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), column_(NULL), zlo_(NAN), zhi_(NAN), dz_(-1.0), dz_fraction_(defaults::dz_fraction),
      fine_(-1.0), stretch_(defaults::stretch), dzmax_(-1.0), update_every_(static_cast<int>(defaults::update)),
      sample_every_(static_cast<int>(defaults::sample)), hold_every_(static_cast<int>(defaults::hold)),
      window_(defaults::window), buoyancy_(true), output_name_(NULL), output_every_(0), out_(NULL),
      budget_every_(0), summed_step_(-1) {
  for (int k = 0; k < kSums; ++k) local_sums_[k] = global_sums_[k] = 0.0;
  gravity_[0] = gravity_[1] = gravity_[2] = 0.0;
  for (const rans_column::RealParam &q : rans_column::real_params())
    if (q.required) params_.*q.member = NAN;  // "missing" until given
  moving_bit_ = groupbit;
  parse(narg, arg);
  clock_step_ = update->ntimestep;  // a fresh fix's clock origin (restart() restores the first one's)
  clock_dt_ = update->dt;

  // The grid's defaults need the grains' radii already here, so this check cannot wait for init().
  if (!atom->radius_flag || !atom->rmass_flag)
    error->all(FLERR, "fix rans/column needs spheres with radius and mass (atom_style sphere or granular)");
  if (domain->dimension != 3) error->all(FLERR, "fix rans/column needs a 3d simulation");

  // Defaults that depend on the grains present at creation.
  double dmean, ztop, count;
  grain_stats(dmean, ztop, count);
  const double lambda_b = std::sqrt((1.0 - defaults::phi_bed_ref) / (18.0 * defaults::phi_bed_ref));  // Eq. 23, in d
  if (dz_ < 0.0) {
    double scale = count > 0 ? lambda_b * dmean : INFINITY;
    if (params_.ustar > 0.0) scale = std::fmin(scale, params_.nu / params_.ustar);
    if (!std::isfinite(scale))
      error->all(FLERR, "fix rans/column: no grains and ustar 0: give the grid spacing with keyword dz");
    dz_ = dz_fraction_ * scale;
  }
  if (fine_ < 0.0) fine_ = count > 0 ? std::fmax(ztop - zlo_, 0.0) + defaults::fine_margin * dmean : 50.0 * dz_;
  if (dzmax_ < 0.0) dzmax_ = count > 0 ? std::fmax(dmean, dz_) : INFINITY;
  params_.bed_average = count > 0 ? dmean : 0.0;

  try {
    build_column(rans_column::Grid(zlo_, zhi_, dz_, fine_, stretch_, dzmax_));
  } catch (const std::exception &e) {
    fail(e.what());
  }

  array_flag = 1;
  extarray = 0;
  vector_flag = 1;
  size_vector = kBudget;
  extvector = -1;  // the sums are extensive, the applied u_* (vector 9) is not
  extlist = new int[kBudget];
  for (int k = 0; k < kBudget; ++k) extlist[k] = k == kBudget - 1 ? 0 : 1;
  global_freq = budget_every_;
  restart_global = 1;

  if (output_name_ && comm->me == 0) {
    out_ = fopen(output_name_, "w");
    if (!out_) {
      std::string msg = std::string("fix rans/column: cannot open output file ") + output_name_;
      error->one(FLERR, msg.c_str());
    }
    fprintf(out_, "step time z u ell tau_f tau_p phi fx\n");
    fflush(out_);
  }
}

FixRansColumn::~FixRansColumn() {
  if (sample_pending_) MPI_Wait(&sample_request_, MPI_STATUS_IGNORE);
  delete column_;
  delete[] output_name_;
  delete[] hold_id_;
  delete[] fluct_id_;
  delete[] extlist;
  if (out_) fclose(out_);
}

// hold N > 1: per grain the whole fluid force of the last evaluation, 0 for a grain not in
// the column then, in a LIGGGHTS per-atom property, which follows the grains between ranks
// and through atom sorting (not written to restart files: a run's setup evaluates afresh).
//
// fluctuations on: per grain the state of the fluctuation model, in a second per-atom
// property, written to restart files (LIGGGHTS restores it when the fix is defined again with
// the same ID after read_restart); a new grain gets the default 0 of its last value: no state.
void FixRansColumn::post_create() {
  auto property = [&](const char *prefix, const char *restart, int values, char *&id_out) {
    const std::string id = std::string(prefix) + this->id;
    id_out = new char[id.size() + 1];
    strcpy(id_out, id.c_str());
    std::vector<const char *> fixarg = {id_out, "all", "property/atom", id_out, "vector", restart, "no", "no"};
    for (int k = 0; k < values; ++k) fixarg.push_back("0.");
    return modify->add_fix_property_atom(static_cast<int>(fixarg.size()), const_cast<char **>(fixarg.data()), style);
  };
  if (hold_every_ > 1) hold_store_ = property("rans_column_hold_", "no", kHoldValues, hold_id_);
  if (fluct_) fluct_store_ = property("rans_column_fluct_", "yes", kFluctValues, fluct_id_);
}

void FixRansColumn::pre_delete(bool unfixflag) {
  if (unfixflag && hold_id_) modify->delete_fix(hold_id_);
  if (unfixflag && fluct_id_) modify->delete_fix(fluct_id_);
}

int FixRansColumn::setmask() {
  int mask = 0;
  mask |= POST_FORCE;
  if (!std::isnan(lid_)) mask |= POST_INTEGRATE;  // no lid: no per-step pass of its own
  return mask;
}

/* ----------------------------------------------------------------------
   lid Z: after the position update (initial_integrate), a moving grain centred above Z is
   mirrored in the plane z = Z and its vertical velocity made downward: a specular, elastic
   reflection, so x and y momentum and the kinetic energy are unchanged (a frictionless lid,
   the free surface of a channel seen by its grains).  With fluctuations on, the vertical
   fluctuation the grain sees is mirrored with it (eta_z -> -eta_z, so w' -> -w'): the
   perfect reflection of a random-flight model, which keeps a one-dimensional Gaussian model
   well mixed at the boundary (Wilson & Flesch, J. Appl. Meteorol. 32, 1695, 1993); without
   it a grain just reflected would still see the updraught that carried it up, for a time
   T_L, and the grains would gather under the lid.  Grain i moved by at most |w| dt in the
   step, so the mirrored centre stays within the neighbour skin of where it was.
------------------------------------------------------------------------- */

void FixRansColumn::post_integrate() {
  double **x = atom->x, **v = atom->v;
  const int *mask = atom->mask;
  for (int i = 0; i < atom->nlocal; ++i) {
    if (!(mask[i] & groupbit) || !(mask[i] & moving_bit_) || x[i][2] <= lid_) continue;
    x[i][2] = 2.0 * lid_ - x[i][2];
    v[i][2] = -std::fabs(v[i][2]);
    if (fluct_store_) fluct_store_->array_atom[i][2] = -fluct_store_->array_atom[i][2];
    ++lid_reflections_;
  }
}

/* ---------------------------------------------------------------------- */

void FixRansColumn::fail(const char *what) {
  std::string msg = std::string("fix rans/column: ") + what;
  error->all(FLERR, msg.c_str());
}

double FixRansColumn::keyword_number(int narg, char **arg, int iarg, const char *name) {
  if (iarg + 1 >= narg) {
    std::string msg = std::string("fix rans/column: keyword ") + name + " needs a value";
    error->all(FLERR, msg.c_str());
  }
  char *end = NULL;
  const double v = strtod(arg[iarg + 1], &end);
  if (end == arg[iarg + 1] || *end != '\0' || !std::isfinite(v)) {
    std::string msg = std::string("fix rans/column: keyword ") + name + " needs a finite number, got '" +
                      arg[iarg + 1] + "'";
    error->all(FLERR, msg.c_str());
  }
  return v;
}

void FixRansColumn::parse(int narg, char **arg) {
  auto bad = [&](const std::string &msg) { fail(msg.c_str()); };
  auto whole = [&](int iarg, const char *name) {  // a whole number (its range: the callers)
    const double v = keyword_number(narg, arg, iarg, name);
    if (!(v == std::floor(v) && std::fabs(v) < 2e9)) {
      char buf[256];
      snprintf(buf, sizeof(buf), "%s = %g is not a whole number", name, v);
      bad(buf);
    }
    return static_cast<int>(v);
  };
  auto positive = [&](int iarg, const char *name) {
    const int n = whole(iarg, name);
    if (n < 1) bad(std::string(name) + " = " + std::to_string(n) + " is out of range: must be >= 1");
    return n;
  };
  auto onoff = [&](int iarg, const char *name) {
    if (iarg + 1 >= narg) bad(std::string("keyword ") + name + " needs on or off");
    if (strcmp(arg[iarg + 1], "on") == 0) return true;
    if (strcmp(arg[iarg + 1], "off") == 0) return false;
    bad(std::string("keyword ") + name + " takes on or off, got '" + arg[iarg + 1] + "'");
    return false;
  };
  // The fix's own real keywords: target and range [lo (or above), hi].
  struct RealKeyword {
    const char *name;
    double *target;
    double lo;
    bool lo_ok;
    double hi;
  };
  const RealKeyword reals[] = {
      {"zlo", &zlo_, -INFINITY, true, INFINITY},   {"zhi", &zhi_, -INFINITY, true, INFINITY},
      {"dz", &dz_, 0.0, false, INFINITY},          {"fine", &fine_, 0.0, true, INFINITY},
      {"stretch", &stretch_, 1.0, true, 2.0},      {"dzmax", &dzmax_, 0.0, false, INFINITY},
      {"dzfraction", &dz_fraction_, 0.0, false, 1.0},
      {"window", &window_, -INFINITY, true, INFINITY},  // range: check_fix_options below
      {"lid", &lid_, -INFINITY, true, INFINITY},        // range: (zlo, zhi], below
  };
  struct IntKeyword {
    const char *name;
    int *target;
  };
  // ranges and rules: check_fix_options below
  const IntKeyword ints[] = {{"update", &update_every_}, {"sample", &sample_every_}, {"hold", &hold_every_}};
  // Keywords the measurements ruled out, with what stands in their place.
  struct Retired {
    const char *name, *instead;
  };
  const Retired retired[] = {
      {"forces", "the fluid at each grain is computed at every evaluation of its force (hold N holds the whole "
                 "force)"},
      {"follow", "the fluid at each grain is computed at every evaluation of its force (hold N holds the whole "
                 "force)"},
      {"holdlinear", "a held force is held unchanged (hold N)"},
      {"offset", "the samples offset is automatic: on exactly when hold > 1 and sample > hold"},
  };

  int iarg = 3;
  while (iarg < narg) {
    const char *k = arg[iarg];
    bool done = false;
    for (const rans_column::RealParam &q : rans_column::real_params()) {
      if (*q.keyword && strchr(q.keyword, ' ') == NULL && strcmp(k, q.keyword) == 0) {
        params_.*q.member = keyword_number(narg, arg, iarg, k);  // range: rans_column::validate below
        iarg += 2;
        done = true;
        break;
      }
    }
    for (const RealKeyword &r : reals) {
      if (done || strcmp(k, r.name) != 0) continue;
      const double v = keyword_number(narg, arg, iarg, k);
      const bool ok = (r.lo_ok ? v >= r.lo : v > r.lo) && v <= r.hi;
      if (!ok) {
        char buf[256];
        if (std::isfinite(r.hi))
          snprintf(buf, sizeof(buf), "%s = %g is out of range: must be between %g and %g", k, v, r.lo, r.hi);
        else
          snprintf(buf, sizeof(buf), "%s = %g is out of range: must be %s %g", k, v, r.lo_ok ? ">=" : ">", r.lo);
        bad(buf);
      }
      *r.target = v;
      iarg += 2;
      done = true;
    }
    for (const IntKeyword &n : ints) {
      if (done || strcmp(k, n.name) != 0) continue;
      *n.target = whole(iarg, k);
      iarg += 2;
      done = true;
    }
    // the fluctuation model's constants (RANS_COLUMN_FLUCT_PARAMS; range: rans_column::validate below)
    for (const rans_column::FluctParam &q : rans_column::fluct_params()) {
      if (done || strcmp(k, q.name) != 0) continue;
      fluct_params_.*q.member = keyword_number(narg, arg, iarg, k);
      iarg += 2;
      done = true;
    }
    for (const Retired &r : retired)
      if (strcmp(k, r.name) == 0) bad(std::string("keyword ") + k + " was retired: " + r.instead);
    if (done) continue;
    if (strcmp(k, "mixing") == 0) {
      if (iarg + 1 >= narg) bad("keyword mixing needs differential or vandriest RVD");
      if (strcmp(arg[iarg + 1], "differential") == 0) {
        params_.mixing = rans_column::Mixing::differential;
        iarg += 2;
      } else if (strcmp(arg[iarg + 1], "vandriest") == 0) {
        // mixing vandriest [RVD]: the constant is optional (default: the solver's, Sec. II.D.1)
        params_.mixing = rans_column::Mixing::vandriest;
        char *end = NULL;
        if (iarg + 2 < narg) strtod(arg[iarg + 2], &end);
        if (end && end != arg[iarg + 2] && *end == '\0') {
          params_.R_vd = keyword_number(narg, arg, iarg + 1, "mixing vandriest");
          iarg += 3;
        } else {
          iarg += 2;
        }
      } else {
        bad(std::string("keyword mixing takes differential or vandriest, got '") + arg[iarg + 1] + "'");
      }
    } else if (strcmp(k, "schedule") == 0) {
      // schedule steady | table N t1 u1 ... tN uN | periodic PERIOD AMPLITUDE PHASE (rans_column_forcing.h)
      if (iarg + 1 >= narg) bad("keyword schedule needs steady, table N t1 u1 ... or periodic PERIOD AMPLITUDE PHASE");
      const char *kind = arg[iarg + 1];
      try {
        if (strcmp(kind, "steady") == 0) {
          forcing_ = rans_column::Forcing();
          iarg += 2;
        } else if (strcmp(kind, "table") == 0) {
          const int n = positive(iarg + 1, "schedule table N");
          if (iarg + 2 + 2 * n >= narg)
            bad("keyword schedule table " + std::to_string(n) + " needs " + std::to_string(n) + " pairs t u_*");
          std::vector<double> t(n), u(n);
          for (int j = 0; j < n; ++j) {
            t[j] = keyword_number(narg, arg, iarg + 2 + 2 * j, "schedule table t");
            u[j] = keyword_number(narg, arg, iarg + 3 + 2 * j, "schedule table u_*");
          }
          forcing_ = rans_column::Forcing::table(t, u);
          iarg += 3 + 2 * n;
        } else if (strcmp(kind, "periodic") == 0) {
          if (iarg + 4 >= narg) bad("keyword schedule periodic needs PERIOD AMPLITUDE PHASE");
          forcing_ = rans_column::Forcing::periodic(keyword_number(narg, arg, iarg + 1, "schedule periodic PERIOD"),
                                                    keyword_number(narg, arg, iarg + 2, "schedule periodic AMPLITUDE"),
                                                    keyword_number(narg, arg, iarg + 3, "schedule periodic PHASE"));
          iarg += 5;
        } else {
          bad(std::string("keyword schedule takes steady, table or periodic, got '") + kind + "'");
        }
      } catch (const std::invalid_argument &e) {
        bad(e.what());
      }
    } else if (strcmp(k, "fluctuations") == 0) {
      // fluctuations off | on SEED (SEED a whole number in [0, 2^64))
      if (iarg + 1 >= narg) bad("keyword fluctuations needs off or on SEED");
      if (strcmp(arg[iarg + 1], "off") == 0) {
        fluct_ = false;
        iarg += 2;
      } else if (strcmp(arg[iarg + 1], "on") == 0) {
        if (iarg + 2 >= narg) bad("keyword fluctuations on needs SEED, a whole number >= 0");
        const char *text = arg[iarg + 2];
        char *end = NULL;
        errno = 0;
        const unsigned long long seed = strtoull(text, &end, 10);
        if (!isdigit(static_cast<unsigned char>(text[0])) || *end != '\0' || errno == ERANGE)
          bad(std::string("fluctuations on SEED: SEED = '") + text + "' is not a whole number in [0, 2^64)");
        fluct_ = true;
        fluct_seed_ = seed;
        iarg += 3;
      } else {
        bad(std::string("keyword fluctuations takes off or on SEED, got '") + arg[iarg + 1] + "'");
      }
    } else if (strcmp(k, "inertia") == 0) {
      inertia_ = onoff(iarg, k);
      iarg += 2;
    } else if (strcmp(k, "archimedes") == 0) {
      params_.archimedes = onoff(iarg, k);
      iarg += 2;
    } else if (strcmp(k, "buoyancy") == 0) {
      buoyancy_ = onoff(iarg, k);
      iarg += 2;
    } else if (strcmp(k, "shortcuts") == 0) {
      shortcuts_ = onoff(iarg, k);
      iarg += 2;
    } else if (strcmp(k, "moving") == 0) {
      if (iarg + 1 >= narg) bad("keyword moving needs a group ID");
      const int g = group->find(arg[iarg + 1]);
      if (g < 0) bad(std::string("keyword moving: no group '") + arg[iarg + 1] + "'");
      moving_bit_ = group->bitmask[g];
      iarg += 2;
    } else if (strcmp(k, "output") == 0) {
      if (iarg + 2 >= narg) bad("keyword output needs FILE N");
      delete[] output_name_;
      output_name_ = new char[strlen(arg[iarg + 1]) + 1];
      strcpy(output_name_, arg[iarg + 1]);
      output_every_ = positive(iarg + 1, "output N");
      iarg += 3;
    } else if (strcmp(k, "budget") == 0) {
      char *end = NULL;
      if (iarg + 1 < narg) strtod(arg[iarg + 1], &end);
      if (iarg + 1 < narg && (end == arg[iarg + 1] || *end != '\0'))
        bad(std::string("keyword budget takes N, the steps between the momentum budget's sums (its values are "
                        "written by fix ave/time on f_ID[1..9]), got '") + arg[iarg + 1] + "'");
      budget_every_ = positive(iarg, k);
      iarg += 2;
    } else {
      bad(std::string("unknown keyword '") + k + "'");
    }
  }
  for (const rans_column::RealParam &q : rans_column::real_params())
    if (q.required && std::isnan(params_.*q.member)) bad(std::string("missing required keyword ") + q.keyword);
  if (std::isnan(zlo_)) bad("missing required keyword zlo");
  if (std::isnan(zhi_)) bad("missing required keyword zhi");
  try {
    rans_column::validate(params_);
    rans_column::validate(fluct_params_);
  } catch (const std::exception &e) {
    bad(e.what());
  }
  if (!(zhi_ > zlo_)) {
    char buf[256];
    snprintf(buf, sizeof(buf), "zhi = %g must be above zlo = %g", zhi_, zlo_);
    bad(buf);
  }
  if (!std::isnan(lid_) && !(lid_ > zlo_ && lid_ <= zhi_)) {
    char buf[256];
    snprintf(buf, sizeof(buf), "lid = %g is out of range: must be above zlo = %g and at most zhi = %g", lid_, zlo_,
             zhi_);
    bad(buf);
  }
  const std::string rules = rans_column::check_fix_options(update_every_, sample_every_, hold_every_, window_);
  if (!rules.empty()) bad(rules);
  offset_ = hold_every_ > 1 && sample_every_ > hold_every_;
  if (budget_every_ == 0) budget_every_ = update_every_;
  if (dzmax_ > 0.0 && dz_ > 0.0 && dzmax_ < dz_) {
    char buf[256];
    snprintf(buf, sizeof(buf), "dzmax = %g must be >= dz = %g", dzmax_, dz_);
    bad(buf);
  }
}

void FixRansColumn::grain_stats(double &dmean, double &ztop, double &count) {
  double local[2] = {0.0, 0.0}, top = -INFINITY;
  for (int i = 0; i < atom->nlocal; ++i) {
    if (!(atom->mask[i] & groupbit)) continue;
    local[0] += 2.0 * atom->radius[i];
    local[1] += 1.0;
    top = std::fmax(top, atom->x[i][2] + atom->radius[i]);
  }
  double sum[2];
  MPI_Allreduce(local, sum, 2, MPI_DOUBLE, MPI_SUM, world);
  MPI_Allreduce(&top, &ztop, 1, MPI_DOUBLE, MPI_MAX, world);
  count = sum[1];
  dmean = count > 0 ? sum[0] / count : 0.0;
}

void FixRansColumn::build_column(const rans_column::Grid &grid) {
  delete column_;
  column_ = NULL;
  try {
    column_ = new rans_column::Column(params_, grid);
  } catch (const std::exception &e) {
    fail(e.what());
  }
  size_array_rows = grid.nodes();
  size_array_cols = kColumns;
  table_.assign(static_cast<size_t>(grid.nodes()) * kColumns, 0.0);
  for (int i = 0; i < grid.nodes(); ++i) table_[i * kColumns] = grid.z(i);
}

/* ---------------------------------------------------------------------- */

// System checks: gravity (for buoyancy, Eq. 14) from the one fix gravity.  init() also
// runs for write_restart, after a deck has unfixed its gravity, so the error waits for setup.
void FixRansColumn::init() {
  gravity_[0] = gravity_[1] = gravity_[2] = 0.0;
  gravity_fix_ = NULL;
  gravity_fixes_ = 0;
  for (int i = 0; i < modify->nfix; ++i) {
    if (strcmp(modify->fix[i]->style, "gravity") == 0) {
      gravity_fix_ = static_cast<FixGravity *>(modify->fix[i]);
      ++gravity_fixes_;
    }
  }
}

void FixRansColumn::setup(int /*vflag*/) {
  if (buoyancy_) {
    if (gravity_fixes_ != 1) fail("buoyancy needs exactly one fix gravity (or set buoyancy off)");
    // fix gravity computes its vector in its own init(), which may come after ours
    gravity_fix_->get_gravity(gravity_);
  }
  list_nlocal_ = -1;  // setup may have renumbered the atoms at an unchanged step
  if (update->dt != clock_dt_) {  // a new time step: the clock goes on from now at the new rate
    clock_time_ = fluid_time(update->ntimestep);
    clock_step_ = update->ntimestep;
    clock_dt_ = update->dt;
  }
  // A fresh fix starts from a profile solved on the grains as they are (the steady solve,
  // with inertia on too: the fluid starts in equilibrium with the forcing of its first
  // time); a restarted one continues with the fluid of its restart file.
  if (column_->solves() == 0) {
    sample();
    close_block(1.0);
    solve_fluid(false);
    if (output_every_ > 0 && update->ntimestep % output_every_ == 0) write_profile();
  }
  apply_forces(false);
  own_time_ = 0.0;
  for (double &t : part_time_) t = 0.0;
  run_start_ = MPI_Wtime();
}

void FixRansColumn::post_force(int /*vflag*/) {
  const double t0 = MPI_Wtime();
  const bigint step = update->ntimestep;
  // hold N: the force evaluated on the multiples of N (sample and update are) and in setup,
  // held in between (per grain: a neighbour-list build in between keeps it)
  refresh_list();
  const bool evaluate = step % hold_every_ == 0 || !hold_valid_;
  const bool solve = step % update_every_ == 0;
  // A sample on a step without a solve is taken by the force pass itself, which evaluates
  // the same drag at the same grains.  With the samples offset no sample falls on a solve
  // (a multiple of sample): every one is taken by an evaluation.
  const bool sample_step = step % sample_every_ == sample_phase();
  const bool fed = sample_step && !solve && shortcuts_;
  // the parts of the own time other than the forces, timed only on the steps they run
  // (part_time_: samples in their own pass, solves, the profile file)
  auto timed = [this](int part, auto &&work) {
    const double a = MPI_Wtime();
    work();
    part_time_[part] += MPI_Wtime() - a;
  };
  if (sample_step && !fed) timed(0, [this] { sample(); });
  if (solve)
    timed(1, [this] {
      close_block(1.0 / window_);
      solve_fluid(inertia_);
    });
  if (output_every_ > 0 && step % output_every_ == 0) timed(2, [this] { write_profile(); });
  if (evaluate)
    apply_forces(fed);
  else
    apply_held();
  own_time_ += MPI_Wtime() - t0;
}

// The fix's own cost, measured inside the run it adds to (so free of the run-to-run noise
// of comparing two runs): the wall time of post_force, averaged over the ranks, against
// the run's wall time since setup.
void FixRansColumn::post_run() {
  finish_sample();  // a run leaves the column's samples complete (write_restart, the next run)
  const double elapsed = MPI_Wtime() - run_start_;
  double mean = 0.0;
  MPI_Allreduce(&own_time_, &mean, 1, MPI_DOUBLE, MPI_SUM, world);
  mean /= comm->nprocs;
  char line[512];
  auto report = [&]() {  // rank 0, to the screen and the log
    if (comm->me != 0) return;
    if (screen) fputs(line, screen);
    if (logfile) fputs(line, logfile);
  };
  snprintf(line, sizeof(line), "fix rans/column own time: %.6g s of %.6g s (%.3f%%), mean over %d rank(s)\n",
           mean, elapsed, elapsed > 0.0 ? 100.0 * mean / elapsed : 0.0, comm->nprocs);
  report();
  double parts[3];
  MPI_Allreduce(part_time_, parts, 3, MPI_DOUBLE, MPI_SUM, world);
  for (double &t : parts) t /= comm->nprocs;
  snprintf(line, sizeof(line), "fix rans/column own time by part: forces %.6g s (with the samples the force pass "
           "takes), samples %.6g s, solves %.6g s, files %.6g s\n",
           mean - parts[0] - parts[1] - parts[2], parts[0], parts[1], parts[2]);
  report();
  if (!shortcuts_) {
    snprintf(line, sizeof(line), "fix rans/column: shortcuts off, ran without its exact shortcuts\n");
    report();
  }
  if (!std::isnan(lid_)) {
    bigint total = 0;
    MPI_Allreduce(&lid_reflections_, &total, 1, MPI_LMP_BIGINT, MPI_SUM, world);
    snprintf(line, sizeof(line), "fix rans/column: lid at z = %g: " BIGINT_FORMAT " reflection(s) since the fix was "
             "created\n", lid_, total);
    report();
  }
}

double FixRansColumn::area() const { return domain->xprd * domain->yprd; }

// Eqs. 8-11: volume and drag (linearised in u around the current profile) of every
// grain, shared among the cells its sphere crosses, summed over all ranks.
void FixRansColumn::sample() {
  double **x = atom->x, **v = atom->v, *radius = atom->radius;
  finish_sample();
  refresh_list();
  const double zlo = zlo_, zhi = column_->grid().zhi();
  for (const int i : list_) {
    const double r = radius[i], z = x[i][2];
    if (z + r <= zlo || z - r >= zhi) continue;
    if (z <= zlo) {
      // feels no drag (fluid at rest below zlo): occupies volume, exchanges no momentum
      column_->add_grain(z, r, 0.0, 0.0);
      continue;
    }
    double beta, force;
    if (fluct_) {  // at the fluid velocity the grain sees now, u + u' (a sample step evaluates its force)
      double up[3];
      fluctuation(i, z, up);
      const double vs[3] = {v[i][0], v[i][1] - up[1], v[i][2] - up[2]};
      rans_column::drag_linearised(params_, 2.0 * r, column_->velocity(z) + up[0], vs, beta, force);
    } else {
      rans_column::drag_linearised(params_, 2.0 * r, column_->velocity(z), v[i], beta, force);
    }
    column_->add_grain(z, r, beta, force);
  }
  close_sample();
}

// The open sample summed over the ranks and closed.  With the samples offset the sum is started
// here and completed by finish_sample, at least hold steps later (the next sample or solve):
// the ranks do not wait for each other at every sample (on 2 ranks such waits, the imbalance
// of the step's other work, were ~0.4% of a paper-size run).  The same sums either way.
void FixRansColumn::close_sample() {
  if (offset_) {
    MPI_Iallreduce(MPI_IN_PLACE, column_->sample_data(), column_->sample_size(), MPI_DOUBLE, MPI_SUM, world,
                   &sample_request_);
    sample_pending_ = true;
    sample_area_ = area();
    return;
  }
  MPI_Allreduce(MPI_IN_PLACE, column_->sample_data(), column_->sample_size(), MPI_DOUBLE, MPI_SUM, world);
  column_->end_sample(area());
}

// Completes and closes a sample close_sample left summing (nothing otherwise): before the
// column's samples are next added to, averaged or written.
void FixRansColumn::finish_sample() {
  if (!sample_pending_) return;
  MPI_Wait(&sample_request_, MPI_STATUS_IGNORE);
  sample_pending_ = false;
  column_->end_sample(sample_area_);
}

// The block of samples since the last solve, averaged into the column's cell data
void FixRansColumn::close_block(double weight) {
  finish_sample();
  column_->end_block(weight);
}

// The fix's clock: the simulated time since the fix was first created (restart() keeps it).
double FixRansColumn::fluid_time(bigint step) const {
  return clock_time_ + static_cast<double>(step - clock_step_) * clock_dt_;
}

// The fluid at this step: u_* from the schedule at the fix's clock (Eq. 16), then the steady
// solve (Eqs. 15-20) or, with step, one backward-Euler step of Eq. 7 over the update
// interval (Column::solve_step).
void FixRansColumn::solve_fluid(bool step) {
  try {
    if (!forcing_.steady()) column_->set_ustar(forcing_.ustar(fluid_time(update->ntimestep), params_.ustar));
    if (step)
      column_->solve_step(update_every_ * update->dt);
    else
      column_->solve();
  } catch (const std::invalid_argument &e) {  // u_* of the schedule or dt out of range
    char buf[600];
    snprintf(buf, sizeof(buf), "fix rans/column: step " BIGINT_FORMAT ": %s", update->ntimestep, e.what());
    error->all(FLERR, buf);
  } catch (const rans_column::SolverError &e) {
    // Keep the solver's input, so a failure can be replayed (sedtrans.column.replay_failure).
    char name[128];
    snprintf(name, sizeof(name), "rans_column_failure_" BIGINT_FORMAT ".txt", update->ntimestep);
    int written = 0;
    if (comm->me == 0) {
      FILE *fp = fopen(name, "w");
      if (fp) {
        written = 1;
        // header: every parameter of the solver's list by name (sedtrans.column.replay_failure)
        fprintf(fp, "#");
        for (const rans_column::RealParam &q : rans_column::real_params())
          fprintf(fp, " %s %.17g", q.name, column_->params().*q.member);  // u_* as applied
        fprintf(fp, " mixing %d archimedes %d\n", params_.mixing == rans_column::Mixing::vandriest ? 1 : 0,
                params_.archimedes ? 1 : 0);
        fprintf(fp, "z_lo z_hi phi beta gamma\n");
        const rans_column::Grid &g = column_->grid();
        for (int k = 0; k < g.cells(); ++k)
          fprintf(fp, "%.17g %.17g %.17g %.17g %.17g\n", g.z(k), g.z(k + 1), column_->cell_phi()[k],
                  column_->cell_beta()[k], column_->cell_gamma()[k]);
        fclose(fp);
      }
    }
    MPI_Bcast(&written, 1, MPI_INT, 0, world);
    char buf[900];
    snprintf(buf, sizeof(buf), "fix rans/column: step " BIGINT_FORMAT ": %s (solver input %s %s)",
             update->ntimestep, e.what(), written ? "written to" : "could not be written to", name);
    error->all(FLERR, buf);
  }
  refresh_table();
}

void FixRansColumn::refresh_table() {
  if (fluct_) {  // the fluctuations' coefficients from the new l and du/dz (rans_column_fluct.h)
    try {
      fluct_profile_.reset(new rans_column::FluctProfile(fluct_params_, *column_));
    } catch (const std::exception &e) {
      fail(e.what());
    }
  }
  const std::vector<double> phi = column_->node_phi(), fx = column_->node_fx();
  for (int i = 0; i < column_->grid().nodes(); ++i) {
    double *row = &table_[static_cast<size_t>(i) * kColumns];
    row[1] = column_->u()[i];
    row[2] = column_->ell()[i];
    row[3] = column_->tau_f()[i];
    row[4] = column_->tau_p()[i];
    row[5] = phi[i];
    row[6] = fx[i];
  }
}

// The grains the per-step work visits: the group's grains whose sphere reaches above
// zlo - margin, by local index in ascending order (the order of the sums, as in a loop over
// every atom).  Rebuilt whenever the atoms may have been renumbered or exchanged (on each
// neighbour-list build, and whenever the number of local atoms changes).  Between two
// builds no atom moves more than half the skin (neighbour checks every step, no delay), so
// with margin = skin no grain outside the list can enter the column before the next build.
// Every grain is listed when that bound does not hold (other neighbour settings), with
// buoyancy (it acts on every grain) and with shortcuts off.
void FixRansColumn::build_list() {
  const int nlocal = atom->nlocal;
  const bool all = !shortcuts_ || buoyancy_ || neighbor->every != 1 || neighbor->delay != 0 || !neighbor->dist_check;
  const double floor = all ? -INFINITY : zlo_ - neighbor->skin;
  double **x = atom->x, *radius = atom->radius;
  const int *mask = atom->mask;
  double **hold = hold_store_ ? hold_store_->array_atom : NULL;
  list_.clear();
  listed_.assign(nlocal, 0);
  for (int i = 0; i < nlocal; ++i) {
    if (!(mask[i] & groupbit)) continue;
    if (x[i][2] + radius[i] > floor) {
      list_.push_back(i);
      listed_[i] = 1;
      continue;
    }
    // out of the column until the next build: no held force (it gets none until the next
    // evaluation, as a grain out of the column at the last one); written only where it is
    // not zero already (most of the deep bed), a read being cheaper than a write
    if (hold && std::any_of(hold[i], hold[i] + kHoldValues, [](double h) { return h != 0.0; }))
      std::fill(hold[i], hold[i] + kHoldValues, 0.0);
  }
  list_nlocal_ = nlocal;
  list_lastcall_ = neighbor->lastcall;
}

// Whether the local atoms may have been renumbered or exchanged since the list was made: a
// neighbour-list build since, or another local atom count.
bool FixRansColumn::atoms_changed() const {
  return atom->nlocal != list_nlocal_ || neighbor->lastcall != list_lastcall_;
}

// The list, rebuilt if the atoms may have changed since it was made (build_list).
void FixRansColumn::refresh_list() {
  if (!shortcuts_ || atoms_changed()) build_list();
}

// Whether the budget's sums are kept this step: wherever the global vector can be read
// (LAMMPS reads a fix's vector only on multiples of its global_freq, budget N; thermo also
// on the last step of a run), and in setup.
bool FixRansColumn::sums_due(bigint step) const {
  return !shortcuts_ || step % budget_every_ == 0 || step == update->laststep || step == output->next_thermo ||
         update->setupflag;
}

// Stops the run on a non-finite fluid force on local grain i (u: the fluid velocity at it).
void FixRansColumn::non_finite(int i, double u) {
  char buf[512];
  snprintf(buf, sizeof(buf),
           "fix rans/column: step " BIGINT_FORMAT ": non-finite fluid force on grain %d at z = %g "
           "(u = %g, velocity %g %g %g)",
           update->ntimestep, atom->tag[i], atom->x[i][2], u, atom->v[i][0], atom->v[i][1], atom->v[i][2]);
  error->one(FLERR, buf);
}

// Eqs. 2-4 and 14 on every grain of the group in the column (the list above): drag with
// the full slip velocity at the centre, the fluid velocity being horizontal (with
// fluctuations on, u + u' of each grain: fluctuation() below); buoyancy; the
// horizontal Archimedes force as the integral of dtau_f/dz over the sphere (the part inside
// the column), so that the grains receive what the column's 1/(1 - phi) term takes
// (Eqs. 15, 18b).  Grains centred below zlo feel no drag (fluid at rest there).  On the
// steps where the momentum budget can be read, the sums of what was applied and of the x
// force the grains carried before (contacts, walls) are kept (compute_vector).
// With feed_sample the same pass also adds every grain to the fluid's open sample (Eqs.
// 8-11), with the drag it has just evaluated and its derivative in u: what sample() would
// add, with the fluid velocity at the centre from the same table.  With hold N > 1 each
// grain's force is also kept, for the steps up to the next evaluation (apply_held).
void FixRansColumn::apply_forces(bool feed_sample) {
  double **x = atom->x, **v = atom->v, **f = atom->f, *radius = atom->radius;
  const int *mask = atom->mask;
  const bigint step = update->ntimestep;
  refresh_list();
  const bool due = sums_due(step);
  // hold N > 1: every evaluation keeps its sums and each grain's force, which the steps up
  // to the next evaluation apply again (apply_held)
  const bool store = hold_every_ > 1;
  const bool sums = due || store;
  double **hold = store ? hold_store_->array_atom : NULL;
  double drag_sum = 0.0, arch_sum = 0.0, held_sum = 0.0;
  const double before_sum = due ? force_before() : 0.0;
  if (feed_sample) finish_sample();
  const double zlo = zlo_, zhi = column_->grid().zhi();
  const double bx = -params_.rho * gravity_[0], by = -params_.rho * gravity_[1], bz = -params_.rho * gravity_[2];
  const rans_column::DragLaw drag(params_);
  // In blocks of the list, each step a loop of its own so that successive grains overlap:
  // the grains of the block in the column, then the fluid at them in one pass
  // (Column::fluid_on_grains: its cell lookups are chains of dependent loads), the squared
  // slip speeds, the drag coefficients of the block at once (DragLaw::coefficients: two
  // grains per instruction, the square roots of successive grains overlapping), then the
  // forces.  The same arithmetic as grain by grain, bit for bit.
  constexpr int kBlock = 256;
  int idx[kBlock];
  double ub[kBlock], archb[kBlock], dia[kBlock], slip2[kBlock], coef[kBlock], slope[kBlock], slip[kBlock];
  double zb[kBlock], rb[kBlock];
  double upb[kBlock][3];  // fluctuations on: (u', v', w') at each grain of the block
  const int nlist = static_cast<int>(list_.size());
  for (int k0 = 0; k0 < nlist; k0 += kBlock) {
    const int kend = std::min(nlist, k0 + kBlock);
    int m = 0;
    for (int k = k0; k < kend; ++k) {
      const int i = list_[k];
      const double r = radius[i], z = x[i][2];
      if (z + r <= zlo && !buoyancy_) {  // below the column: the fluid is at rest there
        if (store) std::fill(hold[i], hold[i] + kHoldValues, 0.0);  // not evaluated: no force
        continue;
      }
      if (z > zhi) {
        char buf[512];
        snprintf(buf, sizeof(buf),
                 "fix rans/column: step " BIGINT_FORMAT ": grain %d at z = %g is above the column top zhi = %g "
                 "(keyword lid keeps the grains below a height)",
                 step, atom->tag[i], z, zhi);
        error->one(FLERR, buf);
      }
      idx[m] = i;
      zb[m] = z;
      rb[m] = r;
      dia[m] = 2.0 * r;
      ++m;
    }
    // the fluid at the grains (Eqs. 5, 14; arch: the sphere's integral, 0 with archimedes off)
    column_->fluid_on_grains(m, zb, rb, ub, archb);
    if (fluct_) {  // the fluid velocity each grain sees is u + u' (fluctuation)
      for (int j = 0; j < m; ++j) {
        const double *vi = v[idx[j]];
        double *up = upb[j];
        fluctuation(idx[j], zb[j], up);
        const double sx = (ub[j] + up[0]) - vi[0], sy = up[1] - vi[1], sz = up[2] - vi[2];
        slip2[j] = sx * sx + sy * sy + sz * sz;
      }
    } else {
      for (int j = 0; j < m; ++j) {
        const double *vi = v[idx[j]];
        const double sx = ub[j] - vi[0], sy = -vi[1], sz = -vi[2];
        slip2[j] = sx * sx + sy * sy + sz * sz;
      }
    }
    if (feed_sample)
      drag.coefficients(m, dia, slip2, coef, slope, slip);
    else
      drag.coefficients(m, dia, slip2, coef);
    // The forces.  On the usual step (no sample, no sums, no hold, no buoyancy) the same
    // loop runs with those parts compiled out, and without fluctuations without them.
    auto forces = [&](auto usual, auto fluctuating) {
      constexpr bool kAll = !decltype(usual)::value, kFluct = decltype(fluctuating)::value;
      for (int j = 0; j < m; ++j) {
        const int i = idx[j];
        [[maybe_unused]] const double r = rb[j];
        const double z = zb[j], u = ub[j], arch = archb[j];
        const double *vi = v[i];
        double fx = 0.0, fy = 0.0, fz = 0.0;
        [[maybe_unused]] double sx = 0.0;
        if (z > zlo) {  // a grain centred below zlo (there for its buoyancy) feels no drag
          const double c = coef[j];
          if constexpr (kFluct) {  // Eq. 3 at the fluid velocity the grain sees, u + u'
            const double *up = upb[j];
            sx = (u + up[0]) - vi[0];
            fx = c * sx;
            fy = c * (up[1] - vi[1]);
            fz = c * (up[2] - vi[2]);
          } else {
            fx = c * (u - vi[0]);  // Eq. 3
            fy = c * -vi[1];
            fz = c * -vi[2];
          }
        }
        if constexpr (kAll) {
          if (feed_sample && z + r > zlo) {
            // as drag_linearised: beta = d f_x/du (Eqs. 3-4), at the slip the grain has (its
            // fluctuation included: the column takes the drag the grain receives)
            const double dx = kFluct ? sx : u - vi[0];
            const double beta = z > zlo ? rans_column::DragLaw::derivative(coef[j], slope[j], dx, slip[j]) : 0.0;
            column_->add_grain(z, r, beta, fx);
          }
          if (sums) {
            drag_sum += fx;
            arch_sum += arch;
          }
        }
        fx += arch;
        if constexpr (kAll) {
          if (sums && !(mask[i] & moving_bit_)) held_sum += fx;  // a grain held at rest passes it to what holds it
          if (buoyancy_) {                                        // Eq. 14, -rho_f V g
            const double vol = 4.0 / 3.0 * kPi * r * r * r;
            fx += vol * bx;
            fy += vol * by;
            fz += vol * bz;
          }
        }
        if (!std::isfinite(fx) || !std::isfinite(fy) || !std::isfinite(fz)) non_finite(i, u);
        f[i][0] += fx;
        f[i][1] += fy;
        f[i][2] += fz;
        if constexpr (kAll) {
          if (store) {
            double *h = hold[i];
            h[0] = fx;
            h[1] = fy;
            h[2] = fz;
          }
        }
      }
    };
    const bool usual = !feed_sample && !sums && !buoyancy_;
    if (fluct_) {
      if (usual)
        forces(std::true_type{}, std::true_type{});
      else
        forces(std::false_type{}, std::true_type{});
    } else {
      if (usual)
        forces(std::true_type{}, std::false_type{});
      else
        forces(std::false_type{}, std::false_type{});
    }
  }
  if (feed_sample) close_sample();
  hold_sums_[0] = drag_sum;
  hold_sums_[1] = arch_sum;
  hold_sums_[2] = held_sum;
  hold_valid_ = store;
  if (due) {
    local_sums_[0] = drag_sum;
    local_sums_[1] = arch_sum;
    local_sums_[2] = before_sum;
    local_sums_[3] = held_sum;
    sums_step_ = step;
  }
  summed_step_ = -1;
}

// fluctuations on: the fluctuation (u', v', w') of the fluid velocity grain i sees at height z
// (rans_column_fluct.h, at the profile of the last solve), its state first brought to this
// step, which evaluates the grain's force (every sample step does): a grain without a state
// (new, or the fix's first step), or with one from a later step (the step counter was reset),
// takes its first state, FluctProfile::initial_state of this step; an older state is advanced
// over the time since its last update (the exact Ornstein-Uhlenbeck step, so any interval:
// hold N advances it once per evaluation); a state of this step (taken by a sample in a pass
// of its own before the forces, or by the last step of the run before, whose setup evaluates
// again) is not advanced again.  So a sample in its own pass and the force pass see the same
// u', and the samples are the same whichever pass takes them (shortcuts on or off).  The
// draws' index is the step: a pure function of (seed, tag, step), whatever the rank, the
// order of the grains or a restart.  Before the first solve (the first sample of a fresh fix)
// no fluctuation, and the state is left as it is.
void FixRansColumn::fluctuation(int i, double z, double up[3]) {
  double *s = fluct_store_->array_atom[i];
  if (!fluct_profile_) {
    up[0] = up[1] = up[2] = 0.0;
    return;
  }
  const bigint step = update->ntimestep;
  const double last = s[3] - 1.0;  // the step of the state's last update (-1: none)
  const uint64_t tag = static_cast<uint64_t>(atom->tag[i]), index = static_cast<uint64_t>(step);
  if (last < 0.0 || last > static_cast<double>(step)) {
    rans_column::FluctProfile::initial_state(fluct_seed_, tag, index, s);
    s[3] = static_cast<double>(step) + 1.0;
  } else if (last < static_cast<double>(step)) {
    const double dt = (static_cast<double>(step) - last) * update->dt;
    double eta[3];
    fluct_profile_->advance(z, dt, fluct_seed_, tag, index, s, eta, up);
    s[0] = eta[0];
    s[1] = eta[1];
    s[2] = eta[2];
    s[3] = static_cast<double>(step) + 1.0;
    return;
  }
  fluct_profile_->velocity(fluct_profile_->local(z), s, up);
}

// The x force the moving grains of the group carry before this fix adds its own (contacts,
// walls, gravity), summed over the local grains: the budget's vector 6.  Also checks that no
// grain outside the list is in the column (the list's margin held).
double FixRansColumn::force_before() {
  double **x = atom->x, **f = atom->f, *radius = atom->radius;
  const int *mask = atom->mask;
  double before_sum = 0.0;
  for (int i = 0; i < atom->nlocal; ++i) {
    if ((mask[i] & groupbit) && (mask[i] & moving_bit_)) before_sum += f[i][0];
    // a grain outside the list inside the column: the margin did not hold
    if (!listed_[i] && (mask[i] & groupbit) && x[i][2] + radius[i] > zlo_) {
      char buf[512];
      snprintf(buf, sizeof(buf),
               "fix rans/column: step " BIGINT_FORMAT ": grain %d entered the column (z = %g) between two "
               "neighbour-list builds by more than the skin",
               update->ntimestep, atom->tag[i], x[i][2]);
      error->one(FLERR, buf);
    }
  }
  return before_sum;
}

// hold N > 1, a step between two evaluations: each grain of the list gets the force of the
// last evaluation again; on the budget's steps the fluid's sums are that evaluation's and the
// force before is this step's, summed before the fluid force is added.
void FixRansColumn::apply_held() {
  if (sums_due(update->ntimestep)) {
    local_sums_[0] = hold_sums_[0];
    local_sums_[1] = hold_sums_[1];
    local_sums_[2] = force_before();
    local_sums_[3] = hold_sums_[2];
    sums_step_ = update->ntimestep;
    summed_step_ = -1;
  }
  if (list_.empty()) return;
  // both arrays are contiguous, three values per atom (LAMMPS 2d arrays): indexed from their
  // first rows, with no row pointer to load per grain
  double *fa = atom->f[0];
  const double *ha = hold_store_->array_atom[0];
  for (const int i : list_) {
    double *fi = fa + 3 * static_cast<size_t>(i);
    const double *h = ha + kHoldValues * static_cast<size_t>(i);
    fi[0] += h[0];
    fi[1] += h[1];
    fi[2] += h[2];
  }
}

// The momentum budget of the last step (global vector, extensive):
//   1 sum of the horizontal drag applied to the group's grains
//   2 sum of the horizontal Archimedes force applied to them
//   3 A int F_x dz, the drag the column's cell data take from the fluid
//   4 A int phi dtau/dz dz, the Archimedes part the column takes (0 with archimedes off)
//   5 A (rho_f u_*^2 - tau_f(zlo)), what the fluid loses by its own profile
//   6 sum of the x forces the moving grains (keyword moving; default the group) carried
//     before this fix added its own (contacts, walls and fixes that come before it)
//   7 sum of the x fluid force (drag + Archimedes) applied to the group's grains that are not
//     moving (a frozen bed: they pass it on to what holds them; 0 by default)
//   8 A (P - P0)/dt, the fluid's own momentum gain rate over the last step (inertia on; 0
//     after a steady solve): 5 = 3 + 4 + 8
//   9 the u_* of the last solve (the schedule's, or the ustar keyword; intensive)
// 1 + 2 = 3 + 4 exactly when the drag was linearised at the current profile (a bed at
// rest after convergence), on time average otherwise; 3 + 4 + 8 = 5 to the solver tolerance.
double FixRansColumn::compute_vector(int i) {
  if (summed_step_ != update->ntimestep) {
    if (sums_step_ != update->ntimestep) {
      char buf[256];
      snprintf(buf, sizeof(buf), "fix rans/column: its momentum budget (global vector) was read on step " BIGINT_FORMAT
               ", which is not a multiple of budget = %d", update->ntimestep, budget_every_);
      error->all(FLERR, buf);
    }
    MPI_Allreduce(local_sums_, global_sums_, kSums, MPI_DOUBLE, MPI_SUM, world);
    summed_step_ = update->ntimestep;
  }
  const double a = area();
  const rans_column::Column::Budget b = column_->momentum_budget();
  switch (i) {
    case 0: return global_sums_[0];
    case 1: return global_sums_[1];
    case 2: return a * b.drag;
    case 3: return a * b.archimedes;
    case 4: return a * b.loss;
    case 5: return global_sums_[2];
    case 6: return global_sums_[3];
    case 7: return a * b.inertia;
    case 8: return column_->params().ustar;
    default: return 0.0;
  }
}

void FixRansColumn::write_profile() {
  if (!out_) return;
  const double time = update->atime + (update->ntimestep - update->atimestep) * update->dt;
  const int nn = column_->grid().nodes();
  for (int i = 0; i < nn; ++i) {
    const double *row = &table_[static_cast<size_t>(i) * kColumns];
    fprintf(out_, BIGINT_FORMAT " %.17g", update->ntimestep, time);
    for (int j = 0; j < kColumns; ++j) fprintf(out_, " %.17g", row[j]);  // round-trip precision
    fputc('\n', out_);
  }
  fflush(out_);
}

double FixRansColumn::compute_array(int i, int j) {
  if (i < 0 || i >= size_array_rows || j < 0 || j >= kColumns) return 0.0;
  return table_[static_cast<size_t>(i) * kColumns + j];
}

/* ---------------------------------------------------------------------- */

void FixRansColumn::write_restart(FILE *fp) {
  finish_sample();
  std::vector<double> state = column_->pack_state();
  // the solver's state, its length first; with a schedule the length is negated and the clock
  // and the applied u_* follow (the layout without a schedule is unchanged)
  const bool clock = !forcing_.steady();
  state.insert(state.begin(), (clock ? -1.0 : 1.0) * static_cast<double>(state.size()));
  if (clock) {
    state.push_back(static_cast<double>(clock_step_));
    state.push_back(clock_time_);
    state.push_back(clock_dt_);
    state.push_back(column_->params().ustar);
  }
  if (comm->me == 0) {
    const int size = static_cast<int>(state.size() * sizeof(double));
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(state.data(), sizeof(double), state.size(), fp);
  }
}

void FixRansColumn::restart(char *buf) {
  const double *list = reinterpret_cast<const double *>(buf);
  const bool clock = list[0] < 0.0;  // written with a schedule: the clock follows the state
  const size_t n = static_cast<size_t>(std::fabs(list[0]));
  const std::vector<double> state(list + 1, list + 1 + n);
  try {
    // The stored grid wins: defaults derived from the restarted grains may differ.
    build_column(rans_column::Column::state_grid(state));
    column_->unpack_state(state);
    if (clock) {
      // the schedule continues on the first fix's clock, the fluid at the u_* it was solved with
      const double *c = list + 1 + n;
      clock_step_ = static_cast<bigint>(c[0]);
      clock_time_ = c[1];
      clock_dt_ = c[2];
      if (!forcing_.steady()) column_->set_ustar(c[3]);
    }
  } catch (const std::exception &e) {
    fail((std::string("cannot restore the fluid from the restart file: ") + e.what()).c_str());
  }
  refresh_table();
}
