//! The arithmetic of the inference path: a register-blocked matrix product with its epilogue
//! (bias, ReLU, store or accumulate) and the two ways a convolution's input becomes the
//! product's right-hand side for a tile of rows (a depthwise 3×3 pass, an im2col copy).
//!
//! Safe Rust written for the auto-vectorizer: the micro-kernel keeps an `MR × NR` block of
//! outputs in fixed-size arrays (8 AVX registers at `MR = 4`, `NR = 16`), reads one
//! `NR`-wide row of the right-hand side and `MR` packed weights per step of the reduction
//! (in wasm32 too: `NR = 8`, which fits its 16 accumulator vectors into fewer registers, was
//! slower in the browser, measured 2026-12-25). ReLU and pooling are a
//! comparison and a select (`relu`, `larger`), which maps onto one vector max in SSE and
//! wasm's `f32x4.pmax`; `f32::max`'s NaN rule does not.
//! On x86-64 CPUs with AVX2 and FMA, the whole tile job is compiled a second time with those
//! features and picked at run time through `pulp`'s safe dispatch (`V3::vectorize`); there
//! the multiply–adds are fused (`f32::mul_add`). Elsewhere (SSE2 only, or wasm32 with
//! `simd128`) they are a multiply and an add: a fused multiply–add without the hardware
//! instruction is a library call. The two differ by rounding only.

/// Output rows per block of the micro-kernel (the packed weight panels).
pub const MR: usize = 4;
/// Columns per block of the micro-kernel.
pub const NR: usize = 16;

/// `max(v, 0)` as a select (0 for NaN, which the checked-finite input never gives).
#[inline(always)]
pub fn relu(v: f32) -> f32 {
    if v > 0.0 {
        v
    } else {
        0.0
    }
}

/// The larger of `a` and `b` as a select (`a` when either is NaN).
#[inline(always)]
pub fn larger(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
}

/// A row-major weight matrix `[rows × k]` packed in panels of [`MR`] rows: panel `b` holds
/// rows `b·MR …` as `[k][MR]`, rows past the end zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Packed {
    pub rows: usize,
    pub k: usize,
    data: Vec<f32>,
}

impl Packed {
    /// Packs `w` (`rows × k`, row-major).
    pub fn new(w: &[f32], rows: usize, k: usize) -> Self {
        assert_eq!(w.len(), rows * k, "a {rows}×{k} matrix");
        let mut data = vec![0.0; rows.div_ceil(MR) * k * MR];
        for r in 0..rows {
            let (b, lane) = (r / MR, r % MR);
            for kk in 0..k {
                data[(b * k + kk) * MR + lane] = w[r * k + kk];
            }
        }
        Self { rows, k, data }
    }

    fn panel(&self, b: usize) -> &[f32] {
        &self.data[b * self.k * MR..(b + 1) * self.k * MR]
    }
}

/// The right-hand side of a product: `k` rows, row `r` starting at `data[off + r·stride]`.
#[derive(Debug, Clone, Copy)]
pub struct Rhs<'a> {
    pub data: &'a [f32],
    pub stride: usize,
    pub off: usize,
}

/// What happens to `bias + W·rhs` before it lands in the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Epilogue {
    pub relu: bool,
    /// Add to the output (a branch onto its skip path) instead of overwriting it.
    pub add: bool,
}

/// `a·b + c`, fused where the kernels were compiled with FMA.
#[inline(always)]
pub fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `out[r][j] (= or +=) act(bias[r0 + r] + Σ_k W[r0 + r][k] · rhs[k][j])` for `r` in
/// `0..outs.len()`, `j` in `0..cols`; `r0` a multiple of [`MR`], every `outs[r]` `cols` long.
#[inline(always)]
pub fn gemm<const FMA: bool>(
    w: &Packed,
    r0: usize,
    bias: &[f32],
    rhs: Rhs<'_>,
    cols: usize,
    outs: &mut [&mut [f32]],
    ep: Epilogue,
) {
    debug_assert_eq!(r0 % MR, 0);
    for (b, block) in outs.chunks_mut(MR).enumerate() {
        let row = r0 + b * MR;
        let panel = w.panel(row / MR);
        let mut bias4 = [0.0f32; MR];
        for (r, v) in bias4.iter_mut().enumerate().take(block.len()) {
            *v = bias[row + r];
        }
        let mut j = 0;
        while j + NR <= cols {
            store(&block_product::<FMA, NR>(panel, w.k, bias4, rhs, j), block, j, ep);
            j += NR;
        }
        while j + 4 <= cols {
            store(&block_product::<FMA, 4>(panel, w.k, bias4, rhs, j), block, j, ep);
            j += 4;
        }
        if j < cols {
            // The last one to three columns: a 4-wide block on zero-padded loads (four
            // independent accumulators, where one column at a time is one dependency chain).
            let width = cols - j;
            let acc = block_product_partial::<FMA>(panel, w.k, bias4, rhs, j, width);
            for (a, out) in acc.iter().zip(block.iter_mut()) {
                for (y, &v) in out[j..cols].iter_mut().zip(a) {
                    let v = if ep.relu { relu(v) } else { v };
                    *y = if ep.add { *y + v } else { v };
                }
            }
        }
    }
}

/// The last `width < 4` columns from `j`: per column the `MR` rows as one vector (the packed
/// panel's `[MR]` weights times the column's value), the reduction split over even and odd
/// `k` so that two dependency chains run side by side. Returns `[row][column]`.
#[inline(always)]
fn block_product_partial<const FMA: bool>(
    panel: &[f32],
    k: usize,
    bias: [f32; MR],
    rhs: Rhs<'_>,
    j: usize,
    width: usize,
) -> [[f32; 4]; MR] {
    let mut out = [[0.0f32; 4]; MR];
    for col in 0..width {
        let (mut even, mut odd) = (bias, [0.0f32; MR]);
        let mut pairs = panel.chunks_exact(2 * MR).take(k / 2);
        for (kk, wv) in (0..).step_by(2).zip(&mut pairs) {
            let x0 = rhs.data[rhs.off + kk * rhs.stride + j + col];
            let x1 = rhs.data[rhs.off + (kk + 1) * rhs.stride + j + col];
            for r in 0..MR {
                even[r] = madd::<FMA>(wv[r], x0, even[r]);
                odd[r] = madd::<FMA>(wv[MR + r], x1, odd[r]);
            }
        }
        if k % 2 == 1 {
            let kk = k - 1;
            let x = rhs.data[rhs.off + kk * rhs.stride + j + col];
            for r in 0..MR {
                even[r] = madd::<FMA>(panel[kk * MR + r], x, even[r]);
            }
        }
        for r in 0..MR {
            out[r][col] = even[r] + odd[r];
        }
    }
    out
}

/// One `MR × N` block of `bias + W·rhs` at column `j`.
#[inline(always)]
fn block_product<const FMA: bool, const N: usize>(
    panel: &[f32],
    k: usize,
    bias: [f32; MR],
    rhs: Rhs<'_>,
    j: usize,
) -> [[f32; N]; MR] {
    let mut acc = [[0.0f32; N]; MR];
    for (a, b) in acc.iter_mut().zip(bias) {
        *a = [b; N];
    }
    for (kk, wv) in panel.chunks_exact(MR).enumerate().take(k) {
        let base = rhs.off + kk * rhs.stride + j;
        let mut s = [0.0f32; N];
        s.copy_from_slice(&rhs.data[base..base + N]);
        for (a, &wr) in acc.iter_mut().zip(wv) {
            for (x, &v) in a.iter_mut().zip(&s) {
                *x = madd::<FMA>(wr, v, *x);
            }
        }
    }
    acc
}

#[inline(always)]
fn store<const N: usize>(acc: &[[f32; N]; MR], block: &mut [&mut [f32]], j: usize, ep: Epilogue) {
    for (a, out) in acc.iter().zip(block.iter_mut()) {
        let o = &mut out[j..j + N];
        for (y, &v) in o.iter_mut().zip(a) {
            let v = if ep.relu { relu(v) } else { v };
            *y = if ep.add { *y + v } else { v };
        }
    }
}

/// The depthwise 3×3 convolution (zero padding 1) of rows `t0..t1` of every plane of `x`
/// (`[c][t][f]`), into `s` (`[c][(t1 − t0)·f]`). `w` holds the nine weights of each channel.
/// Each output row is one pass over its three source rows (nine multiply–adds per pixel in
/// registers, one store); a source row outside the plane gets zero weights and the middle
/// row's values, so the edges take the same loop.
#[inline(always)]
pub fn depthwise_rows<const FMA: bool>(x: &[f32], [t, f]: [usize; 2], w: &[f32], [t0, t1]: [usize; 2], s: &mut [f32]) {
    let p = t1.saturating_sub(t0) * f;
    if p == 0 {
        return;
    }
    for ((plane, k), dst) in x.chunks_exact(t * f).zip(w.chunks_exact(9)).zip(s.chunks_exact_mut(p)) {
        for (row, out) in (t0..t1).zip(dst.chunks_exact_mut(f)) {
            let mid = &plane[row * f..(row + 1) * f];
            let mut taps = [0.0f32; 9];
            taps.copy_from_slice(k);
            let up = match row.checked_sub(1) {
                Some(r) => &plane[r * f..(r + 1) * f],
                None => {
                    taps[..3].fill(0.0);
                    mid
                }
            };
            let down = if row + 1 < t {
                &plane[(row + 1) * f..(row + 2) * f]
            } else {
                taps[6..].fill(0.0);
                mid
            };
            row3::<FMA>([up, mid, down], &taps, out);
        }
    }
}

/// `out[j] = Σ_{p,q} k[3p + q] · rows[p][j + q − 1]` (zero outside the row).
#[inline(always)]
fn row3<const FMA: bool>(rows: [&[f32]; 3], k: &[f32; 9], out: &mut [f32]) {
    let f = out.len();
    let m = |a: f32, b: f32, c: f32| madd::<FMA>(a, b, c);
    if f == 1 {
        out[0] = m(k[1], rows[0][0], m(k[4], rows[1][0], k[7] * rows[2][0]));
        return;
    }
    let [a, b, c] = rows;
    out[0] = m(k[1], a[0], m(k[2], a[1], m(k[4], b[0], m(k[5], b[1], m(k[7], c[0], k[8] * c[1])))));
    // The interior j = 1 … f − 2 in blocks of eight (one vector), the last block moved back
    // to end at f − 2 (it overlaps the one before: the same values written twice), so no
    // scalar tail.
    let n = f - 2;
    if n >= LANES {
        let mut start = 0;
        loop {
            let st = start.min(n - LANES);
            let v = row3_block::<FMA>([&a[st..st + LANES + 2], &b[st..st + LANES + 2], &c[st..st + LANES + 2]], k);
            out[1 + st..1 + st + LANES].copy_from_slice(&v);
            if st == n - LANES {
                break;
            }
            start += LANES;
        }
    } else {
        for j in 1..=n {
            let v = m(k[0], a[j - 1], m(k[1], a[j], k[2] * a[j + 1]));
            let v = m(k[3], b[j - 1], m(k[4], b[j], m(k[5], b[j + 1], v)));
            out[j] = m(k[6], c[j - 1], m(k[7], c[j], m(k[8], c[j + 1], v)));
        }
    }
    let l = f - 1;
    out[l] = m(k[0], a[l - 1], m(k[1], a[l], m(k[3], b[l - 1], m(k[4], b[l], m(k[6], c[l - 1], k[7] * c[l])))));
}

/// Depthwise outputs per block of [`row3`].
const LANES: usize = 8;

/// Eight outputs of [`row3`] from the `LANES + 2` source values around them in each row.
#[inline(always)]
fn row3_block<const FMA: bool>(rows: [&[f32]; 3], k: &[f32; 9]) -> [f32; LANES] {
    let mut v = [0.0f32; LANES];
    for (p, row) in rows.iter().enumerate() {
        let Ok(x) = <&[f32; LANES + 2]>::try_from(*row) else { continue };
        for q in 0..3 {
            let w = k[3 * p + q];
            for (l, o) in v.iter_mut().enumerate() {
                *o = madd::<FMA>(w, x[q + l], *o);
            }
        }
    }
    v
}

/// `tanh(x)` as a rational function (the minimax fit of Eigen's float tanh, clamped where
/// tanh rounds to ±1): within 4·10⁻⁷ of the true value everywhere
/// (`tests::tanh_and_sigmoid_are_close`), and vectorizable where libm's is not. NaN stays NaN.
#[inline(always)]
pub fn tanh<const FMA: bool>(x: f32) -> f32 {
    const A: [f32; 7] =
        [4.893_524_6e-3, 6.372_619_3e-4, 1.485_722_4e-5, 5.122_297e-8, -8.604_672e-11, 2.000_188e-13, -2.760_768_5e-16];
    const B: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6];
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let mut p = A[6];
    for c in A[..6].iter().rev() {
        p = madd::<FMA>(p, x2, *c);
    }
    let mut q = B[3];
    for c in B[..3].iter().rev() {
        q = madd::<FMA>(q, x2, *c);
    }
    x * p / q
}

/// The logistic function as `(1 + tanh(x/2)) / 2`, with [`tanh`].
#[inline(always)]
pub fn sigmoid<const FMA: bool>(x: f32) -> f32 {
    madd::<FMA>(0.5, tanh::<FMA>(0.5 * x), 0.5)
}

/// The im2col rows of a full 3×3 convolution (zero padding 1) for rows `t0..t1` of `x`
/// (`[c][t][f]`): row `i·9 + 3p + q` of `s` (`[9c][(t1 − t0)·f]`) holds `x[i][r + p − 1][j + q − 1]`
/// at column `(r − t0)·f + j` — the order of a `[O, I, 3, 3]` weight flattened per output.
pub fn im2col_rows(x: &[f32], [t, f]: [usize; 2], [t0, t1]: [usize; 2], s: &mut [f32]) {
    let p = t1.saturating_sub(t0) * f;
    if p == 0 {
        return;
    }
    for (plane, dst) in x.chunks_exact(t * f).zip(s.chunks_exact_mut(9 * p)) {
        for (tap, rows) in dst.chunks_exact_mut(p).enumerate() {
            let (pr, q) = (tap / 3, tap % 3);
            for (row, out) in (t0..t1).zip(rows.chunks_exact_mut(f)) {
                let Some(r) = (row + pr).checked_sub(1).filter(|&r| r < t) else {
                    out.fill(0.0);
                    continue;
                };
                let src = &plane[r * f..(r + 1) * f];
                match q {
                    0 => {
                        out[0] = 0.0;
                        out[1..].copy_from_slice(&src[..f - 1]);
                    }
                    1 => out.copy_from_slice(src),
                    _ => {
                        out[..f - 1].copy_from_slice(&src[1..]);
                        out[f - 1] = 0.0;
                    }
                }
            }
        }
    }
}

/// A job the kernels run, compiled for the CPU it finds ([`dispatch`]).
pub trait Kernel {
    type Output;
    fn run<const FMA: bool>(self) -> Self::Output;
}

#[cfg(target_arch = "x86_64")]
struct WithFma<K>(K);

#[cfg(target_arch = "x86_64")]
impl<K: Kernel> pulp::NullaryFnOnce for WithFma<K> {
    type Output = K::Output;
    #[inline(always)]
    fn call(self) -> K::Output {
        self.0.run::<true>()
    }
}

/// Runs `job` with AVX2 and FMA where the CPU has them (x86-64), portably otherwise.
#[inline(always)]
pub fn dispatch<K: Kernel>(job: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        return v3.vectorize(WithFma(job));
    }
    job.run::<false>()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(seed: u64) -> impl FnMut() -> f32 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
    }

    struct Gemm<'a> {
        w: &'a Packed,
        r0: usize,
        bias: &'a [f32],
        rhs: Rhs<'a>,
        cols: usize,
        outs: Vec<&'a mut [f32]>,
        ep: Epilogue,
    }

    impl Kernel for Gemm<'_> {
        type Output = ();
        fn run<const FMA: bool>(mut self) {
            gemm::<FMA>(self.w, self.r0, self.bias, self.rhs, self.cols, &mut self.outs, self.ep);
        }
    }

    /// Every block shape (full, 4-wide and single columns; full and partial row panels),
    /// both epilogues and a row offset, against the plain triple loop in f64.
    #[test]
    fn gemm_equals_the_triple_loop() {
        let mut r = rng(3);
        for (rows, k, cols, r0) in [(9, 7, 37, 0), (4, 1, 16, 0), (3, 20, 5, 0), (13, 5, 21, 4), (1, 3, 1, 0)] {
            let w: Vec<f32> = (0..(r0 + rows) * k).map(|_| r()).collect();
            let bias: Vec<f32> = (0..r0 + rows).map(|_| r()).collect();
            let stride = cols + 3;
            let rhs: Vec<f32> = (0..k * stride + 2).map(|_| r()).collect();
            let packed = Packed::new(&w, r0 + rows, k);
            for ep in [Epilogue { relu: false, add: false }, Epilogue { relu: true, add: true }] {
                let start: Vec<f32> = (0..rows * cols).map(|_| r()).collect();
                let mut out = start.clone();
                let outs: Vec<&mut [f32]> = out.chunks_mut(cols).collect();
                let view = Rhs { data: &rhs, stride, off: 2 };
                dispatch(Gemm { w: &packed, r0, bias: &bias, rhs: view, cols, outs, ep });
                for o in 0..rows {
                    for j in 0..cols {
                        let mut v = bias[r0 + o] as f64;
                        for kk in 0..k {
                            v += w[(r0 + o) * k + kk] as f64 * rhs[2 + kk * stride + j] as f64;
                        }
                        if ep.relu {
                            v = v.max(0.0);
                        }
                        if ep.add {
                            v += start[o * cols + j] as f64;
                        }
                        let got = out[o * cols + j] as f64;
                        assert!((got - v).abs() < 1e-5, "{rows}×{k}×{cols} r0 {r0} {ep:?}: [{o}][{j}] {got} vs {v}");
                    }
                }
            }
        }
    }

    /// The depthwise rows equal the direct 3×3 correlation with zero padding, for a tile in
    /// the middle and at both edges, and a one-column plane.
    #[test]
    fn depthwise_rows_equal_the_direct_sum() {
        let mut r = rng(5);
        for (c, t, f) in [(3usize, 7usize, 6usize), (2, 4, 1), (1, 1, 5)] {
            let x: Vec<f32> = (0..c * t * f).map(|_| r()).collect();
            let w: Vec<f32> = (0..c * 9).map(|_| r()).collect();
            for (t0, t1) in [(0, t), (1.min(t - 1), t.min(3)), (t.saturating_sub(2), t)] {
                let p = (t1 - t0) * f;
                let mut s = vec![f32::NAN; c * p];
                depthwise_rows::<false>(&x, [t, f], &w, [t0, t1], &mut s);
                let mut s_fma = vec![f32::NAN; c * p];
                depthwise_rows::<true>(&x, [t, f], &w, [t0, t1], &mut s_fma);
                for i in 0..c {
                    for row in t0..t1 {
                        for j in 0..f {
                            let mut v = 0.0f64;
                            for p in 0..3 {
                                for q in 0..3 {
                                    let (rr, jj) = (row as isize + p as isize - 1, j as isize + q as isize - 1);
                                    if rr >= 0 && (rr as usize) < t && jj >= 0 && (jj as usize) < f {
                                        v += w[i * 9 + p * 3 + q] as f64
                                            * x[i * t * f + rr as usize * f + jj as usize] as f64;
                                    }
                                }
                            }
                            let at = i * p + (row - t0) * f + j;
                            assert!((s[at] as f64 - v).abs() < 1e-5 && (s_fma[at] as f64 - v).abs() < 1e-5);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn tanh_and_sigmoid_are_close() {
        let mut worst = [0.0f64; 4];
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            let t = (x as f64).tanh();
            let sg = 1.0 / (1.0 + (-(x as f64)).exp());
            worst[0] = worst[0].max((tanh::<false>(x) as f64 - t).abs());
            worst[1] = worst[1].max((tanh::<true>(x) as f64 - t).abs());
            worst[2] = worst[2].max((sigmoid::<false>(x) as f64 - sg).abs());
            worst[3] = worst[3].max((sigmoid::<true>(x) as f64 - sg).abs());
            assert!(tanh::<false>(x).abs() <= 1.0 && (0.0..=1.0).contains(&sigmoid::<true>(x)));
        }
        assert!(worst.iter().all(|&e| e < 5e-7), "{worst:?}");
        assert_eq!(tanh::<false>(1e30), tanh::<false>(8.0));
        assert!(tanh::<true>(f32::NAN).is_nan());
    }

    /// im2col rows hold the shifted input (zero outside), tap by tap.
    #[test]
    fn im2col_rows_hold_the_shifted_input() {
        let (c, t, f) = (2, 5, 4);
        let x: Vec<f32> = (0..c * t * f).map(|v| v as f32 + 1.0).collect();
        let (t0, t1) = (0, 2);
        let p = (t1 - t0) * f;
        let mut s = vec![f32::NAN; 9 * c * p];
        im2col_rows(&x, [t, f], [t0, t1], &mut s);
        for i in 0..c {
            for tap in 0..9 {
                let (dp, dq) = (tap / 3, tap % 3);
                for row in t0..t1 {
                    for j in 0..f {
                        let (rr, jj) = (row as isize + dp as isize - 1, j as isize + dq as isize - 1);
                        let want = if rr >= 0 && (rr as usize) < t && jj >= 0 && (jj as usize) < f {
                            x[i * t * f + rr as usize * f + jj as usize]
                        } else {
                            0.0
                        };
                        assert_eq!(s[(i * 9 + tap) * p + (row - t0) * f + j], want);
                    }
                }
            }
        }
    }
}
