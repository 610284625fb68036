//! The delivery model against its formulas and its statistics. Bounds on counts are binomial:
//! a count of N independent events of probability q lies within ±4.5 σ, σ = √(N q (1 − q)), of
//! N q (a failure by chance has probability below 10⁻⁵ per bound; the draws are fixed by the
//! seeds, so a pass is reproducible).

use super::*;

fn config(rate_hz: f64, delay_s: f64, jitter_s: f64, loss: f64, seed: u64) -> NetworkConfig {
    NetworkConfig {
        rate_hz,
        delay_s,
        jitter_s,
        loss,
        seed,
    }
}

/// Asserts that `count` of `n` events of probability `q` is within 4.5 σ of n q.
fn within_binomial(what: &str, count: u64, n: u64, q: f64) {
    let (mean, sigma) = (n as f64 * q, (n as f64 * q * (1.0 - q)).sqrt());
    assert!(
        (count as f64 - mean).abs() <= 4.5 * sigma,
        "{what}: {count} of {n}, expected {mean:.1} ± 4.5 × {sigma:.1}"
    );
}

/// The message held at `step` by brute force: the largest s ≤ newest sent with d_s ≤ step.
fn oracle(net: &Network, sender: usize, receiver: usize, step: u64) -> Option<u64> {
    (0..=net.newest_sent_by(step)).rev().find(|&s| {
        net.delivery_step(sender, receiver, s)
            .is_some_and(|d| d <= step)
    })
}

#[test]
fn the_ideal_network_delivers_the_message_of_step_k_at_step_k_with_age_0() {
    for dt in [0.01, 0.003, 0.1, 1.0 / 3.0] {
        let net = Network::ideal(dt).unwrap();
        assert_eq!(net.max_latency_steps(), 0);
        let mut link = Link::new(0, 1);
        for k in 0..2000 {
            let d = link.poll(&net, k).expect("a message every step");
            assert_eq!(
                d,
                Delivery {
                    seq: k,
                    send_step: k,
                    age_steps: 0
                },
                "dt = {dt}"
            );
            assert_eq!(link.held(k), Some(d));
        }
    }
}

#[test]
fn ten_hz_at_a_hundredth_of_a_second_sends_every_tenth_step() {
    let net = Network::new(config(10.0, 0.0, 0.0, 0.0, 0), 0.01).unwrap();
    let sent: Vec<u64> = (0..1000).filter(|&k| net.sent_at(k).is_some()).collect();
    assert_eq!(sent, (0..100).map(|s| 10 * s).collect::<Vec<_>>());
    for s in 0..100 {
        assert_eq!(net.send_step(s), 10 * s);
        assert_eq!(net.sent_at(10 * s), Some(s));
    }
    // Without delay a receiver gets each message at its send step and holds it for 9 more.
    let mut link = Link::new(3, 2);
    for k in 0..1000 {
        let got = link.poll(&net, k);
        assert_eq!(got.is_some(), k % 10 == 0, "step {k}");
        let held = link.held(k).unwrap();
        assert_eq!((held.seq, held.age_steps), (k / 10, k % 10));
    }
}

#[test]
fn a_period_that_is_not_whole_sends_at_the_first_step_at_or_after_s_over_rate() {
    // 3 Hz at dt 0.01: a period of 33.3 steps; message s at ceil(100 s / 3).
    let (rate, dt) = (3.0, 0.01);
    let net = Network::new(config(rate, 0.0, 0.0, 0.0, 0), dt).unwrap();
    for s in 0..3000u64 {
        let k = net.send_step(s);
        assert_eq!(k, (100 * s).div_ceil(3), "message {s}");
        assert_eq!(net.sent_at(k), Some(s));
        assert_eq!(net.newest_sent_by(k), s);
        if k > 0 {
            assert_eq!(net.newest_sent_by(k - 1), s - 1);
        }
    }
    let sent = (0..100_000).filter(|&k| net.sent_at(k).is_some()).count();
    assert_eq!(sent, 3000);
}

#[test]
fn delivered_fraction_at_20_percent_loss_is_binomial() {
    // 2·10⁴ messages on each of 3 links, q = 0.8 delivered: σ = 56.6 per link.
    let net = Network::new(config(100.0, 0.0, 0.0, 0.2, 7), 0.01).unwrap();
    let n = 20_000;
    let mut total = 0;
    for (i, j) in [(0, 1), (1, 0), (5, 2)] {
        let mut link = Link::new(i, j);
        let delivered = (0..n).filter(|&k| link.poll(&net, k).is_some()).count() as u64;
        within_binomial("delivered on one link", delivered, n, 0.8);
        assert_eq!(
            delivered,
            (0..n).filter(|&s| !net.lost(i, j, s)).count() as u64
        );
        total += delivered;
    }
    within_binomial("delivered on three links", total, 3 * n, 0.8);
    // Runs of losses: the gap after a lost message is geometric, P(two in a row) = 0.04.
    let pairs = (0..n - 1)
        .filter(|&s| net.lost(0, 1, s) && net.lost(0, 1, s + 1))
        .count() as u64;
    within_binomial("consecutive losses", pairs, n - 1, 0.04);
}

#[test]
fn latency_is_delay_plus_uniform_jitter_rounded_up_to_a_step() {
    // delay 0.05 s, jitter 0.03 s at dt 0.01: the delivery takes ceil(5 + 3U) steps, i.e.
    // 6, 7 or 8 with probability 1/3 each (5 only for U = 0, which the draw never gives).
    let dt = 0.01;
    let net = Network::new(config(100.0, 0.05, 0.03, 0.0, 11), dt).unwrap();
    assert_eq!(net.max_latency_steps(), 8);
    let n = 30_000u64;
    let mut counts = [0u64; 9];
    let (mut sum, mut sum2) = (0.0, 0.0);
    for s in 0..n {
        let a = net.latency_s(4, 1, s);
        assert!((0.05..0.08).contains(&a), "latency {a}");
        let u = (a - 0.05) / 0.03;
        sum += u;
        sum2 += u * u;
        let d = net.delivery_step(4, 1, s).unwrap();
        let age = d - net.send_step(s);
        // The delivery time is at or after send + latency, by less than one step.
        let late = age as f64 * dt - a;
        assert!(late >= -1e-9 * dt && late < dt, "message {s}: {late}");
        assert!(age as f64 * dt <= 0.05 + 0.03 + dt);
        counts[age as usize] += 1;
    }
    assert_eq!(counts[..6].iter().sum::<u64>(), 0, "{counts:?}");
    for age in 6..=8 {
        within_binomial(
            &format!("delivery after {age} steps"),
            counts[age],
            n,
            1.0 / 3.0,
        );
    }
    // U's mean 1/2 and variance 1/12, within 4.5 standard errors (σ_mean = √(1/12/n),
    // σ of the mean of U² = √(1/5 − 1/9)/√n).
    let mean = sum / n as f64;
    assert!(
        (mean - 0.5).abs() < 4.5 * (1.0 / 12.0 / n as f64).sqrt(),
        "{mean}"
    );
    let m2 = sum2 / n as f64;
    assert!(
        (m2 - 1.0 / 3.0).abs() < 4.5 * ((0.2 - 1.0 / 9.0) / n as f64).sqrt(),
        "{m2}"
    );
    // Through a link: the age at which each message arrives is its delivery time, within
    // [delay, delay + jitter + dt].
    let mut link = Link::new(4, 1);
    for k in 0..5000 {
        if let Some(d) = link.poll(&net, k) {
            let age_s = d.age_steps as f64 * dt;
            assert!(
                age_s >= 0.05 - 1e-9 && age_s <= 0.05 + 0.03 + dt,
                "step {k}: {d:?}"
            );
        }
    }
}

#[test]
fn a_link_holds_the_newest_delivered_message_and_never_an_older_one() {
    // A jitter of 12 periods reorders messages in flight; 30 % loss.
    let dt = 0.01;
    let net = Network::new(config(50.0, 0.02, 0.24, 0.3, 3), dt).unwrap();
    let (i, j) = (2, 7);
    let mut link = Link::new(i, j);
    let mut overtaken = 0;
    let mut last = None;
    for k in 0..20_000 {
        let got = link.poll(&net, k);
        let want = oracle(&net, i, j, k);
        assert_eq!(link.held(k).map(|d| d.seq), want, "step {k}");
        if let Some(d) = got {
            assert!(
                last.is_none_or(|l| d.seq > l),
                "step {k}: {d:?} after {last:?}"
            );
            assert_eq!(d.send_step, net.send_step(d.seq));
            assert_eq!(d.age_steps, k - d.send_step);
            last = Some(d.seq);
        } else {
            assert_eq!(want, last, "step {k}");
        }
        // Messages that arrive now but are older than the one held: ignored.
        if let Some(held) = last {
            overtaken += (0..held)
                .filter(|&s| net.delivery_step(i, j, s) == Some(k))
                .count();
        }
    }
    assert!(
        overtaken > 1000,
        "only {overtaken} messages arrived out of order"
    );
}

#[test]
fn a_link_polled_now_and_then_holds_what_one_polled_every_step_holds() {
    let net = Network::new(config(100.0, 0.03, 0.1, 0.5, 9), 0.01).unwrap();
    let (mut every, mut sometimes) = (Link::new(1, 0), Link::new(1, 0));
    for k in 0..5000u64 {
        every.poll(&net, k);
        if k % 37 == 0 || k % 101 == 0 {
            sometimes.poll(&net, k);
            assert_eq!(sometimes.held(k), every.held(k), "step {k}");
        }
    }
    // A step in the past changes nothing.
    let before = sometimes;
    assert_eq!(sometimes.poll(&net, 10), None);
    assert_eq!(sometimes, before);
}

#[test]
fn draws_are_bit_identical_on_rerun_and_change_with_the_seed() {
    let run = |seed| {
        let net = Network::new(config(40.0, 0.01, 0.05, 0.25, seed), 0.005).unwrap();
        let mut link = Link::new(3, 4);
        let got: Vec<(u64, Delivery)> = (0..4000)
            .filter_map(|k| link.poll(&net, k).map(|d| (k, d)))
            .collect();
        let latency: Vec<u64> = (0..1000)
            .map(|s| net.latency_s(3, 4, s).to_bits())
            .collect();
        (got, latency)
    };
    assert_eq!(run(5), run(5));
    let (a, b) = (run(5), run(6));
    assert_ne!(a.0, b.0);
    assert!(a.1.iter().zip(&b.1).all(|(x, y)| x != y));
}

#[test]
fn links_draw_independently_of_each_other() {
    // Joint losses of two links at q = 0.2: 0.04 of the messages (σ = 27.7 of 2·10⁴); the
    // links of a pair of robots in both directions, two receivers of one sender, two senders to
    // one receiver.
    let net = Network::new(config(100.0, 0.0, 0.1, 0.2, 1), 0.01).unwrap();
    let n = 20_000u64;
    for ((a, b), (c, d)) in [((0, 1), (1, 0)), ((0, 1), (0, 2)), ((0, 2), (1, 2))] {
        let both = (0..n)
            .filter(|&s| net.lost(a, b, s) && net.lost(c, d, s))
            .count() as u64;
        within_binomial("lost on both links", both, n, 0.04);
        // Latency draws: P(U₁ < U₂) = 1/2.
        let below = (0..n)
            .filter(|&s| net.latency_s(a, b, s) < net.latency_s(c, d, s))
            .count() as u64;
        within_binomial("latency below the other link's", below, n, 0.5);
    }
    // Loss and latency of the same message are independent: among delivered messages, the
    // latency is below delay + jitter / 2 half of the time.
    let delivered: Vec<u64> = (0..n).filter(|&s| !net.lost(0, 1, s)).collect();
    let short = delivered
        .iter()
        .filter(|&&s| net.latency_s(0, 1, s) < 0.05)
        .count() as u64;
    within_binomial(
        "short latency when delivered",
        short,
        delivered.len() as u64,
        0.5,
    );
}

#[test]
fn the_history_depth_keeps_the_payload_of_every_held_message_without_loss() {
    let dt = 0.01;
    for c in [
        config(10.0, 0.05, 0.03, 0.0, 2),
        config(100.0, 0.0, 0.2, 0.0, 2),
        config(3.0, 0.013, 0.1, 0.0, 2),
        NetworkConfig::ideal(dt),
    ] {
        let net = Network::new(c, dt).unwrap();
        assert_eq!(max_age_steps(&c, dt), Ok(net.max_age_steps()));
        let mut history = History::new(net.max_age_steps(), 0u64);
        let mut link = Link::new(0, 1);
        let mut oldest = 0;
        for k in 0..20_000 {
            // The sender's payload of step k is the step itself.
            assert_eq!(history.push(k), k);
            link.poll(&net, k);
            if let Some(d) = link.held(k) {
                assert_eq!(
                    history.get(d.send_step),
                    Some(d.send_step),
                    "{c:?} step {k}"
                );
                oldest = oldest.max(d.age_steps);
            }
        }
        // The held message is at most L + ceil(p) - 1 steps old (one step to spare), and
        // that age is reached when the messages are sparse (a period longer than L).
        let bound = net.max_age_steps() as u64 - 2;
        assert!(oldest <= bound, "{c:?}: {oldest}");
        if net.period_steps() > net.max_latency_steps() as f64 {
            assert_eq!(oldest, bound, "{c:?}");
        }
    }
}

#[test]
fn a_history_returns_the_last_depth_steps_only() {
    let mut h = History::new(3, [0.0f64; 2]);
    assert_eq!(h.get(0), None);
    for k in 0..10u64 {
        h.push([k as f64, -(k as f64)]);
        assert_eq!(h.steps(), k + 1);
        assert_eq!(h.get(k), Some([k as f64, -(k as f64)]));
        assert_eq!(h.get(k + 1), None);
        for old in 0..k {
            assert_eq!(h.get(old).is_some(), k - old < 3, "step {old} at {k}");
        }
    }
    h.clear();
    assert_eq!((h.get(9), h.steps(), h.depth()), (None, 0, 3));
    assert_eq!(History::new(0, 1u8).depth(), 1);
}

#[test]
fn a_network_that_needs_too_much_history_is_refused() {
    let e = Network::new(config(100.0, 2e4, 0.0, 0.0, 0), 0.01).unwrap_err();
    assert_eq!(e.field, "delay_s");
    assert!(e.expected.contains("at most 1000000 steps"), "{e}");
    assert_eq!(
        max_age_steps(&config(100.0, 0.0, 0.0, 1.0, 0), 0.01)
            .unwrap_err()
            .field,
        "loss"
    );
}
