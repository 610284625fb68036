//! The double-precision rate this processor reaches on separate multiplications and additions
//! (no fused multiply-add: the step never fuses them), the reference against which
//! `benches/flops_limit.py` puts the step's rate.
//!
//! `flops-peak SECONDS [THREADS]`: each thread runs [`CHAINS`] independent recurrences
//! $a \leftarrow a \cdot m + c$ on vectors of 4 doubles (AVX2 when the processor has it, else
//! 2-wide SSE2), one multiplication and one addition per element and iteration, for about
//! SECONDS, and the program prints the total rate in floating-point operations per second. With
//! that many chains the multiplications and additions of different chains overlap, so the rate
//! is bounded by the processor's arithmetic ports, not by their latency: it is the peak a
//! vectorised, unfused kernel can reach here. $m < 1$ keeps every value finite and normal (the
//! recurrence converges to $c / (1 - m)$).

use std::time::Instant;

/// Independent recurrences per thread (enough to cover latency × ports of current processors).
const CHAINS: usize = 12;
/// Iterations between two reads of the clock.
const BATCH: usize = 1 << 16;

/// Vectors of 4 doubles per chain; the compiler keeps each in one AVX2 register (or two SSE2).
type Lane = [f64; 4];

#[inline(always)]
fn run_batch(acc: &mut [Lane; CHAINS], m: f64, c: f64) {
    for _ in 0..BATCH {
        for a in acc.iter_mut() {
            for v in a.iter_mut() {
                *v = *v * m + c;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_batch_avx2(acc: &mut [Lane; CHAINS], m: f64, c: f64) {
    run_batch(acc, m, c);
}

/// One thread's operations over about `seconds`, returned with the accumulators' sum (printed, so
/// that the loop is not removed).
fn thread_flops(seconds: f64, seed: f64) -> (f64, f64) {
    let mut acc = [[0.0; 4]; CHAINS];
    for (k, a) in acc.iter_mut().enumerate() {
        for (l, v) in a.iter_mut().enumerate() {
            *v = seed + (4 * k + l) as f64 * 1e-3;
        }
    }
    let (m, c) = (std::hint::black_box(0.999_999), std::hint::black_box(1e-6));
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::arch::is_x86_feature_detected!("avx2");
    let start = Instant::now();
    let mut batches = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: the processor has AVX2 (checked above), the one requirement of calling
            // a `target_feature` function; the function itself is safe code.
            #[allow(unsafe_code)]
            unsafe {
                run_batch_avx2(&mut acc, m, c)
            };
        } else {
            run_batch(&mut acc, m, c);
        }
        #[cfg(not(target_arch = "x86_64"))]
        run_batch(&mut acc, m, c);
        batches += 1;
    }
    let wall = start.elapsed().as_secs_f64();
    let ops = batches as f64 * (BATCH * CHAINS * 4 * 2) as f64;
    let sum = acc.iter().flatten().sum::<f64>();
    (ops / wall, sum)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = match args.get(1).map(|a| a.parse::<f64>()) {
        None => 1.0,
        Some(Ok(s)) if s.is_finite() && s > 0.0 => s,
        Some(_) => {
            eprintln!(
                "flops-peak: SECONDS: expected a positive number, found {:?}",
                args[1]
            );
            std::process::exit(2);
        }
    };
    let threads: usize = match args.get(2).map(|a| a.parse::<usize>()) {
        None => 1,
        Some(Ok(t)) if t > 0 => t,
        Some(_) => {
            eprintln!(
                "flops-peak: THREADS: expected a positive integer, found {:?}",
                args[2]
            );
            std::process::exit(2);
        }
    };
    let results: Vec<(f64, f64)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| s.spawn(move || thread_flops(seconds, 1.0 + t as f64)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("thread"))
            .collect()
    });
    let rate: f64 = results.iter().map(|r| r.0).sum();
    let check: f64 = results.iter().map(|r| r.1).sum();
    #[cfg(target_arch = "x86_64")]
    let width = if std::arch::is_x86_feature_detected!("avx2") {
        "avx2"
    } else {
        "sse2"
    };
    #[cfg(not(target_arch = "x86_64"))]
    let width = "portable";
    println!("threads={threads} vector={width} flops_per_s={rate:.4e} check={check:.6e}");
}
