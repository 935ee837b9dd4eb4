/* C API of the column solver: thin wrappers, see rans_column_capi.h. */
#include "rans_column_capi.h"

#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "rans_column_fluct.h"
#include "rans_column_forcing.h"
#include "rans_column_solver.h"

using rans_column::Column;
using rans_column::Grid;
using rans_column::Params;

struct rc_column {
  Column column;
};

namespace {

const int kSwitches = 2;  // mixing, archimedes, after the real parameters

int real_count() { return static_cast<int>(rans_column::real_params().size()); }

Params to_params(const double *p) {
  Params q;
  const int n = real_count();
  for (int i = 0; i < n; ++i) q.*(rans_column::real_params()[i].member) = p[i];
  q.mixing = p[n] != 0.0 ? rans_column::Mixing::vandriest : rans_column::Mixing::differential;
  q.archimedes = p[n + 1] != 0.0;
  return q;
}

void set_error(char *err, int errlen, const char *msg) {
  if (err && errlen > 0) {
    std::strncpy(err, msg, errlen - 1);
    err[errlen - 1] = '\0';
  }
}

void copy_out(const std::vector<double> &v, double *out) {
  if (out) std::memcpy(out, v.data(), v.size() * sizeof(double));
}

struct FixDefault {
  const char *name, *keyword;
  double value;
  const char *doc;
};
const FixDefault kFixDefaults[] = {
#define RANS_COLUMN_FIX_ENTRY(name, keyword, value, doc) {#name, keyword, value, doc},
    RANS_COLUMN_FIX_DEFAULTS(RANS_COLUMN_FIX_ENTRY)
#undef RANS_COLUMN_FIX_ENTRY
};
const int kFixDefaultCount = sizeof(kFixDefaults) / sizeof(kFixDefaults[0]);

}  // namespace

extern "C" {

int rc_param_count(void) { return real_count() + kSwitches; }

const char *rc_param_name(int i) {
  if (i >= 0 && i < real_count()) return rans_column::real_params()[i].name;
  if (i == real_count()) return "mixing";
  if (i == real_count() + 1) return "archimedes";
  return "";
}

const char *rc_param_keyword(int i) {
  if (i >= 0 && i < real_count()) return rans_column::real_params()[i].keyword;
  return rc_param_name(i);
}

const char *rc_param_doc(int i) {
  if (i >= 0 && i < real_count()) return rans_column::real_params()[i].doc;
  if (i == real_count()) return "mixing length: 0 differential (Eq. 20, the paper's), 1 van Driest (Eq. 21)";
  if (i == real_count() + 1)
    return "1: horizontal Archimedes term of Eq. 14 and the 1/(1 - phi) of Eqs. 15, 18b (the paper's); 0: Eq. 18a";
  return "";
}

int rc_param_required(int i) {
  return (i >= 0 && i < real_count() && rans_column::real_params()[i].required) ? 1 : 0;
}

void rc_default_params(double *p) {
  const Params d;
  const int n = real_count();
  for (int i = 0; i < n; ++i) p[i] = d.*(rans_column::real_params()[i].member);
  p[n] = d.mixing == rans_column::Mixing::vandriest ? 1.0 : 0.0;
  p[n + 1] = d.archimedes ? 1.0 : 0.0;
}

int rc_fix_default_count(void) { return kFixDefaultCount; }
const char *rc_fix_default_name(int i) { return (i >= 0 && i < kFixDefaultCount) ? kFixDefaults[i].name : ""; }
const char *rc_fix_default_keyword(int i) {
  return (i >= 0 && i < kFixDefaultCount) ? kFixDefaults[i].keyword : "";
}
double rc_fix_default_value(int i) { return (i >= 0 && i < kFixDefaultCount) ? kFixDefaults[i].value : 0.0; }
const char *rc_fix_default_doc(int i) { return (i >= 0 && i < kFixDefaultCount) ? kFixDefaults[i].doc : ""; }

int rc_check_fix_options(int update, int sample, int hold, double window, char *message, int length) {
  const std::string problem = rans_column::check_fix_options(update, sample, hold, window);
  set_error(message, length, problem.c_str());
  return problem.empty() ? 0 : 1;
}

int rc_state_part_count(void) { return static_cast<int>(Column::state_parts().size()); }
const char *rc_state_part_name(int i) { return i >= 0 && i < rc_state_part_count() ? Column::state_parts()[i].name : ""; }
const char *rc_state_part_doc(int i) { return i >= 0 && i < rc_state_part_count() ? Column::state_parts()[i].doc : ""; }

rc_column *rc_create(const double *p, const rc_grid *g, char *err, int errlen) {
  try {
    const Grid grid(g->zlo, g->zhi, g->dz, g->fine, g->stretch, g->dzmax);
    return new rc_column{Column(to_params(p), grid)};
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return nullptr;
  }
}

rc_column *rc_create_nodes(const double *p, int n, const double *z, char *err, int errlen) {
  try {
    const Grid grid(std::vector<double>(z, z + n));
    return new rc_column{Column(to_params(p), grid)};
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return nullptr;
  }
}

void rc_destroy(rc_column *c) { delete c; }
int rc_nodes(const rc_column *c) { return c->column.grid().nodes(); }
int rc_cells(const rc_column *c) { return c->column.grid().cells(); }
void rc_node_heights(const rc_column *c, double *z) { copy_out(c->column.grid().nodes_z(), z); }

int rc_set_cells(rc_column *c, const double *phi, const double *beta, const double *gamma, char *err,
                 int errlen) {
  const int n = rc_cells(c);
  try {
    c->column.set_cells(std::vector<double>(phi, phi + n), std::vector<double>(beta, beta + n),
                        std::vector<double>(gamma, gamma + n));
    return 0;
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return 1;
  }
}

void rc_add_grains(rc_column *c, int n, const double *zc, const double *radius, const double *beta,
                   const double *force) {
  for (int i = 0; i < n; ++i) c->column.add_grain(zc[i], radius[i], beta[i], force[i]);
}

void rc_end_sample(rc_column *c, double area) { c->column.end_sample(area); }
void rc_end_block(rc_column *c, double weight) { c->column.end_block(weight); }

void rc_cell_data(const rc_column *c, double *phi, double *beta, double *gamma) {
  copy_out(c->column.cell_phi(), phi);
  copy_out(c->column.cell_beta(), beta);
  copy_out(c->column.cell_gamma(), gamma);
}

int rc_solve(rc_column *c, char *err, int errlen) {
  try {
    c->column.solve();
    return 0;
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return 1;
  }
}

void rc_profile(const rc_column *c, double *u, double *dudz, double *ell, double *tau_f, double *tau_p,
                double *phi, double *fx) {
  const Column &col = c->column;
  copy_out(col.u(), u);
  copy_out(col.dudz(), dudz);
  copy_out(col.ell(), ell);
  copy_out(col.tau_f(), tau_f);
  copy_out(col.tau_p(), tau_p);
  if (phi) copy_out(col.node_phi(), phi);
  if (fx) copy_out(col.node_fx(), fx);
}

double rc_velocity(const rc_column *c, double z) { return c->column.velocity(z); }
double rc_dtau_dz(const rc_column *c, double z) { return c->column.dtau_dz(z); }

void rc_archimedes_force(const rc_column *c, int n, const double *zc, const double *radius, double *out) {
  for (int i = 0; i < n; ++i) out[i] = c->column.archimedes_force(zc[i], radius[i]);
}

void rc_fluid_on_grain(const rc_column *c, int n, const double *zc, const double *radius, double *u,
                       double *arch) {
  for (int i = 0; i < n; ++i) c->column.fluid_on_grain(zc[i], radius[i], u[i], arch[i]);
}

void rc_fluid_on_grains(const rc_column *c, int n, const double *zc, const double *radius, double *u,
                        double *arch) {
  c->column.fluid_on_grains(n, zc, radius, u, arch);
}

void rc_momentum_budget(const rc_column *c, double *out) {
  const Column::Budget b = c->column.momentum_budget();
  out[0] = b.drag;
  out[1] = b.archimedes;
  out[2] = b.loss;
}
int rc_bed_mode(const rc_column *c) { return c->column.bed_mode() ? 1 : 0; }
double rc_lambda_b(const rc_column *c) { return c->column.lambda_b(); }
int rc_iterations(const rc_column *c) { return c->column.last_iterations(); }

double rc_drag_coefficient(const double *p, double diameter, double slip_speed) {
  return rans_column::drag_coefficient(to_params(p), diameter, slip_speed);
}

void rc_drag_coefficients(const double *p, int n, const double *diameter, const double *slip2, double *c) {
  rans_column::DragLaw(to_params(p)).coefficients(n, diameter, slip2, c);
}

void rc_drag_linearised(const double *p, double diameter, double u0, double vx, double vy, double vz,
                        double *beta, double *force) {
  const double v[3] = {vx, vy, vz};
  rans_column::drag_linearised(to_params(p), diameter, u0, v, *beta, *force);
}

// ---- The fluid's inertia: the unsteady column (rans_column_unsteady.h) ----------------

int rc_solve_step(rc_column *c, double dt, char *err, int errlen) {
  try {
    c->column.solve_step(dt);
    return 0;
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return 1;
  }
}

double rc_step_dt(const rc_column *c) { return c->column.inertia().dt(); }
double rc_fluid_momentum(const rc_column *c) { return c->column.fluid_momentum(); }
double rc_fluid_inertia(const rc_column *c) { return c->column.momentum_budget().inertia; }
int rc_state_size(const rc_column *c) { return static_cast<int>(c->column.pack_state().size()); }
void rc_pack_state(const rc_column *c, double *out) { copy_out(c->column.pack_state(), out); }

int rc_unpack_state(rc_column *c, int n, const double *state, char *err, int errlen) {
  try {
    c->column.unpack_state(std::vector<double>(state, state + n));
    return 0;
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return 1;
  }
}

// ---- Turbulent fluctuations seen by the grains (rans_column_fluct.h) -------------------

struct rc_fluct {
  rans_column::FluctProfile profile;
};

namespace {
rans_column::FluctParams to_fluct_params(const double *p) {
  rans_column::FluctParams q;
  const std::vector<rans_column::FluctParam> &table = rans_column::fluct_params();
  for (size_t i = 0; i < table.size(); ++i) q.*(table[i].member) = p[i];
  return q;
}
}  // namespace

int rc_fluct_param_count(void) { return static_cast<int>(rans_column::fluct_params().size()); }
const char *rc_fluct_param_name(int i) { return rans_column::fluct_params()[i].name; }
const char *rc_fluct_param_doc(int i) { return rans_column::fluct_params()[i].doc; }
void rc_fluct_default_params(double *p) {
  for (const rans_column::FluctParam &q : rans_column::fluct_params()) *p++ = q.value;
}

void rc_philox4x64(const unsigned long long *key, const unsigned long long *ctr, unsigned long long *out) {
  const uint64_t k[2] = {key[0], key[1]}, c[4] = {ctr[0], ctr[1], ctr[2], ctr[3]};
  uint64_t w[4];
  rans_column::fluct::philox4x64(k, c, w);
  for (int j = 0; j < 4; ++j) out[j] = w[j];
}

void rc_normal_quantile(int n, const unsigned long long *words, double *out) {
  for (int j = 0; j < n; ++j) out[j] = rans_column::fluct::normal_quantile(words[j]);
}

void rc_fluct_normals(unsigned long long seed, int n, const unsigned long long *tag, const unsigned long long *index,
                      int stream, double *out) {
  const auto s = stream ? rans_column::fluct::Stream::initial : rans_column::fluct::Stream::update;
  for (int j = 0; j < n; ++j) rans_column::fluct::normals(seed, tag[j], index[j], s, out + 4 * j);
}

rc_fluct *rc_fluct_create(const double *fp, const rc_column *c, char *err, int errlen) {
  try {
    return new rc_fluct{rans_column::FluctProfile(to_fluct_params(fp), c->column)};
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return nullptr;
  }
}

rc_fluct *rc_fluct_create_nodes(const double *fp, int n, const double *z, const double *ut, const double *dudz,
                                char *err, int errlen) {
  try {
    const std::vector<double> zv(z, z + n), utv(ut, ut + n), dudzv(dudz, dudz + n);
    return new rc_fluct{rans_column::FluctProfile(to_fluct_params(fp), zv, utv, dudzv)};
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return nullptr;
  }
}

void rc_fluct_destroy(rc_fluct *f) { delete f; }
int rc_fluct_nodes(const rc_fluct *f) { return f->profile.grid().nodes(); }

void rc_fluct_node_data(const rc_fluct *f, double *ut, double *rate) {
  copy_out(f->profile.ut(), ut);
  copy_out(f->profile.rate(), rate);
}

void rc_fluct_local(const rc_fluct *f, int n, const double *z, double *sigma, double *corr, double *dsigma_dz,
                    double *rate) {
  for (int j = 0; j < n; ++j) {
    const rans_column::FluctLocal q = f->profile.local(z[j]);
    double s[3], c;
    f->profile.sigmas(q, s, c);
    if (sigma)
      for (int i = 0; i < 3; ++i) sigma[3 * j + i] = s[i];
    if (corr) corr[j] = c;
    if (dsigma_dz) dsigma_dz[j] = q.dsigma_dz;
    if (rate) rate[j] = q.rate;
  }
}

int rc_fluct_advance(const rc_fluct *f, int n, const double *z, double dt, unsigned long long seed,
                     const unsigned long long *tag, const unsigned long long *index, const double *eta_in,
                     double *eta_out, double *v, char *err, int errlen) {
  if (!(dt > 0.0) || !std::isfinite(dt)) {
    const std::string msg =
        "dt = " + rans_column::format_number(dt) + " is out of range: the fluctuations' step must be > 0 and finite";
    set_error(err, errlen, msg.c_str());
    return 1;
  }
  for (int j = 0; j < n; ++j)
    f->profile.advance(z[j], dt, seed, tag[j], index[j], eta_in + 3 * j, eta_out + 3 * j, v + 3 * j);
  return 0;
}

void rc_fluct_initial(unsigned long long seed, int n, const unsigned long long *tag, const unsigned long long *index,
                      double *eta) {
  for (int j = 0; j < n; ++j) rans_column::FluctProfile::initial_state(seed, tag[j], index[j], eta + 3 * j);
}

// ---- unsteady forcing (rans_column_forcing.h) ----------------------------------------

int rc_set_ustar(rc_column *c, double ustar, char *err, int errlen) {
  try {
    c->column.set_ustar(ustar);
    return 0;
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return 1;
  }
}

int rc_forcing_ustar(int kind, int nvalues, const double *values, double ustar_keyword, int n, const double *t,
                     double *out, char *err, int errlen) {
  try {
    rans_column::Forcing f;
    if (kind == 1) {
      if (nvalues < 2 || nvalues % 2) throw std::invalid_argument("schedule: table needs N >= 1 points (t u_*)");
      std::vector<double> tt, uu;
      for (int j = 0; j < nvalues; j += 2) {
        tt.push_back(values[j]);
        uu.push_back(values[j + 1]);
      }
      f = rans_column::Forcing::table(tt, uu);
    } else if (kind == 2) {
      if (nvalues != 3) throw std::invalid_argument("schedule: periodic needs PERIOD AMPLITUDE PHASE");
      f = rans_column::Forcing::periodic(values[0], values[1], values[2]);
    } else if (kind != 0) {
      throw std::invalid_argument("schedule: kind " + std::to_string(kind) + " is not 0, 1 or 2");
    }
    for (int j = 0; j < n; ++j) out[j] = f.ustar(t[j], ustar_keyword);
    return 0;
  } catch (const std::exception &e) {
    set_error(err, errlen, e.what());
    return 1;
  }
}

}  // extern "C"
