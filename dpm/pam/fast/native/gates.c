/* Fused gate arithmetic of the ConvLSTM (thesis Eq. 3.6) and ConvGRU (Eq. 3.7) cells, forward
 * and backward, for dpm/pam/fused.py (which builds this file with the system C compiler and calls
 * it through ctypes; see there for why).
 *
 * Layout: a channels_last [B, G*C, H, W] conv output is, in memory, a row-major [M, G*C] matrix,
 * M = B*H*W, gate g of row m at m*stride + g*C. Gate inputs (conv outputs) and the H handed to the
 * next conv are "T": fp32 or bf16 (suffix _f32 / _bf16); everything carried or saved (C_t, the
 * GRU's H_t, gate activations) is fp32. All arithmetic is fp32, element by element (no
 * reductions), so results do not depend on the loop order.
 */
#include <math.h>

#include "bf16.h"

/* the clamp keeps expf finite (built with -ffast-math); sigmoid(+-80) is 0 / 1 in fp32 anyway */
static inline float sigmoid(float x) {
    x = fminf(fmaxf(x, -80.0f), 80.0f);
    return 1.0f / (1.0f + expf(-x));
}

#define LOAD_f32(p, i) ((p)[i])
#define STORE_f32(v) (v)
#define LOAD_bf16(p, i) bf16_to_f32((p)[i])
#define STORE_bf16(v) f32_to_bf16(v)

#define DEFINE_GATES(S, T)                                                                       \
    /* Eq. 3.6: I, J, F, O = gx + gh; C = F*C_prev + I*J; H = O*tanh(C). gh, c_prev may be     \
     * NULL (H_0 = C_0 = 0); act = (I, J, F, O, tanh C) [m, 5c], or NULL when not training */  \
    void lstm_forward_##S(long m, long c, const T *gx, long sx, const T *gh, long sh,            \
                          const float *c_prev, float *c_new, T *h, float *act) {                 \
        for (long r = 0; r < m; r++) {                                                           \
            const T *x = gx + r * sx, *y = gh ? gh + r * sh : 0;                                 \
            float *cn = c_new + r * c, *a = act ? act + r * 5 * c : 0;                           \
            const float *cp = c_prev ? c_prev + r * c : 0;                                       \
            T *hr = h + r * c;                                                                   \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float pi = LOAD_##S(x, k), pj = LOAD_##S(x, c + k);                              \
                float pf = LOAD_##S(x, 2 * c + k), po = LOAD_##S(x, 3 * c + k);                  \
                if (y) {                                                                         \
                    pi += LOAD_##S(y, k);                                                        \
                    pj += LOAD_##S(y, c + k);                                                    \
                    pf += LOAD_##S(y, 2 * c + k);                                                \
                    po += LOAD_##S(y, 3 * c + k);                                                \
                }                                                                                \
                float i = sigmoid(pi), j = tanhf(pj), f = sigmoid(pf), o = sigmoid(po);          \
                float cv = i * j;                                                                \
                if (cp) cv += f * cp[k];                                                         \
                float tc = tanhf(cv);                                                            \
                cn[k] = cv;                                                                      \
                hr[k] = STORE_##S(o * tc);                                                       \
                if (a) {                                                                         \
                    a[k] = i;                                                                    \
                    a[c + k] = j;                                                                \
                    a[2 * c + k] = f;                                                            \
                    a[3 * c + k] = o;                                                            \
                    a[4 * c + k] = tc;                                                           \
                }                                                                                \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    /* gradient of the pre-activations (one [m, 4c] block, rows dsx apart) and of C_prev */      \
    void lstm_backward_##S(long m, long c, const float *act, const float *c_prev, const T *dh,   \
                           const float *dc, T *dpre, long dsx, float *dc_prev) {                 \
        for (long r = 0; r < m; r++) {                                                           \
            const float *a = act + r * 5 * c, *dcr = dc + r * c;                                 \
            const float *cp = c_prev ? c_prev + r * c : 0;                                       \
            const T *dhr = dh + r * c;                                                           \
            T *d = dpre + r * dsx;                                                               \
            float *dcp = dc_prev ? dc_prev + r * c : 0;                                          \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float i = a[k], j = a[c + k], f = a[2 * c + k], o = a[3 * c + k];                \
                float tc = a[4 * c + k], g = LOAD_##S(dhr, k);                                   \
                float dct = dcr[k] + g * o * (1.0f - tc * tc);                                   \
                float df = cp ? dct * cp[k] : 0.0f;                                              \
                d[k] = STORE_##S(dct * j * i * (1.0f - i));                                      \
                d[c + k] = STORE_##S(dct * i * (1.0f - j * j));                                  \
                d[2 * c + k] = STORE_##S(df * f * (1.0f - f));                                   \
                d[3 * c + k] = STORE_##S(g * tc * o * (1.0f - o));                               \
                if (dcp) dcp[k] = dct * f;                                                       \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    /* Eq. 3.7 with H_prev = 0: H = Z * tanh(W_x*X + b) (the hidden convs add 0).                \
     * gx holds [Z, R, candidate]; act = (Z, tanh) [m, 2c] or NULL */                            \
    void gru_first_forward_##S(long m, long c, const T *gx, long sx, float *h, T *h_low,         \
                               float *act) {                                                     \
        for (long r = 0; r < m; r++) {                                                           \
            const T *x = gx + r * sx;                                                            \
            float *hr = h + r * c, *a = act ? act + r * 2 * c : 0;                               \
            T *hl = h_low + r * c;                                                               \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float z = sigmoid(LOAD_##S(x, k)), n = tanhf(LOAD_##S(x, 2 * c + k));            \
                hr[k] = z * n;                                                                   \
                hl[k] = STORE_##S(z * n);                                                        \
                if (a) {                                                                         \
                    a[k] = z;                                                                    \
                    a[c + k] = n;                                                                \
                }                                                                                \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    /* dh: gradient of H (fp32) + of its low-precision copy; dpre [m, 3c], R's part 0 */         \
    void gru_first_backward_##S(long m, long c, const float *act, const float *dh,               \
                                const T *dh_low, T *dpre, long dsx) {                            \
        for (long r = 0; r < m; r++) {                                                           \
            const float *a = act + r * 2 * c, *g = dh + r * c;                                   \
            const T *gl = dh_low + r * c;                                                        \
            T *d = dpre + r * dsx;                                                               \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float z = a[k], n = a[c + k], gt = g[k] + LOAD_##S(gl, k);                       \
                d[k] = STORE_##S(gt * n * z * (1.0f - z));                                       \
                d[c + k] = STORE_##S(0.0f);                                                      \
                d[2 * c + k] = STORE_##S(gt * z * (1.0f - n * n));                               \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    /* Eq. 3.7 gates: Z, R = sigmoid(W_x*X + W_h*H + b) from gx's first 2c columns + gh [m, 2c]; \
     * returns Z (fp32) and R*H (T, the input of W_h's conv); r_out = R, or NULL */              \
    void gru_reset_forward_##S(long m, long c, const T *gx, long sx, const T *gh,                \
                               const float *h, float *z, T *rh, float *r_out) {                  \
        for (long r = 0; r < m; r++) {                                                           \
            const T *x = gx + r * sx, *y = gh + r * 2 * c;                                       \
            const float *hr = h + r * c;                                                         \
            float *zr = z + r * c, *ro = r_out ? r_out + r * c : 0;                              \
            T *rhr = rh + r * c;                                                                 \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float zv = sigmoid(LOAD_##S(x, k) + LOAD_##S(y, k));                             \
                float rv = sigmoid(LOAD_##S(x, c + k) + LOAD_##S(y, c + k));                     \
                zr[k] = zv;                                                                      \
                rhr[k] = STORE_##S(rv * hr[k]);                                                  \
                if (ro) ro[k] = rv;                                                              \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    /* -> dpre [m, 2c] (rows dsx apart, Z's and R's pre-activations), dgh [m, 2c] (the same,    \
     * contiguous, for W_h's conv) and dh_out = the gradient of H through R*H, plus dh_blend     \
     * (the gradient through the blend's (1-Z)*H, or NULL) added after rounding, in its own     \
     * pass: the sum autograd would form, to the bit (no multiply-add contraction) */           \
    void gru_reset_backward_##S(long m, long c, const float *z, const float *r_act,              \
                                const float *h, const float *dz, const T *drh, T *dpre,          \
                                long dsx, T *dgh, float *dh_out, const float *dh_blend) {        \
        for (long r = 0; r < m; r++) {                                                           \
            const float *zr = z + r * c, *rr = r_act + r * c, *hr = h + r * c;                   \
            const float *dzr = dz + r * c;                                                       \
            const T *g = drh + r * c;                                                            \
            T *d = dpre + r * dsx, *e = dgh + r * 2 * c;                                         \
            float *dho = dh_out + r * c;                                                         \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float zv = zr[k], rv = rr[k], gv = LOAD_##S(g, k);                               \
                T pz = STORE_##S(dzr[k] * zv * (1.0f - zv));                                     \
                T pr = STORE_##S(gv * hr[k] * rv * (1.0f - rv));                                 \
                d[k] = pz;                                                                       \
                d[c + k] = pr;                                                                   \
                e[k] = pz;                                                                       \
                e[c + k] = pr;                                                                   \
                dho[k] = gv * rv;                                                                \
            }                                                                                    \
            if (dh_blend) {                                                                      \
                const float *bl = dh_blend + r * c;                                              \
                _Pragma("omp simd") for (long k = 0; k < c; k++) dho[k] = bl[k] + dho[k];        \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    /* Eq. 3.7: H~ = tanh(gx_n + gh_n), H_t = H + Z*(H~ - H) = (1-Z)*H + Z*H~ (fp32, and its    \
     * T copy for the next conv); n_out = H~, or NULL. gx points at the candidate's columns */   \
    void gru_blend_forward_##S(long m, long c, const T *gx, long sx, const T *gh,                \
                               const float *z, const float *h, float *h_new, T *h_low,           \
                               float *n_out) {                                                   \
        for (long r = 0; r < m; r++) {                                                           \
            const T *x = gx + r * sx, *y = gh + r * c;                                           \
            const float *zr = z + r * c, *hr = h + r * c;                                        \
            float *hn = h_new + r * c, *no = n_out ? n_out + r * c : 0;                          \
            T *hl = h_low + r * c;                                                               \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float n = tanhf(LOAD_##S(x, k) + LOAD_##S(y, k));                                \
                float v = hr[k] + zr[k] * (n - hr[k]);                                           \
                hn[k] = v;                                                                       \
                hl[k] = STORE_##S(v);                                                            \
                if (no) no[k] = n;                                                               \
            }                                                                                    \
        }                                                                                        \
    }                                                                                            \
    /* -> dpre (candidate column block, rows dsx apart), dgh [m, c] (the same, contiguous),     \
     * dz, and dh_out = the gradient of H through (1-Z)*H */                                     \
    void gru_blend_backward_##S(long m, long c, const float *n_act, const float *z,              \
                                const float *h, const float *dh, const T *dh_low, T *dpre,       \
                                long dsx, T *dgh, float *dz, float *dh_out) {                    \
        for (long r = 0; r < m; r++) {                                                           \
            const float *nr = n_act + r * c, *zr = z + r * c, *hr = h + r * c;                   \
            const float *g = dh + r * c;                                                         \
            const T *gl = dh_low + r * c;                                                        \
            T *d = dpre + r * dsx, *e = dgh + r * c;                                             \
            float *dzr = dz + r * c, *dho = dh_out + r * c;                                      \
            _Pragma("omp simd") for (long k = 0; k < c; k++) {                                   \
                float n = nr[k], zv = zr[k], gt = g[k] + LOAD_##S(gl, k);                        \
                T pn = STORE_##S(gt * zv * (1.0f - n * n));                                      \
                d[k] = pn;                                                                       \
                e[k] = pn;                                                                       \
                dzr[k] = gt * (n - hr[k]);                                                       \
                dho[k] = gt * (1.0f - zv);                                                       \
            }                                                                                    \
        }                                                                                        \
    }

DEFINE_GATES(f32, float)
DEFINE_GATES(bf16, bf16)
