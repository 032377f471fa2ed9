/* The frames' conv (dpm/pam/frames.py, FramesConv) for the first layer's 1-2 channel frames
 * under bf16 autocast: the forward straight from the padded frames into bf16 rows, and the
 * patches of a block of rows for the weight gradient's GEMM.
 *
 * xp: the zero-padded frames [n, cin, hp, wp] (fp32); output row r = (n, y, x) of the
 * [n*ho*wo, cout] rows; its taps, in the weight's (cin, ky, kx) order, are xp[n, c, s*y + ky,
 * s*x + kx], then a 1 for the bias when there is one (K taps in all). wt: the weight [K, cout]
 * (transposed, bias as its last row). Each output is the K-long dot product summed tap by tap
 * from 0 with one fused multiply-add a tap: the order in which MKL's sgemm sums a reduction
 * this short (measured: the same bits as torch.mm over the patches for K = 26 and 51), so the
 * forward gives the patches GEMM's and the cast's bits without either going to memory.
 * Rounded to bf16 to nearest even, as torch's cast (bf16.h; the vector form the same).
 */
#include <math.h>
#include <stdint.h>
#ifdef __AVX512F__
#include <immintrin.h>
#endif

#include "bf16.h"

/* the offset in xp of each pixel tap from its row's top-left pixel */
static void tap_offsets(long cin, long k, long hp, long wp, long *off) {
    for (long c = 0, t = 0; c < cin; c++)
        for (long ky = 0; ky < k; ky++)
            for (long kx = 0; kx < k; kx++) off[t++] = c * hp * wp + ky * wp + kx;
}

/* the top-left pixel of output row r in xp */
static inline long row_pixel(long r, long cin, long hp, long wp, long s, long ho, long wo) {
    long x = r % wo, y = (r / wo) % ho, n = r / (wo * ho);
    return n * cin * hp * wp + s * y * wp + s * x;
}

/* one output row, any cout: the portable form. The taps are the outer loop, so no loop is a
 * reduction that -ffast-math would let gcc reorder: each output's sum keeps the tap order */
static void row_scalar(const float *xp, const long *off, long taps, long bias, long pix,
                       long cout, const float *wt, bf16 *yr) {
    float acc[cout];
    for (long o = 0; o < cout; o++) acc[o] = 0.0f;
    for (long k = 0; k < taps + bias; k++) {
        float p = k < taps ? xp[pix + off[k]] : 1.0f;
        for (long o = 0; o < cout; o++) acc[o] = fmaf(p, wt[k * cout + o], acc[o]);
    }
    for (long o = 0; o < cout; o++) yr[o] = f32_to_bf16(acc[o]);
}

#ifdef __AVX512F__
static inline __m256i f32_to_bf16_x16(__m512 v) {
    __m512i u = _mm512_castps_si512(v);
    __m512i odd = _mm512_and_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(1));
    __m512i up = _mm512_add_epi32(u, _mm512_add_epi32(odd, _mm512_set1_epi32(0x7fff)));
    __m512i mag = _mm512_and_si512(u, _mm512_set1_epi32(0x7fffffff));
    __mmask16 nan = _mm512_cmpgt_epu32_mask(mag, _mm512_set1_epi32(0x7f800000));
    __m512i quiet = _mm512_or_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(0x40));
    __m512i res = _mm512_mask_mov_epi32(_mm512_srli_epi32(up, 16), nan, quiet);
    return _mm512_cvtepi32_epi16(res);
}

/* R consecutive rows of one image row (pixels pix, pix + s, ...) x NB blocks of 16 outputs
 * (from o0): R*NB accumulators in registers */
#define ROWS_BLOCKS(R, NB)                                                                    \
    static void rows##R##_blocks##NB(const float *xp, const long *off, long taps, long bias,  \
                                     long pix, long s, long cout, const float *wt, long o0,   \
                                     bf16 *yr) {                                              \
        __m512 acc[R][NB];                                                                    \
        for (int i = 0; i < R; i++)                                                           \
            for (int j = 0; j < NB; j++) acc[i][j] = _mm512_setzero_ps();                     \
        for (long k = 0; k < taps + bias; k++) {                                              \
            __m512 w[NB];                                                                     \
            for (int j = 0; j < NB; j++) w[j] = _mm512_loadu_ps(wt + k * cout + o0 + 16 * j); \
            for (int i = 0; i < R; i++) {                                                     \
                __m512 p = _mm512_set1_ps(k < taps ? xp[pix + i * s + off[k]] : 1.0f);        \
                for (int j = 0; j < NB; j++) acc[i][j] = _mm512_fmadd_ps(p, w[j], acc[i][j]); \
            }                                                                                 \
        }                                                                                     \
        for (int i = 0; i < R; i++)                                                           \
            for (int j = 0; j < NB; j++)                                                      \
                _mm256_storeu_si256((__m256i *)(yr + i * cout + o0 + 16 * j),                 \
                                    f32_to_bf16_x16(acc[i][j]));                               \
    }
ROWS_BLOCKS(4, 1)
ROWS_BLOCKS(4, 2)
ROWS_BLOCKS(4, 3)
ROWS_BLOCKS(4, 4)
ROWS_BLOCKS(1, 1)
ROWS_BLOCKS(1, 2)
ROWS_BLOCKS(1, 3)
ROWS_BLOCKS(1, 4)

typedef void (*block_fn)(const float *, const long *, long, long, long, long, long,
                         const float *, long, bf16 *);
static const block_fn ROWS4[5] = {0, rows4_blocks1, rows4_blocks2, rows4_blocks3, rows4_blocks4};
static const block_fn ROWS1[5] = {0, rows1_blocks1, rows1_blocks2, rows1_blocks3, rows1_blocks4};
#endif

/* y [n*ho*wo, cout] (bf16) = the kxk conv of xp with stride s */
void frames_forward_bf16(long n, long cin, long hp, long wp, long k, long s, long ho, long wo,
                         long bias, long cout, const float *xp, const float *wt, bf16 *y) {
    long taps = cin * k * k, off[taps];
    tap_offsets(cin, k, hp, wp, off);
    for (long row = 0; row < n * ho; row++) {  /* one image row of outputs: wo of them */
        long r0 = row * wo, pix0 = row_pixel(r0, cin, hp, wp, s, ho, wo);
#ifdef __AVX512F__
        if (cout % 16 == 0) {
            for (long o0 = 0; o0 < cout; o0 += 64) {  /* up to 4 blocks of 16 outputs */
                long nb = (cout - o0) / 16 < 4 ? (cout - o0) / 16 : 4, x = 0;
                for (; x + 4 <= wo; x += 4)
                    ROWS4[nb](xp, off, taps, bias, pix0 + s * x, s, cout, wt, o0,
                              y + (r0 + x) * cout);
                for (; x < wo; x++)
                    ROWS1[nb](xp, off, taps, bias, pix0 + s * x, s, cout, wt, o0,
                              y + (r0 + x) * cout);
            }
            continue;
        }
#endif
        for (long x = 0; x < wo; x++)
            row_scalar(xp, off, taps, bias, pix0 + s * x, cout, wt, y + (r0 + x) * cout);
    }
}

/* the tap-major patches [K, r1 - r0] of rows r0..r1-1 (the bias' row of ones last), one run
 * of consecutive rows of an image row at a time: each tap's values a strided copy of xp */
void frames_patches_f32(long cin, long hp, long wp, long k, long s, long ho, long wo, long bias,
                        long r0, long r1, const float *xp, float *a) {
    long taps = cin * k * k, off[taps], rows = r1 - r0;
    tap_offsets(cin, k, hp, wp, off);
    for (long r = r0; r < r1;) {
        long len = wo - r % wo < r1 - r ? wo - r % wo : r1 - r;  /* to the image row's end */
        long pix = row_pixel(r, cin, hp, wp, s, ho, wo);
        for (long t = 0; t < taps; t++) {
            const float *src = xp + pix + off[t];
            float *dst = a + t * rows + (r - r0);
            for (long x = 0; x < len; x++) dst[x] = src[s * x];
        }
        if (bias)
            for (long x = 0; x < len; x++) a[taps * rows + (r - r0) + x] = 1.0f;
        r += len;
    }
}
