/* Turbulent velocity fluctuations seen by the grains: see rans_column_fluct.h. */
#include "rans_column_fluct.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace rans_column {

namespace {

std::string number(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

}  // namespace

const std::vector<FluctParam> &fluct_params() {
  static const std::vector<FluctParam> table = {
#define RANS_COLUMN_FLUCT_ENTRY(name, value, lo, lo_ok, doc) {#name, &FluctParams::name, value, lo, lo_ok, doc},
      RANS_COLUMN_FLUCT_PARAMS(RANS_COLUMN_FLUCT_ENTRY)
#undef RANS_COLUMN_FLUCT_ENTRY
  };
  return table;
}

void validate(const FluctParams &p) {
  for (const FluctParam &q : fluct_params()) {
    const double v = p.*q.member;
    if (!(std::isfinite(v) && (q.lower_allowed ? v >= q.lower : v > q.lower)))
      throw std::invalid_argument(std::string(q.name) + " = " + number(v) + " is out of range: must be " +
                                  (q.lower_allowed ? ">= " : "> ") + number(q.lower));
  }
  if (!(p.sigma_x * p.sigma_z >= 1.0))
    throw std::invalid_argument("sigma_x sigma_z = " + number(p.sigma_x) + " x " + number(p.sigma_z) + " = " +
                                number(p.sigma_x * p.sigma_z) +
                                " is out of range: must be >= 1, or no correlation of u' and w' gives Eq. 19's "
                                "shear stress");
}

namespace fluct {

namespace {

// The high and low words of the 128-bit product a b.
inline void mulhilo(uint64_t a, uint64_t b, uint64_t &hi, uint64_t &lo) {
#if defined(__SIZEOF_INT128__)
  const unsigned __int128 prod = static_cast<unsigned __int128>(a) * b;
  lo = static_cast<uint64_t>(prod);
  hi = static_cast<uint64_t>(prod >> 64);
#else
  const uint64_t a0 = a & 0xffffffffu, a1 = a >> 32, b0 = b & 0xffffffffu, b1 = b >> 32;
  const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
  const uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
  lo = (mid << 32) | (p00 & 0xffffffffu);
  hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
#endif
}

// Philox4x64's multipliers and Weyl key increments (Salmon et al. 2011, Table 2)
constexpr uint64_t kM0 = 0xD2E7470EE14C6C93ull, kM1 = 0xCA5A826395121157ull;
constexpr uint64_t kW0 = 0x9E3779B97F4A7C15ull, kW1 = 0xBB67AE8584CAA73Bull;
constexpr int kRounds = 10;
// 2^-53: a 53-bit integer + 1 times this is a uniform in (0, 1], never 0 (log in Box-Muller)
constexpr double kTwoM53 = 1.0 / 9007199254740992.0;
constexpr double kTwoPi = 6.283185307179586476925286766559;

}  // namespace

void philox4x64(const uint64_t key[2], const uint64_t ctr[4], uint64_t out[4]) {
  uint64_t c0 = ctr[0], c1 = ctr[1], c2 = ctr[2], c3 = ctr[3], k0 = key[0], k1 = key[1];
  for (int r = 0; r < kRounds; ++r) {
    if (r > 0) {
      k0 += kW0;
      k1 += kW1;
    }
    uint64_t hi0, lo0, hi1, lo1;
    mulhilo(kM0, c0, hi0, lo0);
    mulhilo(kM1, c2, hi1, lo1);
    c0 = hi1 ^ c1 ^ k0;
    c1 = lo1;
    c2 = hi0 ^ c3 ^ k1;
    c3 = lo0;
  }
  out[0] = c0;
  out[1] = c1;
  out[2] = c2;
  out[3] = c3;
}

void normals(uint64_t seed, uint64_t tag, uint64_t index, Stream stream, double out[4]) {
  const uint64_t key[2] = {seed, 0}, ctr[4] = {index, tag, static_cast<uint64_t>(stream), 0};
  uint64_t w[4];
  philox4x64(key, ctr, w);
  for (int j = 0; j < 4; j += 2) {
    const double u1 = static_cast<double>((w[j] >> 11) + 1) * kTwoM53;
    const double u2 = static_cast<double>((w[j + 1] >> 11) + 1) * kTwoM53;
    const double radius = std::sqrt(-2.0 * std::log(u1)), angle = kTwoPi * u2;
    out[j] = radius * std::cos(angle);
    out[j + 1] = radius * std::sin(angle);
  }
}

}  // namespace fluct

FluctProfile::FluctProfile(const FluctParams &p, const std::vector<double> &z, const std::vector<double> &ut,
                           const std::vector<double> &dudz)
    : p_(p), g_(z), ut_(ut), rate_(dudz.size()) {
  validate(p_);
  if (ut.size() != z.size() || dudz.size() != z.size())
    throw std::invalid_argument("fluctuation profile: u_t and du/dz need one value per node (" +
                                std::to_string(z.size()) + ")");
  const double c = p_.schmidt * p_.sigma_z * p_.sigma_z;
  for (size_t i = 0; i < z.size(); ++i) {
    if (!std::isfinite(ut[i]) || !std::isfinite(dudz[i]))
      throw std::invalid_argument("fluctuation profile: non-finite u_t or du/dz at z = " + number(z[i]));
    rate_[i] = c * std::fabs(dudz[i]);  // 1/T_L = Sc C_z^2 |du/dz|
  }
}

namespace {
std::vector<double> node_ut(const Column &column) {
  std::vector<double> ut(column.ell().size());
  for (size_t i = 0; i < ut.size(); ++i) ut[i] = column.ell()[i] * column.dudz()[i];  // Eq. 19's l du/dz
  return ut;
}
}  // namespace

FluctProfile::FluctProfile(const FluctParams &p, const Column &column)
    : FluctProfile(p, column.grid().nodes_z(), node_ut(column), column.dudz()) {}

FluctLocal FluctProfile::local(double zz) const {
  FluctLocal q;
  if (!(zz > g_.zlo())) {  // in the bed below the column: no turbulence, the state relaxes as at zlo
    q.rate = rate_.front();
    return q;
  }
  if (zz >= g_.zhi()) {
    q.ut = ut_.back();
    q.rate = rate_.back();
    return q;
  }
  const int k = g_.locate(zz);
  const double h = g_.h(k), t = (zz - g_.z(k)) / h;
  const double slope = (ut_[k + 1] - ut_[k]) / h;
  q.ut = ut_[k] + t * (ut_[k + 1] - ut_[k]);
  q.dsigma_dz = p_.sigma_z * (q.ut >= 0.0 ? slope : -slope);  // of sigma_z = C_z |u_t|
  q.rate = rate_[k] + t * (rate_[k + 1] - rate_[k]);
  return q;
}

void FluctProfile::sigmas(const FluctLocal &q, double sigma[3], double &corr) const {
  const double a = std::fabs(q.ut);
  sigma[0] = p_.sigma_x * a;
  sigma[1] = p_.sigma_y * a;
  sigma[2] = p_.sigma_z * a;
  corr = (q.ut >= 0.0 ? -1.0 : 1.0) / (p_.sigma_x * p_.sigma_z);  // <u'w'> = -u_t |u_t| (Eq. 19)
}

void FluctProfile::velocity(const FluctLocal &q, const double eta[3], double v[3]) const {
  double sigma[3], corr;
  sigmas(q, sigma, corr);
  v[0] = sigma[0] * (corr * eta[2] + std::sqrt(1.0 - corr * corr) * eta[0]);
  v[1] = sigma[1] * eta[1];
  v[2] = sigma[2] * eta[2];
}

void FluctProfile::update(const FluctLocal &q, double dt, const double xi[3], const double in[3], double out[3]) {
  const double x = q.rate * dt;
  const double a = std::exp(-x), noise = std::sqrt(-std::expm1(-2.0 * x));
  const double g = q.rate > 0.0 ? -std::expm1(-x) / q.rate : dt;  // T_L (1 - a), -> dt as 1/T_L -> 0
  out[0] = a * in[0] + noise * xi[0];
  out[1] = a * in[1] + noise * xi[1];
  out[2] = a * in[2] + g * q.dsigma_dz + noise * xi[2];
}

void FluctProfile::advance(double zc, double dt, uint64_t seed, uint64_t tag, uint64_t index, const double eta_in[3],
                           double eta_out[3], double v[3]) const {
  double xi[4];
  fluct::normals(seed, tag, index, fluct::Stream::update, xi);
  const FluctLocal q = local(zc);
  update(q, dt, xi, eta_in, eta_out);
  velocity(q, eta_out, v);
}

void FluctProfile::initial_state(uint64_t seed, uint64_t tag, uint64_t index, double eta[3]) {
  double xi[4];
  fluct::normals(seed, tag, index, fluct::Stream::initial, xi);
  eta[0] = xi[0];
  eta[1] = xi[1];
  eta[2] = xi[2];
}

}  // namespace rans_column
