//! Streaming JSON encoders: sequences and maps serialised from iterators without collecting.

use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

/// Serialises `(self.0)()` as a JSON array without collecting it.
pub(super) struct SeqOf<F>(pub(super) F);

impl<F, I> Serialize for SeqOf<F>
where
    F: Fn() -> I,
    I: Iterator,
    I::Item: Serialize,
{
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq((self.0)())
    }
}

/// Serialises `(self.0)()` (key, value pairs) as a JSON object without collecting it.
pub(super) struct MapOf<F>(pub(super) F);

impl<F, I, K, V> Serialize for MapOf<F>
where
    F: Fn() -> I,
    I: Iterator<Item = (K, V)>,
    K: Serialize,
    V: Serialize,
{
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map((self.0)())
    }
}

pub(super) type JsonMap<'b, 'c> =
    serde_json::ser::Compound<'c, &'b mut Vec<u8>, serde_json::ser::CompactFormatter>;

/// Writes one JSON object into `buf`, its entries written by `body`.
pub(super) fn encode_map(
    buf: &mut Vec<u8>,
    body: impl FnOnce(&mut JsonMap<'_, '_>) -> serde_json::Result<()>,
) -> serde_json::Result<()> {
    let mut ser = serde_json::Serializer::new(buf);
    let mut map = ser.serialize_map(None)?;
    body(&mut map)?;
    SerializeMap::end(map)
}
