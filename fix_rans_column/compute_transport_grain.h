/* compute transport/grain: the per-grain quantities the transport records sum and bin
 * (inputs/transport.in; python/sedtrans/records.py declares them), in C++ instead of
 * LIGGGHTS atom-style variables, which re-evaluate a parse tree per grain and per variable
 * (2% of a paper-size bed-load run).  Documentation: fix_rans_column/README.md. */

#ifdef COMPUTE_CLASS

ComputeStyle(transport/grain,ComputeTransportGrain)

#else

#ifndef LMP_COMPUTE_TRANSPORT_GRAIN_H
#define LMP_COMPUTE_TRANSPORT_GRAIN_H

#include "compute.h"

namespace LAMMPS_NS {

class ComputeTransportGrain : public Compute {
 public:
  ComputeTransportGrain(class LAMMPS *, int &iarg, int narg, char **arg);
  ~ComputeTransportGrain();
  void init() {}
  void compute_peratom();
  double memory_usage();

  // Columns of the per-atom array (1-based in a deck: c_ID[1] ... c_ID[7]).
  static const int kColumns = 7;

 private:
  double zcut_;
  int nmax_ = 0;
  double **values_ = nullptr;
};

}  // namespace LAMMPS_NS

#endif
#endif
