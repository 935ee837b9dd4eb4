/* Turbulent velocity fluctuations seen by the grains: see rans_column_fluct.h. */
#include "rans_column_fluct.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rans_column {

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
      throw std::invalid_argument(std::string(q.name) + " = " + format_number(v) + " is out of range: must be " +
                                  (q.lower_allowed ? ">= " : "> ") + format_number(q.lower));
  }
  if (!(p.sigma_x * p.sigma_z >= 1.0))
    throw std::invalid_argument("sigma_x sigma_z = " + format_number(p.sigma_x) + " x " + format_number(p.sigma_z) +
                                " = " + format_number(p.sigma_x * p.sigma_z) +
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
// 2^-52: a 52-bit integer k gives the uniform (k + 1/2) 2^-52 in (0, 1), exactly, symmetric
// about 1/2, with 1 - p exact too
constexpr double kTwoM52 = 1.0 / 4503599627370496.0;

template <int N>
inline double horner(const double (&c)[N], double x) {
  double v = c[N - 1];
  for (int i = N - 2; i >= 0; --i) v = v * x + c[i];
  return v;
}

}  // namespace

// Wichura's AS 241 (PPND16): no rejection (a fixed number of words per draw) and no
// trigonometric function.
double normal_quantile(uint64_t word) {
  static constexpr double a[8] = {3.3871328727963666080e0, 1.3314166789178437745e+2, 1.9715909503065514427e+3,
                                  1.3731693765509461125e+4, 4.5921953931549871457e+4, 6.7265770927008700853e+4,
                                  3.3430575583588128105e+4, 2.5090809287301226727e+3};
  static constexpr double b[8] = {1.0, 4.2313330701600911252e+1, 6.8718700749205790830e+2,
                                  5.3941960214247511077e+3, 2.1213794301586595867e+4, 3.9307895800092710610e+4,
                                  2.8729085735721942674e+4, 5.2264952788528545610e+3};
  static constexpr double c[8] = {1.42343711074968357734e0, 4.63033784615654529590e0, 5.76949722146069140550e0,
                                  3.64784832476320460504e0, 1.27045825245236838258e0, 2.41780725177450611770e-1,
                                  2.27238449892691845833e-2, 7.74545014278341407640e-4};
  static constexpr double d[8] = {1.0, 2.05319162663775882187e0, 1.67638483018380384940e0,
                                  6.89767334985100004550e-1, 1.48103976427480074590e-1, 1.51986665636164571966e-2,
                                  5.47593808499534494600e-4, 1.05075007164441684324e-9};
  static constexpr double e[8] = {6.65790464350110377720e0, 5.46378491116411436990e0, 1.78482653991729133580e0,
                                  2.96560571828504891230e-1, 2.65321895265761230930e-2, 1.24266094738807843860e-3,
                                  2.71155556874348757815e-5, 2.01033439929228813265e-7};
  static constexpr double f[8] = {1.0, 5.99832206555887937690e-1, 1.36929880922735805310e-1,
                                  1.48753612908506148525e-2, 7.86869131145613259100e-4, 1.84631831751005468180e-5,
                                  1.42151175831644588870e-7, 2.04426310338993978564e-15};
  const double p = (static_cast<double>(word >> 12) + 0.5) * kTwoM52, q = p - 0.5;
  if (std::fabs(q) <= 0.425) {
    const double r = 0.180625 - q * q;
    return q * horner(a, r) / horner(b, r);
  }
  const double r = std::sqrt(-std::log(q < 0.0 ? p : 1.0 - p));
  const double x = r <= 5.0 ? horner(c, r - 1.6) / horner(d, r - 1.6) : horner(e, r - 5.0) / horner(f, r - 5.0);
  return q < 0.0 ? -x : x;
}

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

namespace {
// The first n (<= 4) of normals(seed, tag, index, stream): a grain's update needs three.
inline void draw(uint64_t seed, uint64_t tag, uint64_t index, Stream stream, double *out, int n) {
  const uint64_t key[2] = {seed, 0}, ctr[4] = {index, tag, static_cast<uint64_t>(stream), 0};
  uint64_t w[4];
  philox4x64(key, ctr, w);
  for (int j = 0; j < n; ++j) out[j] = normal_quantile(w[j]);
}
}  // namespace

void normals(uint64_t seed, uint64_t tag, uint64_t index, Stream stream, double out[4]) {
  draw(seed, tag, index, stream, out, 4);
}

}  // namespace fluct

FluctProfile::FluctProfile(const FluctParams &p, const std::vector<double> &z, const std::vector<double> &ut,
                           const std::vector<double> &dudz)
    : p_(p), g_(z), ut_(ut), rate_(dudz.size()) {
  validate(p_);
  corr_ = 1.0 / (p_.sigma_x * p_.sigma_z);
  uncorr_ = std::sqrt(1.0 - corr_ * corr_);
  if (ut.size() != z.size() || dudz.size() != z.size())
    throw std::invalid_argument("fluctuation profile: u_t and du/dz need one value per node (" +
                                std::to_string(z.size()) + ")");
  const double c = p_.schmidt * p_.sigma_z * p_.sigma_z;
  for (size_t i = 0; i < z.size(); ++i) {
    if (!std::isfinite(ut[i]) || !std::isfinite(dudz[i]))
      throw std::invalid_argument("fluctuation profile: non-finite u_t or du/dz at z = " + format_number(z[i]));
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
  corr = q.ut >= 0.0 ? -corr_ : corr_;  // <u'w'> = -u_t |u_t| (Eq. 19)
}

void FluctProfile::velocity(const FluctLocal &q, const double eta[3], double v[3]) const {
  double sigma[3], corr;
  sigmas(q, sigma, corr);
  v[0] = sigma[0] * (corr * eta[2] + uncorr_ * eta[0]);
  v[1] = sigma[1] * eta[1];
  v[2] = sigma[2] * eta[2];
}

void FluctProfile::update(const FluctLocal &q, double dt, const double xi[3], const double in[3], double out[3]) {
  const double m = -std::expm1(-q.rate * dt);  // 1 - a, a = exp(-dt/T_L)
  const double a = 1.0 - m, noise = std::sqrt(m * (2.0 - m));  // sqrt(1 - a^2)
  const double g = q.rate > 0.0 ? m / q.rate : dt;            // T_L (1 - a), -> dt as 1/T_L -> 0
  out[0] = a * in[0] + noise * xi[0];
  out[1] = a * in[1] + noise * xi[1];
  out[2] = a * in[2] + g * q.dsigma_dz + noise * xi[2];
}

void FluctProfile::advance(double zc, double dt, uint64_t seed, uint64_t tag, uint64_t index, const double eta_in[3],
                           double eta_out[3], double v[3]) const {
  double xi[3];
  fluct::draw(seed, tag, index, fluct::Stream::update, xi, 3);
  const FluctLocal q = local(zc);
  update(q, dt, xi, eta_in, eta_out);
  velocity(q, eta_out, v);
}

void FluctProfile::initial_state(uint64_t seed, uint64_t tag, uint64_t index, double eta[3]) {
  fluct::draw(seed, tag, index, fluct::Stream::initial, eta, 3);
}

}  // namespace rans_column
