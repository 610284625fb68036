//! Recovery of an MCAP log that was never finished: the temporary file
//! (`.<name>.<random>.part`) that a killed run leaves beside its target.
//!
//! The file is read from its start, record by record, with the `mcap` crate's linear reader,
//! which checks every chunk's CRC before it yields the chunk's records. Every complete record
//! before the first one that is cut or damaged is kept: the header (profile, library), the
//! schemas, the channels, the messages, the metadata and the attachments, in file order, with
//! their ids, sequence numbers and times. They are written into a new MCAP file with a
//! summary section (schemas, channels, statistics, chunk, metadata and attachment indexes) and
//! a footer, which indexed readers (Foxglove, `mcap::Summary`) open. The chunk that was being
//! written when the run stopped has a placeholder header and is left out: with
//! [`super::LogOptions`]'s defaults that is at most 1 MiB of messages or 1 s of the run.
//!
//! One metadata record is added at the end, `recovered`: `from` (the file name of the part),
//! `complete` (`yes` when the part held a whole data section, else `no`) and `cut` (why
//! reading stopped, or `none`). A recovered log has no `/summary` message: the run never
//! finished.

use crate::output::{Where, commit, open_output};
use mcap::records::{Metadata, Record, op};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{Compression, McapError, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Read};
use std::path::{Path, PathBuf};

/// The longest record (bytes, a chunk compressed or not) read: larger ones end the recovery
/// (the writer here makes chunks of about 1 MiB; the placeholder of an unfinished chunk says
/// 2⁶⁴ − 1).
const RECORD_LIMIT: usize = 1 << 30;

/// What [`recover_mcap`] kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapRecovery {
    /// Messages kept, over all channels.
    pub messages: u64,
    /// Every channel kept, by id: its topic and the messages kept on it.
    pub channels: Vec<(u16, String, u64)>,
    /// Schemas kept.
    pub schemas: usize,
    /// Metadata records kept (the `recovered` record added is not counted).
    pub metadata: usize,
    /// Attachments kept.
    pub attachments: usize,
    /// The smallest and largest `log_time` (ns) of the messages kept.
    pub log_time_ns: Option<(u64, u64)>,
    /// Messages left out because their channel (or its schema) was not in the file before
    /// them.
    pub orphans: u64,
    /// Why reading stopped before the end of the data section, in words; `None` when the part
    /// held the whole data section.
    pub cut: Option<String>,
    /// The recovered file.
    pub path: PathBuf,
}

/// Why a part could not be recovered. Every message starts with a file's path.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// The input is not what can be recovered (not a file, not an MCAP log or CSV, no header).
    #[error("{}: expected {expected}, found {found}", path.display())]
    Refused {
        /// The input.
        path: PathBuf,
        /// What was expected.
        expected: &'static str,
        /// What the file holds instead.
        found: String,
    },
    /// The input could not be read.
    #[error("{}: cannot read it: {}", path.display(), io_words(cause))]
    Read {
        /// The input.
        path: PathBuf,
        /// Cause (printed in the message, not chained).
        cause: std::io::Error,
    },
    /// The recovered file could not be written.
    #[error("{}: cannot write the recovered log: {cause}", path.display())]
    Write {
        /// The output.
        path: PathBuf,
        /// Cause, in words.
        cause: String,
    },
}

/// An I/O error in words (no "entity not found").
fn io_words(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        std::io::ErrorKind::IsADirectory => "it is a folder".into(),
        _ => e.to_string(),
    }
}

/// Why the linear reader stopped, in words.
fn cut_words(e: &McapError) -> String {
    match e {
        McapError::UnexpectedEof => {
            "the file ends inside a record (the one being written when the run stopped)".into()
        }
        McapError::RecordTooLarge { opcode, len } if *opcode == op::CHUNK && *len == u64::MAX => {
            "the last chunk is unfinished (the one being written when the run stopped)".into()
        }
        McapError::RecordTooLarge { .. } | McapError::ChunkTooLarge(_) => {
            format!("a record larger than {} MiB (damaged?)", RECORD_LIMIT >> 20)
        }
        McapError::BadChunkCrc { .. } => {
            "a chunk whose CRC does not match its content (the file is damaged from there)".into()
        }
        other => format!("an unreadable record ({other})"),
    }
}

/// Where the top-level records of the MCAP file `file` (of `len` bytes) stop being whole: the
/// offset of the first record that is cut and whether it is a chunk the writer had not
/// finished (its placeholder length, 2⁶⁴ − 1); `None` when every record is whole.
fn cut_tail(file: &mut File, len: u64) -> std::io::Result<Option<(u64, bool)>> {
    use std::io::{Seek, SeekFrom};
    let mut at = mcap::MAGIC.len() as u64;
    let mut head = [0u8; 9];
    while at < len {
        if len - at < 9 {
            return Ok(Some((at, false)));
        }
        file.seek(SeekFrom::Start(at))?;
        file.read_exact(&mut head)?;
        let body = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        if head[0] == op::CHUNK && body == u64::MAX {
            return Ok(Some((at, true)));
        }
        match (at + 9).checked_add(body) {
            Some(end) if end <= len => at = end,
            _ => return Ok(Some((at, false))),
        }
    }
    Ok(None)
}

/// The first bytes of a file, shown to say what it is instead.
pub(crate) fn describe_start(start: &[u8]) -> String {
    if start.is_empty() {
        return "an empty file".into();
    }
    let text: String = start
        .iter()
        .take(16)
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                b as char
            } else {
                '.'
            }
        })
        .collect();
    format!("a file starting with `{text}`")
}

/// Recovers the MCAP log in `part` (the temporary file of a run that did not finish, or any
/// MCAP file, even cut) into a complete, indexed MCAP file at `out`, written beside it and
/// renamed over it when complete (see [`crate::output::open_output`]). See the module
/// documentation for what is kept. `part` is not changed.
pub fn recover_mcap(part: &Path, out: &Path) -> Result<McapRecovery, RecoverError> {
    let read_err = |cause| RecoverError::Read {
        path: part.to_path_buf(),
        cause,
    };
    let mut file = File::open(part).map_err(read_err)?;
    let mut start = Vec::with_capacity(mcap::MAGIC.len());
    (&mut file)
        .take(mcap::MAGIC.len() as u64)
        .read_to_end(&mut start)
        .map_err(read_err)?;
    if start != mcap::MAGIC {
        return Err(RecoverError::Refused {
            path: part.to_path_buf(),
            expected: "an MCAP file (starting with the MCAP magic)",
            found: describe_start(&start),
        });
    }
    let len = file.metadata().map_err(read_err)?.len();
    let tail = cut_tail(&mut file, len).map_err(read_err)?;
    {
        use std::io::{Seek, SeekFrom};
        file.seek(SeekFrom::Start(mcap::MAGIC.len() as u64))
            .map_err(read_err)?;
    }
    // Why the reader stopped, in words: the tail found above when the reader stopped there.
    let words = |e: &McapError| match (e, tail) {
        (
            McapError::UnexpectedEof
            | McapError::UnexpectedEoc
            | McapError::RecordTooLarge { .. }
            | McapError::ChunkTooLarge(_),
            Some((at, unfinished)),
        ) => format!(
            "{} at byte {at} of {len} (the run stopped while writing it)",
            if unfinished {
                "an unfinished chunk"
            } else {
                "a cut record"
            }
        ),
        _ => cut_words(e),
    };
    let write_err = |cause: String| RecoverError::Write {
        path: out.to_path_buf(),
        cause,
    };
    let (target, pending) =
        open_output(out, Where::Beside).map_err(|e| write_err(e.to_string()))?;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let mut writer: Option<Writer<BufWriter<File>>> = None;
    let mut target = Some(target);
    let mut got = McapRecovery {
        messages: 0,
        channels: Vec::new(),
        schemas: 0,
        metadata: 0,
        attachments: 0,
        log_time_ns: None,
        orphans: 0,
        cut: None,
        path: out.to_path_buf(),
    };
    // Channel id -> index in `got.channels`.
    let mut known: BTreeMap<u16, usize> = BTreeMap::new();
    let mcap_err = |e: McapError| write_err(e.to_string());
    let mut complete = false;
    loop {
        let event = match reader.next_event() {
            None => break,
            Some(Err(e)) => {
                got.cut = Some(words(&e));
                break;
            }
            Some(Ok(event)) => event,
        };
        let (opcode, data) = match event {
            LinearReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).map_err(read_err)?;
                reader.notify_read(n);
                continue;
            }
            LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let record = match mcap::parse_record(opcode, data) {
            Ok(r) => r,
            Err(e) => {
                got.cut = Some(words(&e));
                break;
            }
        };
        let rw = match (&mut writer, record) {
            (None, Record::Header(h)) => {
                let file = target.take().expect("one header opens the writer");
                let w = WriteOptions::new()
                    .profile(h.profile)
                    .library(h.library)
                    .compression(Some(Compression::Zstd))
                    .chunk_size(Some(super::LogOptions::default().chunk_size))
                    .use_chunks(true)
                    .create(BufWriter::new(file))
                    .map_err(mcap_err)?;
                writer = Some(w);
                continue;
            }
            (None, other) => {
                return Err(RecoverError::Refused {
                    path: part.to_path_buf(),
                    expected: "an MCAP header record after the magic",
                    found: format!("a record of opcode {:#04x}", other.opcode()),
                });
            }
            (Some(w), record) => (w, record),
        };
        match rw {
            (_, Record::DataEnd(_)) => {
                complete = true;
                break;
            }
            (w, Record::Schema { header, data }) => {
                let added = w.add_schema_with_id(header.id, &header.name, &header.encoding, &data);
                got.schemas += usize::from(added.is_ok());
            }
            (w, Record::Channel(c)) => {
                let added = w.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                );
                if added.is_ok() && !known.contains_key(&c.id) {
                    known.insert(c.id, got.channels.len());
                    got.channels.push((c.id, c.topic.clone(), 0));
                }
            }
            (w, Record::Message { header, data }) => {
                let Some(&k) = known.get(&header.channel_id) else {
                    got.orphans += 1;
                    continue;
                };
                w.write_to_known_channel(&header, &data).map_err(mcap_err)?;
                got.channels[k].2 += 1;
                got.messages += 1;
                let t = header.log_time;
                got.log_time_ns = Some(match got.log_time_ns {
                    None => (t, t),
                    Some((a, b)) => (a.min(t), b.max(t)),
                });
            }
            (w, Record::Metadata(m)) => {
                w.write_metadata(&m).map_err(mcap_err)?;
                got.metadata += 1;
            }
            (w, Record::Attachment { header, data, .. }) => {
                w.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .map_err(mcap_err)?;
                got.attachments += 1;
            }
            // Message indexes, and anything a later MCAP version adds: rebuilt or not ours.
            _ => {}
        }
    }
    if !complete && got.cut.is_none() {
        got.cut = Some("the file ends without a data end record".into());
    }
    let Some(mut w) = writer else {
        return Err(RecoverError::Refused {
            path: part.to_path_buf(),
            expected: "an MCAP header record after the magic",
            found: got.cut.unwrap_or_else(|| "nothing".into()),
        });
    };
    let from = part
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let note = Metadata {
        name: "recovered".into(),
        metadata: BTreeMap::from([
            ("from".to_string(), from),
            (
                "complete".to_string(),
                if complete { "yes" } else { "no" }.to_string(),
            ),
            (
                "cut".to_string(),
                got.cut.clone().unwrap_or_else(|| "none".into()),
            ),
        ]),
    };
    w.write_metadata(&note).map_err(mcap_err)?;
    w.finish().map_err(mcap_err)?;
    let file = w
        .into_inner()
        .into_inner()
        .map_err(|e| write_err(e.into_error().to_string()))?;
    commit(file, pending).map_err(|e| write_err(e.to_string()))?;
    Ok(got)
}
