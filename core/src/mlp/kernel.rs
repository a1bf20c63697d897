//! Dot-product kernels for f32 row-major matrices: a portable one (any target) and an
//! AVX2+FMA one on x86_64, picked at run time from `cpuid` (no std needed).
//!
//! A control step is memory-bound: 7.3 MB of weights stream through once per tick. The kernels
//! therefore walk eight rows at a time: each load of `x` serves eight weight rows, and eight
//! independent weight streams keep the memory system busy.

/// Which dot-product implementation a layer uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Plain Rust with 8 independent accumulators; auto-vectorised on every target.
    Portable,
    /// 256-bit AVX2 with FMA (x86_64 only; chosen only when the CPU and OS support it).
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
}

impl Kernel {
    /// The fastest kernel this CPU supports.
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if x86::avx2_fma_available() {
                return Kernel::Avx2Fma;
            }
        }
        Kernel::Portable
    }

    /// Sum of `v`, reading it once at full vector width: the memory floor of a matrix-vector
    /// product over the same bytes (used by the `weight_stream_floor` benchmark).
    pub fn sum(self, v: &[f32]) -> f32 {
        match self {
            Kernel::Portable => portable_sum(v),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => {
                if x86::avx2_fma_available() {
                    // SAFETY: AVX2 is available (checked; cached).
                    unsafe { x86::sum(v) }
                } else {
                    portable_sum(v)
                }
            }
        }
    }

    /// `y[j] = bias[j] + Σ_i rows[j·n + i]·x[i]` for `x = head ‖ tail`, `n = head.len() + tail.len()`.
    ///
    /// Callers guarantee `rows.len() == y.len()·n` and `bias.len() == y.len()`; the layer type
    /// checks this once at load time. Any mismatch here only shortens the loops (no panic).
    pub fn matvec(self, rows: &[f32], head: &[f32], tail: &[f32], bias: &[f32], y: &mut [f32]) {
        let n = head.len() + tail.len();
        if n == 0 || rows.len() < y.len() * n || bias.len() < y.len() {
            y.iter_mut().for_each(|v| *v = f32::NAN);
            return;
        }
        match self {
            Kernel::Portable => portable_matvec(rows, head, tail, bias, y, n),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => {
                if x86::avx2_fma_available() {
                    // SAFETY: the CPU supports AVX2 and FMA (checked just above; cached).
                    unsafe { x86::matvec(rows, head, tail, bias, y, n) }
                } else {
                    portable_matvec(rows, head, tail, bias, y, n)
                }
            }
        }
    }
}

/// Portable dot product with 8 accumulators (vectorises to two SSE or one AVX register).
#[inline]
pub fn dot_portable(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (xa, xb) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += xa[k] * xb[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

fn portable_sum(v: &[f32]) -> f32 {
    let mut acc = [0.0f32; 16];
    let chunks = v.chunks_exact(16);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..16 {
            acc[k] += c[k];
        }
    }
    acc.iter().sum::<f32>() + rest.iter().sum::<f32>()
}

fn portable_matvec(
    rows: &[f32],
    head: &[f32],
    tail: &[f32],
    bias: &[f32],
    y: &mut [f32],
    n: usize,
) {
    let h = head.len();
    for ((yj, row), bj) in y.iter_mut().zip(rows.chunks_exact(n)).zip(bias) {
        let (rh, rt) = row.split_at(h);
        *yj = bj + dot_portable(rh, head) + dot_portable(rt, tail);
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_op_in_unsafe_fn)] // the intrinsics below are the whole body of each unsafe fn
mod x86 {
    use core::arch::x86_64::*;
    use core::sync::atomic::{AtomicU8, Ordering};

    /// 0 = not yet probed, 1 = unavailable, 2 = available.
    static AVX2_FMA: AtomicU8 = AtomicU8::new(0);

    pub fn avx2_fma_available() -> bool {
        match AVX2_FMA.load(Ordering::Relaxed) {
            2 => true,
            1 => false,
            _ => {
                let ok = probe();
                AVX2_FMA.store(if ok { 2 } else { 1 }, Ordering::Relaxed);
                ok
            }
        }
    }

    fn probe() -> bool {
        let leaf1 = __cpuid(1);
        let fma = leaf1.ecx & (1 << 12) != 0;
        let osxsave = leaf1.ecx & (1 << 27) != 0;
        let avx = leaf1.ecx & (1 << 28) != 0;
        if !(fma && osxsave && avx) {
            return false;
        }
        // Leaf 0 gives the highest leaf; leaf 7 is read only if present.
        let max_leaf = __cpuid(0).eax;
        if max_leaf < 7 {
            return false;
        }
        let avx2 = __cpuid_count(7, 0).ebx & (1 << 5) != 0;
        // The OS must save the YMM state on context switches (XCR0 bits 1 and 2).
        // SAFETY: OSXSAVE is set, so xgetbv is available.
        let xcr0 = unsafe { xgetbv0() };
        avx2 && (xcr0 & 0b110) == 0b110
    }

    #[target_feature(enable = "xsave")]
    unsafe fn xgetbv0() -> u64 {
        _xgetbv(0)
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn hsum(v: __m256) -> f32 {
        let lo = _mm256_castps256_ps128(v);
        let hi = _mm256_extractf128_ps(v, 1);
        let s = _mm_add_ps(lo, hi);
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 0b01));
        _mm_cvtss_f32(s)
    }

    /// Eight dot products of `x` with rows r0..r7: eight weight streams in flight at once, which
    /// is what keeps a memory-bound matrix-vector product near the machine's read bandwidth.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dot8(r: [*const f32; 8], x: &[f32]) -> [f32; 8] {
        let n = x.len();
        let xp = x.as_ptr();
        let mut acc = [_mm256_setzero_ps(); 8];
        let mut i = 0;
        while i + 8 <= n {
            let xv = _mm256_loadu_ps(xp.add(i));
            for k in 0..8 {
                acc[k] = _mm256_fmadd_ps(_mm256_loadu_ps(r[k].add(i)), xv, acc[k]);
            }
            i += 8;
        }
        let mut out = [0.0f32; 8];
        for k in 0..8 {
            out[k] = hsum(acc[k]);
        }
        while i < n {
            let xi = *xp.add(i);
            for (k, o) in out.iter_mut().enumerate() {
                *o += *r[k].add(i) * xi;
            }
            i += 1;
        }
        out
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dot1(r: *const f32, x: &[f32]) -> f32 {
        let n = x.len();
        let xp = x.as_ptr();
        let mut a = _mm256_setzero_ps();
        let mut b = _mm256_setzero_ps();
        let mut i = 0;
        while i + 16 <= n {
            a = _mm256_fmadd_ps(_mm256_loadu_ps(r.add(i)), _mm256_loadu_ps(xp.add(i)), a);
            b = _mm256_fmadd_ps(
                _mm256_loadu_ps(r.add(i + 8)),
                _mm256_loadu_ps(xp.add(i + 8)),
                b,
            );
            i += 16;
        }
        let mut s = hsum(_mm256_add_ps(a, b));
        while i < n {
            s += *r.add(i) * *xp.add(i);
            i += 1;
        }
        s
    }

    /// SAFETY: AVX2 must be available.
    /// Reads `v` as eight interleaved streams (like [`dot8`] reads eight rows), so the floor
    /// gets the same memory-level parallelism as the matrix kernel.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn sum(v: &[f32]) -> f32 {
        let lane = (v.len() / 64) * 8; // floats per stream, a multiple of 8
        let p = v.as_ptr();
        let mut acc = [_mm256_setzero_ps(); 8];
        let mut i = 0;
        while i < lane {
            for k in 0..8 {
                acc[k] = _mm256_add_ps(acc[k], _mm256_loadu_ps(p.add(k * lane + i)));
            }
            i += 8;
        }
        let mut total = _mm256_setzero_ps();
        for a in acc {
            total = _mm256_add_ps(total, a);
        }
        let mut s = hsum(total);
        for &x in &v[8 * lane..] {
            s += x;
        }
        s
    }

    /// SAFETY: AVX2 and FMA must be available; `rows.len() >= y.len()·n`, `bias.len() >= y.len()`,
    /// `n == head.len() + tail.len()` (checked by the caller).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn matvec(
        rows: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
        n: usize,
    ) {
        let h = head.len();
        let m = y.len();
        let base = rows.as_ptr();
        let mut j = 0;
        while j + 8 <= m {
            let r: [*const f32; 8] = core::array::from_fn(|k| base.add((j + k) * n));
            let mut s = dot8(r, head);
            if !tail.is_empty() {
                let t = dot8(r.map(|p| p.add(h)), tail);
                for k in 0..8 {
                    s[k] += t[k];
                }
            }
            for k in 0..8 {
                y[j + k] = bias[j + k] + s[k];
            }
            j += 8;
        }
        while j < m {
            let r = base.add(j * n);
            y[j] = bias[j] + dot1(r, head) + dot1(r.add(h), tail);
            j += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_agree_on_odd_shapes() {
        let n_head = 37;
        let n_tail = 3;
        let n = n_head + n_tail;
        let m = 7;
        let rows: [f32; 280] = core::array::from_fn(|i| ((i * 7919) % 101) as f32 / 50.0 - 1.0);
        let x: [f32; 40] = core::array::from_fn(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0);
        let bias = [0.5f32; 7];
        let mut exact = [0.0f64; 7];
        for j in 0..m {
            exact[j] = 0.5
                + (0..n)
                    .map(|i| rows[j * n + i] as f64 * x[i] as f64)
                    .sum::<f64>();
        }
        let mut y = [0.0; 7];
        for k in [Kernel::Portable, Kernel::detect()] {
            k.matvec(&rows, &x[..n_head], &x[n_head..], &bias, &mut y);
            for j in 0..m {
                assert!((y[j] as f64 - exact[j]).abs() < 1e-4, "{k:?} row {j}");
            }
        }
    }

    #[test]
    fn bad_lengths_give_nan_not_panic() {
        let mut y = [0.0; 3];
        Kernel::detect().matvec(&[1.0; 5], &[1.0; 2], &[], &[0.0; 3], &mut y);
        assert!(y.iter().all(|v| v.is_nan()));
    }
}
