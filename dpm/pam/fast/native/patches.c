/* The patches of a small map's conv for its weight gradient's GEMM (dpm/pam/hidden.py,
 * conv_weight_grad): from a channels_last input x (rows [n*h*w, c]) the rows [n*ho*wo, k*k*c],
 * each output pixel's (ky, kx, c) taps of the zero-padded x with stride s. Only copies (the
 * same values as padding x and taking the strided view, in one pass), so either element width
 * is bytes: a tap is one run of c contiguous values in both.
 */
#include <string.h>

static void patches(long n, long h, long w, long c, long k, long s, long pad, long ho, long wo,
                    long width, const char *x, char *out) {
    long run = c * width;
    for (long b = 0; b < n; b++)
        for (long y = 0; y < ho; y++)
            for (long xo = 0; xo < wo; xo++) {
                char *dst = out + ((b * ho + y) * wo + xo) * k * k * run;
                for (long ky = 0; ky < k; ky++) {
                    long iy = s * y + ky - pad;
                    for (long kx = 0; kx < k; kx++, dst += run) {
                        long ix = s * xo + kx - pad;
                        if (iy < 0 || iy >= h || ix < 0 || ix >= w)
                            memset(dst, 0, run);
                        else
                            memcpy(dst, x + ((b * h + iy) * w + ix) * run, run);
                    }
                }
            }
}

void conv_patches_f32(long n, long h, long w, long c, long k, long s, long pad, long ho,
                      long wo, const void *x, void *out) {
    patches(n, h, w, c, k, s, pad, ho, wo, 4, x, out);
}

void conv_patches_bf16(long n, long h, long w, long c, long k, long s, long pad, long ho,
                       long wo, const void *x, void *out) {
    patches(n, h, w, c, k, s, pad, ho, wo, 2, x, out);
}
