/* The frames' conv forward (dpm/pam/frames.py, FramesConv): y = a^T @ w^T in fp32, stored in
 * bf16, one pass, for the first layer's 1-2 channel frames under bf16 autocast.
 *
 * a: the tap-major patches [K, m] (K = taps + the bias' row of ones), wt: the weight [K, cout]
 * (w transposed, bias as its last row), y: the rows [m, cout]. Each output is the K-long dot
 * product summed tap by tap from 0 with one fused multiply-add a tap: the order in which MKL's
 * sgemm sums a reduction this short (measured: the same bits as torch.mm for K = 26 and 51), so
 * the result is the GEMM's and the cast's, without the fp32 output going to memory and back.
 * Rounded to bf16 to nearest even, as torch's cast (and gates.c's f32_to_bf16).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>
#ifdef __AVX512F__
#include <immintrin.h>
#endif

typedef uint16_t bf16;

static inline bf16 round_bf16(float f) {
    uint32_t u;
    memcpy(&u, &f, 4);
    if ((u & 0x7fffffffu) > 0x7f800000u) return (bf16)((u >> 16) | 0x40u);
    u += 0x7fffu + ((u >> 16) & 1u);
    return (bf16)(u >> 16);
}

/* one output row, any cout: the scalar form (and the tail of the vector one) */
static void row_scalar(long m, long K, long cout, const float *a, long r, const float *wt,
                       bf16 *y) {
    for (long o = 0; o < cout; o++) {
        float acc = 0.0f;
        for (long k = 0; k < K; k++) acc = fmaf(a[k * m + r], wt[k * cout + o], acc);
        y[r * cout + o] = round_bf16(acc);
    }
}

#ifdef __AVX512F__
static inline __m256i round_bf16_x16(__m512 v) {
    __m512i u = _mm512_castps_si512(v);
    __m512i odd = _mm512_and_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(1));
    __m512i up = _mm512_add_epi32(u, _mm512_add_epi32(odd, _mm512_set1_epi32(0x7fff)));
    __m512i mag = _mm512_and_si512(u, _mm512_set1_epi32(0x7fffffff));
    __mmask16 nan = _mm512_cmpgt_epu32_mask(mag, _mm512_set1_epi32(0x7f800000));
    __m512i quiet = _mm512_or_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(0x40));
    __m512i res = _mm512_mask_mov_epi32(_mm512_srli_epi32(up, 16), nan, quiet);
    return _mm512_cvtepi32_epi16(res);
}

/* R rows (r..r+R-1) x NB blocks of 16 outputs (o0..): R*NB accumulators in registers */
#define ROWS_BLOCKS(R, NB)                                                                    \
    static void rows##R##_blocks##NB(long m, long K, long cout, const float *a, long r,      \
                                     const float *wt, long o0, bf16 *y) {                    \
        __m512 acc[R][NB];                                                                    \
        for (int i = 0; i < R; i++)                                                           \
            for (int j = 0; j < NB; j++) acc[i][j] = _mm512_setzero_ps();                     \
        for (long k = 0; k < K; k++) {                                                        \
            __m512 w[NB];                                                                     \
            for (int j = 0; j < NB; j++) w[j] = _mm512_loadu_ps(wt + k * cout + o0 + 16 * j); \
            for (int i = 0; i < R; i++) {                                                     \
                __m512 p = _mm512_set1_ps(a[k * m + r + i]);                                  \
                for (int j = 0; j < NB; j++) acc[i][j] = _mm512_fmadd_ps(p, w[j], acc[i][j]); \
            }                                                                                 \
        }                                                                                     \
        for (int i = 0; i < R; i++)                                                           \
            for (int j = 0; j < NB; j++)                                                      \
                _mm256_storeu_si256((__m256i *)(y + (r + i) * cout + o0 + 16 * j),            \
                                    round_bf16_x16(acc[i][j]));                               \
    }
ROWS_BLOCKS(4, 1)
ROWS_BLOCKS(4, 2)
ROWS_BLOCKS(4, 3)
ROWS_BLOCKS(4, 4)
ROWS_BLOCKS(1, 1)
ROWS_BLOCKS(1, 2)
ROWS_BLOCKS(1, 3)
ROWS_BLOCKS(1, 4)

typedef void (*block_fn)(long, long, long, const float *, long, const float *, long, bf16 *);
static const block_fn ROWS4[5] = {0, rows4_blocks1, rows4_blocks2, rows4_blocks3, rows4_blocks4};
static const block_fn ROWS1[5] = {0, rows1_blocks1, rows1_blocks2, rows1_blocks3, rows1_blocks4};
#endif

void frames_forward_bf16(long m, long K, long cout, const float *a, const float *wt, bf16 *y) {
#ifdef __AVX512F__
    if (cout % 16 == 0) {
        for (long o0 = 0; o0 < cout; o0 += 64) {  /* up to 4 blocks of 16 outputs at a time */
            long nb = (cout - o0) / 16 < 4 ? (cout - o0) / 16 : 4;
            long r = 0;
            for (; r + 4 <= m; r += 4) ROWS4[nb](m, K, cout, a, r, wt, o0, y);
            for (; r < m; r++) ROWS1[nb](m, K, cout, a, r, wt, o0, y);
        }
        return;
    }
#endif
    for (long r = 0; r < m; r++) row_scalar(m, K, cout, a, r, wt, y);
}
