//! The split's messages as bytes, for a transport: every number as its IEEE 754 bits, so that a
//! decoded message is the encoded one bit for bit.
//!
//! A message is a tag byte (1 measurement, 2 position, 3 command, 4 gradient terms, 5 share,
//! 6 detector sample, 7 detector position, 8 edge test, 9 sensor decision)
//! and its fields in their order of declaration: robot numbers and stages as `u32`, steps as
//! `u64`, reals as `f64` bits, all little-endian; a vector as its x then y; an optional vector
//! as a byte 0 (none) or 1 (some) before it; a list as its `u32` length before its items; a flag
//! as a byte 0 or 1.

use super::{
    BetaShare, Command, DetectorPosition, DetectorSample, EdgeTest, GradientTerms, Measurement,
    Message, PositionBroadcast, SensorDecision,
};
use nalgebra::Vector2;

/// Bytes that are not a message of the split.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WireError {
    /// What was expected at the offset where decoding stopped.
    pub expected: String,
    /// The offset (bytes).
    pub at: usize,
    /// The message's length (bytes).
    pub len: usize,
}

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "a message of the split of {} bytes: expected {} at byte {}",
            self.len, self.expected, self.at
        )
    }
}

impl std::error::Error for WireError {}

/// `msg` as bytes (module docs).
pub fn encode(msg: &Message) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(64));
    match msg {
        Message::Measurement(m) => {
            w.u8(1);
            w.id(m.robot);
            w.u64(m.step);
            w.id(m.stage);
            w.f64(m.t_s);
            w.f64(m.theta_rad);
            w.vec2(m.position_m);
            w.vec2(m.actuator_offset_mps);
            w.vec2(m.origin_m);
            w.id(m.camera_m.len());
            for z in &m.camera_m {
                w.opt_vec2(*z);
            }
        }
        Message::Position(b) => {
            w.u8(2);
            w.id(b.from);
            w.u64(b.step);
            w.id(b.stage);
            w.vec2(b.position_m);
        }
        Message::Command(c) => {
            w.u8(3);
            w.id(c.robot);
            w.u64(c.step);
            w.id(c.stage);
            w.vec2(c.velocity_mps);
            w.f64(c.yaw_rate_rps);
            w.opt_vec2(c.observer_drive_mps);
        }
        Message::Terms(t) => {
            w.u8(4);
            w.id(t.from);
            w.id(t.to);
            w.u64(t.step);
            w.id(t.stage);
            w.u8(u8::from(t.active));
            w.id(t.terms.len());
            for v in &t.terms {
                w.vec2(*v);
            }
        }
        Message::Share(s) => {
            w.u8(5);
            w.id(s.from);
            w.u64(s.step);
            w.id(s.stage);
            w.f64(s.share);
        }
        Message::DetectorSample(s) => {
            w.u8(6);
            w.id(s.robot);
            w.u64(s.step);
            w.f64(s.t_s);
            w.f64(s.theta_rad);
            w.vec2(s.position_m);
            w.vec2(s.displacement_m);
            w.id(s.camera_m.len());
            for z in &s.camera_m {
                w.opt_vec2(*z);
            }
        }
        Message::DetectorPosition(b) => {
            w.u8(7);
            w.id(b.from);
            w.u64(b.step);
            w.vec2(b.position_m);
            w.vec2(b.velocity_mps);
        }
        Message::EdgeTest(t) => {
            w.u8(8);
            w.id(t.from);
            w.id(t.to);
            w.u64(t.step);
            w.f64(t.theta_rad);
            w.id(t.samples as usize);
            w.u8(u8::from(t.fired));
            w.f64(t.statistic);
            w.f64(t.threshold);
            w.vec2(t.residual_sum_m);
        }
        Message::SensorDecision(d) => {
            w.u8(9);
            w.id(d.from);
            w.id(d.to);
            w.u64(d.step);
            w.u8(u8::from(d.sensor_alarm));
            w.u8(u8::from(d.quiet_other));
        }
    }
    w.0
}

/// The message `bytes` encode ([`encode`]).
///
/// # Errors
/// [`WireError`] for an unknown tag, a message cut short, a flag that is not 0 or 1, or bytes
/// left over.
pub fn decode(bytes: &[u8]) -> Result<Message, WireError> {
    let mut r = Reader { b: bytes, at: 0 };
    let msg = match r.u8("a tag")? {
        1 => {
            let robot = r.id()?;
            let step = r.u64()?;
            let stage = r.id()?;
            let t_s = r.f64()?;
            let theta_rad = r.f64()?;
            let position_m = r.vec2()?;
            let actuator_offset_mps = r.vec2()?;
            let origin_m = r.vec2()?;
            let count = r.len(1)?;
            let camera_m = (0..count).map(|_| r.opt_vec2()).collect::<Result<_, _>>()?;
            Message::Measurement(Measurement {
                robot,
                step,
                stage,
                t_s,
                theta_rad,
                position_m,
                actuator_offset_mps,
                origin_m,
                camera_m,
            })
        }
        2 => Message::Position(PositionBroadcast {
            from: r.id()?,
            step: r.u64()?,
            stage: r.id()?,
            position_m: r.vec2()?,
        }),
        3 => Message::Command(Command {
            robot: r.id()?,
            step: r.u64()?,
            stage: r.id()?,
            velocity_mps: r.vec2()?,
            yaw_rate_rps: r.f64()?,
            observer_drive_mps: r.opt_vec2()?,
        }),
        4 => {
            let from = r.id()?;
            let to = r.id()?;
            let step = r.u64()?;
            let stage = r.id()?;
            let active = r.flag()?;
            let count = r.len(16)?;
            let terms = (0..count).map(|_| r.vec2()).collect::<Result<_, _>>()?;
            Message::Terms(GradientTerms {
                from,
                to,
                step,
                stage,
                active,
                terms,
            })
        }
        5 => Message::Share(BetaShare {
            from: r.id()?,
            step: r.u64()?,
            stage: r.id()?,
            share: r.f64()?,
        }),
        6 => {
            let robot = r.id()?;
            let step = r.u64()?;
            let t_s = r.f64()?;
            let theta_rad = r.f64()?;
            let position_m = r.vec2()?;
            let displacement_m = r.vec2()?;
            let count = r.len(1)?;
            let camera_m = (0..count).map(|_| r.opt_vec2()).collect::<Result<_, _>>()?;
            Message::DetectorSample(DetectorSample {
                robot,
                step,
                t_s,
                theta_rad,
                position_m,
                displacement_m,
                camera_m,
            })
        }
        7 => Message::DetectorPosition(DetectorPosition {
            from: r.id()?,
            step: r.u64()?,
            position_m: r.vec2()?,
            velocity_mps: r.vec2()?,
        }),
        8 => Message::EdgeTest(EdgeTest {
            from: r.id()?,
            to: r.id()?,
            step: r.u64()?,
            theta_rad: r.f64()?,
            samples: r.id()? as u32,
            fired: r.flag()?,
            statistic: r.f64()?,
            threshold: r.f64()?,
            residual_sum_m: r.vec2()?,
        }),
        9 => Message::SensorDecision(SensorDecision {
            from: r.id()?,
            to: r.id()?,
            step: r.u64()?,
            sensor_alarm: r.flag()?,
            quiet_other: r.flag()?,
        }),
        _ => return Err(r.error("a tag between 1 and 9", 1)),
    };
    if r.at != bytes.len() {
        return Err(r.error("the message's end", 0));
    }
    Ok(msg)
}

struct Writer(Vec<u8>);

impl Writer {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn id(&mut self, v: usize) {
        // Robot numbers, stages and list lengths of a split stay far below 2^32.
        self.0
            .extend_from_slice(&u32::try_from(v).unwrap_or(u32::MAX).to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn vec2(&mut self, v: Vector2<f64>) {
        self.f64(v.x);
        self.f64(v.y);
    }
    fn opt_vec2(&mut self, v: Option<Vector2<f64>>) {
        match v {
            Some(v) => {
                self.u8(1);
                self.vec2(v);
            }
            None => self.u8(0),
        }
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn error(&self, expected: &str, back: usize) -> WireError {
        WireError {
            expected: expected.to_string(),
            at: self.at - back.min(self.at),
            len: self.b.len(),
        }
    }
    fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], WireError> {
        let bytes = self
            .b
            .get(self.at..self.at + N)
            .and_then(|s| <[u8; N]>::try_from(s).ok())
            .ok_or_else(|| self.error(what, 0))?;
        self.at += N;
        Ok(bytes)
    }
    fn u8(&mut self, what: &str) -> Result<u8, WireError> {
        Ok(self.take::<1>(what)?[0])
    }
    fn flag(&mut self) -> Result<bool, WireError> {
        match self.u8("a flag")? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(self.error("a flag 0 or 1", 1)),
        }
    }
    fn id(&mut self) -> Result<usize, WireError> {
        Ok(u32::from_le_bytes(self.take::<4>("a u32")?) as usize)
    }
    /// A list's length, whose items take at least `item` bytes each (so that a corrupted
    /// length cannot ask for more than the message holds).
    fn len(&mut self, item: usize) -> Result<usize, WireError> {
        let n = self.id()?;
        let left = self.b.len() - self.at;
        if n > left / item.max(1) + 1 {
            return Err(self.error("a list length the message can hold", 4));
        }
        Ok(n)
    }
    fn u64(&mut self) -> Result<u64, WireError> {
        Ok(u64::from_le_bytes(self.take::<8>("a u64")?))
    }
    fn f64(&mut self) -> Result<f64, WireError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn vec2(&mut self) -> Result<Vector2<f64>, WireError> {
        Ok(Vector2::new(self.f64()?, self.f64()?))
    }
    fn opt_vec2(&mut self) -> Result<Option<Vector2<f64>>, WireError> {
        match self.u8("an option flag")? {
            0 => Ok(None),
            1 => Ok(Some(self.vec2()?)),
            _ => Err(self.error("an option flag 0 or 1", 1)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples() -> Vec<Message> {
        let v = |x: f64, y: f64| Vector2::new(x, y);
        vec![
            Message::Measurement(Measurement {
                robot: 3,
                step: 12_345_678_901,
                stage: 2,
                t_s: 0.1 + 0.2,
                theta_rad: -0.0,
                position_m: v(f64::MIN_POSITIVE / 4.0, -1.55),
                actuator_offset_mps: v(f64::NAN, f64::INFINITY),
                origin_m: v(1e300, -1e-300),
                camera_m: vec![
                    Some(v(3.0, 1.0)),
                    None,
                    None,
                    None,
                    Some(v(-0.0, 0.0)),
                    None,
                ],
            }),
            Message::Position(PositionBroadcast {
                from: 0,
                step: 0,
                stage: 0,
                position_m: v(std::f64::consts::PI, -2.0),
            }),
            Message::Command(Command {
                robot: 5,
                step: 7,
                stage: 3,
                velocity_mps: v(0.1, -0.0),
                yaw_rate_rps: 0.019_634_954_084_936_207,
                observer_drive_mps: Some(v(1e-17, 2.0)),
            }),
            Message::Command(Command {
                robot: 5,
                step: 7,
                stage: 3,
                velocity_mps: v(0.1, 0.0),
                yaw_rate_rps: 0.0,
                observer_drive_mps: None,
            }),
            Message::Terms(GradientTerms {
                from: 1,
                to: 4,
                step: 9,
                stage: 1,
                active: true,
                terms: vec![v(1.0, 2.0), v(-3.5, 1e-310)],
            }),
            Message::Terms(GradientTerms {
                from: 1,
                to: 4,
                step: 9,
                stage: 1,
                active: false,
                terms: vec![],
            }),
            Message::Share(BetaShare {
                from: 2,
                step: 1,
                stage: 0,
                share: -7.25e-3,
            }),
            Message::DetectorSample(DetectorSample {
                robot: 2,
                step: 99,
                t_s: 1.0000000000000002,
                theta_rad: -0.0,
                position_m: v(-1.55, 1e-310),
                displacement_m: v(-0.0, 2.5e-4),
                camera_m: vec![Some(v(3.85, -0.01)), None],
            }),
            Message::DetectorSample(DetectorSample {
                robot: 5,
                step: 0,
                t_s: 0.01,
                theta_rad: 0.0,
                position_m: v(0.0, 0.0),
                displacement_m: v(0.0, 0.0),
                camera_m: vec![],
            }),
            Message::DetectorPosition(DetectorPosition {
                from: 4,
                step: 12,
                position_m: v(f64::MAX, -f64::MIN_POSITIVE),
                velocity_mps: v(0.1, -0.0),
            }),
            Message::EdgeTest(EdgeTest {
                from: 1,
                to: 2,
                step: 199,
                theta_rad: 0.3,
                samples: 100,
                fired: true,
                statistic: 1234.5,
                threshold: 271.8,
                residual_sum_m: v(0.2, -0.0),
            }),
            Message::EdgeTest(EdgeTest {
                from: 0,
                to: 1,
                step: 99,
                theta_rad: 0.0,
                samples: 0,
                fired: false,
                statistic: 0.0,
                threshold: 0.0,
                residual_sum_m: v(0.0, 0.0),
            }),
            Message::SensorDecision(SensorDecision {
                from: 2,
                to: 1,
                step: 199,
                sensor_alarm: true,
                quiet_other: false,
            }),
            Message::SensorDecision(SensorDecision {
                from: 2,
                to: 1,
                step: 199,
                sensor_alarm: false,
                quiet_other: true,
            }),
        ]
    }

    #[test]
    fn every_message_decodes_to_itself_bit_for_bit() {
        for msg in samples() {
            let bytes = encode(&msg);
            let back = decode(&bytes).unwrap();
            // NaN != NaN: compare the re-encoding, which holds every number's bits.
            assert_eq!(encode(&back), bytes, "{msg:?}");
            if !format!("{msg:?}").contains("NaN") {
                assert_eq!(back, msg);
            }
        }
    }

    #[test]
    fn bytes_that_are_no_message_are_refused_with_where() {
        for msg in samples() {
            let bytes = encode(&msg);
            for cut in 0..bytes.len() {
                let err = decode(&bytes[..cut]).unwrap_err();
                assert_eq!(err.len, cut);
                assert!(err.at <= cut, "{err}");
            }
            let mut longer = bytes.clone();
            longer.push(0);
            let err = decode(&longer).unwrap_err();
            assert_eq!(
                (err.expected.as_str(), err.at),
                ("the message's end", bytes.len())
            );
        }
        let err = decode(&[10, 0, 0]).unwrap_err();
        assert!(
            err.to_string().contains("a tag between 1 and 9 at byte 0"),
            "{err}"
        );
        // A terms message whose length asks for far more than it holds.
        let mut bytes = encode(&samples()[4]);
        let at = 1 + 4 + 4 + 8 + 4 + 1;
        bytes[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = decode(&bytes).unwrap_err();
        assert_eq!(err.at, at, "{err}");
        // Flags of the detector's messages that are neither 0 nor 1.
        let edge_test = encode(&samples()[10]);
        let flag = 1 + 4 + 4 + 8 + 8 + 4;
        let mut bad = edge_test.clone();
        bad[flag] = 2;
        let err = decode(&bad).unwrap_err();
        assert_eq!((err.expected.as_str(), err.at), ("a flag 0 or 1", flag));
        let mut bad = encode(&samples()[12]);
        let last = bad.len() - 1;
        bad[last] = 7;
        let err = decode(&bad).unwrap_err();
        assert_eq!((err.expected.as_str(), err.at), ("a flag 0 or 1", last));
    }
}
