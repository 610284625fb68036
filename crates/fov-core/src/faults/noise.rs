//! The hashed noise generator of the faults: counter-based standard normals (a SplitMix64
//! hash of the seed, the robot or edge, the axis and the sample index, through Box–Muller), their
//! per-fault streams, the index of the sample in force, and the Gauss–Markov sequence built from
//! such draws ([`gauss_markov`]). Every value is a pure function of its arguments: nothing is
//! stored between draws, so a fault can be evaluated at any time, on any thread, without
//! allocating.

/// The index $\lfloor \tau / T + 10^{-9} \rfloor$ of the noise sample that holds at $\tau$ s
/// into the window, for samples of `period_s` $= T$ s; the tiny guard puts $\tau = kT$ in sample k
/// despite rounding. The conversion truncates, which is the floor for every non-negative value
/// and, like the floor's conversion, saturates to 0 below 0 (and for NaN) and to `u64::MAX`
/// above its range: the same index for every input, without a call to `floor`.
#[inline(always)]
pub(super) fn sample_index(tau_s: f64, period_s: f64) -> u64 {
    ((tau_s / period_s) + 1e-9) as u64
}

/// The streams of [`gaussian`] for the axes x and y of the white noise with seed `seed` on the
/// robot (or edge) `key`: what a draw's hash takes from all but the sample index, so that a
/// planar value computes it once per evaluation, or once per run
/// ([`NoiseStreams`](super::NoiseStreams)).
#[inline]
pub(super) fn noise_streams(seed: u64, key: u64) -> [u64; 2] {
    let prefix = stream_prefix(seed, key);
    [stream_key(prefix, 0), stream_key(prefix, 1)]
}

/// Levels of the Gauss–Markov construction: anchors every $2^L$ samples, $L \le$ this.
pub const GAUSS_MARKOV_MAX_LEVEL: u32 = 40;

/// Tag that keeps the Gauss–Markov streams apart from the white-noise streams of one seed.
pub(super) const GAUSS_MARKOV_STREAM: u64 = 0x474D_0000;

/// Sample k of a unit-variance stationary AR(1) sequence with lag-one correlation
/// $a = e^{-r}$, $r = T/\tau$ (`ratio` = period / time constant), as a pure function of k:
/// no state, no allocation, about $\log_2(\tau/T)$ hashed normals per evaluation.
///
/// **Construction.** Let L be the smallest level with $2^L r \ge 40$, so that anchors
/// $2^L$ samples apart correlate by $a^{2^L} \le e^{-40} \approx 4\cdot10^{-18}$, below double
/// precision: the anchors $x_{b 2^L}$ are independent standard normals. Between two anchors the
/// samples are drawn by conditional midpoints (the Markov bridge of AR(1)): for endpoints
/// $x_l, x_r$ that are 2m samples apart, the midpoint given them is Gaussian with
/// $$\mathbb E = \frac{a^m (x_l + x_r)}{1 + a^{2m}}, \qquad
///   \operatorname{Var} = \frac{1 - a^{2m}}{1 + a^{2m}},$$
/// and, by the Markov property, independent of every sample outside $[l, r]$ given them. Every
/// sample index is the anchor or the midpoint of exactly one interval, so one hashed normal
/// [`gaussian`] keyed by the sample index itself (with the level implied) draws it; k is found
/// by descending from its two anchors, halving the interval, until k is a midpoint. The joint
/// law of any set of samples is then exactly that of the AR(1) sequence (up to the $e^{-40}$
/// neglected between anchors).
///
/// **Long correlation times.** L is capped at [`GAUSS_MARKOV_MAX_LEVEL`] (at most 41 draws per
/// evaluation): when $\tau/T > 2^{40}/40 \approx 2.7\cdot10^{10}$ the anchors, $2^{40}$ samples
/// apart, are still taken independent, so the variance and the correlation inside a block of
/// $2^{40}$ samples stay exact while the correlation across a block boundary drops to zero
/// instead of $a^{2^{40}}$ (at dt = 0.01 s a block lasts 348 years).
#[inline(never)]
pub fn gauss_markov(seed: u64, key: u64, axis: u64, ratio: f64, sample: u64) -> f64 {
    let axis = axis | GAUSS_MARKOV_STREAM;
    let draw = |k: u64| gaussian(seed, key, axis, k);
    // Smallest L with 2^L r ≥ 40 (L = 0: white noise).
    let mut level = 0u32;
    while level < GAUSS_MARKOV_MAX_LEVEL && ratio * ((1u64 << level) as f64) < 40.0 {
        level += 1;
    }
    let block = sample >> level;
    let lo0 = block << level;
    if sample == lo0 {
        return draw(lo0);
    }
    let (mut lo, mut xl) = (lo0, draw(lo0));
    let mut xr = draw(lo0.wrapping_add(1u64 << level));
    let mut half = 1u64 << (level - 1);
    loop {
        let mid = lo + half;
        // a^m and 1 − a^{2m} without cancellation for a near 1.
        let am = (-(half as f64) * ratio).exp();
        let one_minus = -(-2.0 * half as f64 * ratio).exp_m1();
        let one_plus = 1.0 + am * am;
        let xm = am * (xl + xr) / one_plus + (one_minus / one_plus).sqrt() * draw(mid);
        if sample == mid {
            return xm;
        }
        if sample < mid {
            xr = xm;
        } else {
            lo = mid;
            xl = xm;
        }
        half >>= 1;
    }
}

/// SplitMix64 finaliser: a bijective 64-bit mixer.
#[inline]
pub(crate) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in (0, 1) from 53 random bits.
#[inline]
pub(crate) fn unit(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal draw that depends only on (seed, robot, axis, sample): Box–Muller on two
/// hashed uniforms.
#[inline]
pub fn gaussian(seed: u64, robot: u64, axis: u64, sample: u64) -> f64 {
    gaussian_from(stream_key(stream_prefix(seed, robot), axis), sample)
}

/// The part of [`gaussian`]'s key that depends on the seed and the robot (or edge) alone.
#[inline(always)]
fn stream_prefix(seed: u64, robot: u64) -> u64 {
    mix(mix(seed) ^ robot)
}

/// [`gaussian`]'s stream of one axis from its [`stream_prefix`].
#[inline(always)]
fn stream_key(prefix: u64, axis: u64) -> u64 {
    mix(prefix ^ (axis << 32))
}

/// [`gaussian`]'s draw of `sample` in the stream `stream` ([`stream_key`]).
#[inline(always)]
pub(super) fn gaussian_from(stream: u64, sample: u64) -> f64 {
    let a = mix(stream ^ sample);
    let b = mix(a ^ 0xD6E8_FEB8_6659_FD93);
    let (u1, u2) = (unit(a), unit(b));
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The index of the sample in force is the floor of the guarded ratio, converted, for
    /// every input: ordinary times, exact multiples of the period, negative ratios, NaN,
    /// infinities and ratios beyond `u64`.
    #[test]
    fn the_sample_index_is_the_floor_of_the_guarded_ratio() {
        let floor_index = |tau: f64, p: f64| ((tau / p) + 1e-9).floor() as u64;
        let mut cases = vec![
            (0.0, 0.01),
            (-0.0, 0.01),
            (0.3, 0.1),
            (0.7, 0.1),
            (-0.25, 0.1),
            (-1e-12, 0.01),
            (f64::NAN, 0.01),
            (0.5, f64::NAN),
            (f64::INFINITY, 0.01),
            (f64::NEG_INFINITY, 0.01),
            (1e30, 1e-6),
            (1.8446744073709552e19, 1.0),
            (0.5, -0.01),
        ];
        let mut z = 1u64;
        for _ in 0..2000 {
            z = mix(z);
            let tau = unit(z) * 500.0;
            z = mix(z);
            let p = [0.01, 0.02, 0.05, 0.1, 1.0 / 3.0][(z % 5) as usize];
            cases.push((tau, p));
            // t = k·period, where the guard matters.
            cases.push(((z % 10_000) as f64 * p, p));
        }
        for (tau, p) in cases {
            assert_eq!(
                sample_index(tau, p),
                floor_index(tau, p),
                "tau = {tau}, period = {p}"
            );
        }
    }

    /// A draw is the written-out definition of its stream, $\mathrm{mix}(\mathrm{mix}(
    /// \mathrm{mix}(\mathrm{mix}(s) \oplus r) \oplus a 2^{32}) \oplus k)$ and its successor,
    /// through Box–Muller, bit for bit; and the streams of [`noise_streams`] draw the same numbers.
    #[test]
    fn a_draw_is_its_streams_written_out_definition() {
        let defined = |seed: u64, robot: u64, axis: u64, sample: u64| {
            let a = mix(mix(mix(mix(seed) ^ robot) ^ (axis << 32)) ^ sample);
            let b = mix(a ^ 0xD6E8_FEB8_6659_FD93);
            (-2.0 * unit(a).ln()).sqrt() * (2.0 * std::f64::consts::PI * unit(b)).cos()
        };
        for (seed, robot, axis, sample) in [(7, 2, 0, 5), (0, 0, 1, 0), (u64::MAX, 9, 1, 1 << 40)] {
            let g = gaussian(seed, robot, axis, sample);
            assert_eq!(g.to_bits(), defined(seed, robot, axis, sample).to_bits());
        }
        for (seed, key, sample) in [(3, 4, 0), (11, 2, 7), (0, 9, 1 << 33)] {
            let streams = noise_streams(seed, key);
            for axis in 0..2 {
                let g = gaussian_from(streams[axis], sample);
                assert_eq!(
                    g.to_bits(),
                    gaussian(seed, key, axis as u64, sample).to_bits()
                );
            }
        }
    }
}
