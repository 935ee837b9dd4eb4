/* compute transport/grain ID GROUP transport/grain ZCUT
 *
 * Per grain of the group, a per-atom array of 7 columns (code units; V = (4/3) pi r^3,
 * u and w the grain's x and z velocities):
 *   1 V              2 V u          3 u^2        4 V u^2        5 V w^2
 *   6 u   if the grain is centred above ZCUT (z > ZCUT), else 0
 *   7 u^2 if the grain is centred above ZCUT, else 0
 * and 0 for atoms outside the group.  Summed over the grains (compute reduce) they give
 * the flux of Eq. 29 (column 2) and the sums of Eqs. 32-33; binned in z (fix ave/spatial),
 * the flux density and <w^2> of the profiles.  Each value is computed with the operations,
 * in the order, of the atom-style variables it replaces (4.0/3.0*PI*r*r*r, then V*vx,
 * V*vx*vx, ...), so that the records are the same bit for bit. */

#include "compute_transport_grain.h"

#include <cmath>
#include <cstdlib>
#include <string>

#include "atom.h"
#include "error.h"
#include "memory.h"
#include "update.h"

using namespace LAMMPS_NS;

namespace {
const double kPi = 3.14159265358979323846;  // LIGGGHTS's PI in variables (math_const.h MY_PI)
}

ComputeTransportGrain::ComputeTransportGrain(LAMMPS *lmp, int &iarg, int narg, char **arg)
    : Compute(lmp, iarg, narg, arg) {
  if (narg != iarg + 1) error->all(FLERR, "compute transport/grain takes one value: ZCUT (a height)");
  char *end = NULL;
  zcut_ = strtod(arg[iarg], &end);
  if (end == arg[iarg] || *end != '\0' || !std::isfinite(zcut_)) {
    const std::string msg = std::string("compute transport/grain: ZCUT must be a finite number, got '") +
                            arg[iarg] + "'";
    error->all(FLERR, msg.c_str());
  }
  ++iarg;
  if (!atom->radius_flag) error->all(FLERR, "compute transport/grain needs atoms with a radius (atom_style granular)");
  peratom_flag = 1;
  size_peratom_cols = kColumns;
}

ComputeTransportGrain::~ComputeTransportGrain() { memory->destroy(values_); }

void ComputeTransportGrain::compute_peratom() {
  invoked_peratom = update->ntimestep;
  if (atom->nmax > nmax_) {
    memory->destroy(values_);
    nmax_ = atom->nmax;
    memory->create(values_, nmax_, kColumns, "transport/grain:values");
    array_atom = values_;
  }
  double **x = atom->x, **v = atom->v, *radius = atom->radius;
  const int *mask = atom->mask;
  const double four_thirds_pi = 4.0 / 3.0 * kPi;
  for (int i = 0; i < atom->nlocal; ++i) {
    double *q = values_[i];
    if (!(mask[i] & groupbit)) {
      for (int k = 0; k < kColumns; ++k) q[k] = 0.0;
      continue;
    }
    const double r = radius[i], u = v[i][0], w = v[i][2];
    const double vol = four_thirds_pi * r * r * r;
    const double above = x[i][2] > zcut_ ? 1.0 : 0.0;
    q[0] = vol;
    q[1] = vol * u;
    q[2] = u * u;
    q[3] = vol * u * u;
    q[4] = vol * w * w;
    q[5] = u * above;
    q[6] = u * u * above;
  }
}

double ComputeTransportGrain::memory_usage() { return static_cast<double>(nmax_) * kColumns * sizeof(double); }
