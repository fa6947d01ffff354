//! PX4's ULog files, read as they are: the logged topics as columns of
//! numbers, and the parameters.
//!
//! A ULog file is a 16-byte header (`ULog` magic, version, start time) and
//! then messages, each a `u16` payload size, a `u8` type and the payload:
//! format definitions (`F`, `topic:type name;type[n] name;…`), information
//! (`I`, `M`), parameters (`P`, `Q`), subscriptions (`A`: a message id for a
//! topic instance), data (`D`: the message id and the fields, packed in the
//! format's order, little-endian), and log strings, sync and dropout markers,
//! which are skipped. The reader follows the format as PX4 documents it
//! ("ULog File Format", docs.px4.io, dev_log/ulog_file_format), and names the
//! columns as pyulog's CSV export does: `timestamp`, `gyro_rad[0]`, a nested
//! topic's fields as `parent.field`. Padding fields (`_padding…`) are read
//! past and not returned; the last field's padding may be cut from a data
//! message, as PX4 logs it.
//!
//! The spec's rules for parsers are kept: a log cut inside its last message
//! (a power loss) is read up to the message before; the flag bits' unknown
//! incompatibilities refuse the log; appended data (the `DATA_APPENDED`
//! flag) is read from the offsets the flag bits give, a message cut by the
//! end of the first part dropped there; unknown message types are skipped.
//!
//! Cost: one pass over the file, `O(file size)`; every column is stored as
//! `f64` (integers up to 2⁵³ exactly, which covers PX4's microsecond
//! timestamps). A topic's layout is flattened once, at its first data
//! message, and bounded by the u16 message size (at most 65535 columns, each
//! name at most 255 bytes), so what a hostile file makes is bounded by the
//! data it holds.
//!
//! The flight logs of both of PX4's layouts read alike: the older
//! `sensor_combined` with the magnetometer and barometer inside, and the
//! current one with `vehicle_magnetometer` and `vehicle_air_data` beside it.
//! Which topics a flight has is the caller's to ask ([`Ulog::topic`]).

use std::collections::HashMap;
use std::fmt;
use std::path::Path;
use std::rc::Rc;

/// What was wrong with a ULog file, and where.
#[derive(Clone, Debug, PartialEq)]
pub struct UlogError {
    /// Byte offset in the file of the message (or header) that is wrong.
    pub offset: usize,
    /// What is wrong there.
    pub kind: UlogErrorKind,
}

/// The kinds of [`UlogError`].
#[derive(Clone, Debug, PartialEq)]
pub enum UlogErrorKind {
    /// The file could not be read (the OS error, as text).
    Io(String),
    /// The file does not start with ULog's magic bytes.
    NotUlog,
    /// The file ends inside its header, or a message is shorter than its
    /// type's fixed part. (A file that ends inside its last message is read
    /// up to the message before, as the spec asks of a parser: a log cut by
    /// a power loss.)
    Truncated,
    /// A format definition that does not parse (its text).
    BadFormat(String),
    /// A field of a type neither built in nor defined by a format.
    UnknownType(String),
    /// A format that contains itself, directly or through others (one of
    /// the formats on the cycle).
    RecursiveFormat(String),
    /// A subscription to a topic no format defines.
    UnknownTopic(String),
    /// A data message for a message id no subscription gave.
    UnknownMessageId(u16),
    /// A data message longer or shorter than its format (the topic).
    SizeMismatch(String),
    /// A parameter or information message that does not parse.
    BadKeyValue,
    /// The flag bits set an incompatibility this reader does not know
    /// (the spec: such a log must not be read).
    IncompatibleFlags,
}

impl fmt::Display for UlogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ULog at byte {}: ", self.offset)?;
        match &self.kind {
            UlogErrorKind::Io(e) => write!(f, "cannot read the file: {e}"),
            UlogErrorKind::NotUlog => write!(f, "not a ULog file (no ULog magic)"),
            UlogErrorKind::Truncated => write!(f, "the header or a message is cut short"),
            UlogErrorKind::BadFormat(s) => write!(f, "format definition `{s}` does not parse"),
            UlogErrorKind::UnknownType(s) => write!(f, "field type `{s}` is not defined"),
            UlogErrorKind::RecursiveFormat(s) => write!(f, "format `{s}` contains itself"),
            UlogErrorKind::UnknownTopic(s) => write!(f, "subscription to `{s}`, which no format defines"),
            UlogErrorKind::UnknownMessageId(id) => write!(f, "data for message id {id}, which no subscription gave"),
            UlogErrorKind::SizeMismatch(s) => write!(f, "a data message of `{s}` does not match its format"),
            UlogErrorKind::BadKeyValue => write!(f, "a parameter or information message does not parse"),
            UlogErrorKind::IncompatibleFlags => write!(f, "the log sets incompatible flags this reader does not know"),
        }
    }
}

impl std::error::Error for UlogError {}

/// The scalar types of ULog fields.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    Bool,
    Char,
}

impl Scalar {
    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "int8_t" => Scalar::I8,
            "uint8_t" => Scalar::U8,
            "int16_t" => Scalar::I16,
            "uint16_t" => Scalar::U16,
            "int32_t" => Scalar::I32,
            "uint32_t" => Scalar::U32,
            "int64_t" => Scalar::I64,
            "uint64_t" => Scalar::U64,
            "float" => Scalar::F32,
            "double" => Scalar::F64,
            "bool" => Scalar::Bool,
            "char" => Scalar::Char,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 | Scalar::Bool | Scalar::Char => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// The value at the start of `b` (at least `size()` bytes).
    fn read(self, b: &[u8]) -> f64 {
        let a = |n: usize| -> [u8; 8] {
            let mut x = [0; 8];
            x[..n].copy_from_slice(&b[..n]);
            x
        };
        match self {
            Scalar::I8 => f64::from(b[0] as i8),
            Scalar::U8 | Scalar::Bool | Scalar::Char => f64::from(b[0]),
            Scalar::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Scalar::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Scalar::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Scalar::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Scalar::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            // 64-bit integers: exact up to 2^53 (microsecond timestamps are)
            Scalar::I64 => i64::from_le_bytes(a(8)) as f64,
            Scalar::U64 => u64::from_le_bytes(a(8)) as f64,
            Scalar::F64 => f64::from_le_bytes(a(8)),
        }
    }
}

/// One flattened column of a topic: where it is in a data message.
#[derive(Clone, Debug)]
struct Column {
    name: String,
    offset: usize,
    scalar: Scalar,
}

/// A format flattened: its columns and its size in bytes.
#[derive(Clone, Debug)]
struct Layout {
    columns: Vec<Column>,
    size: usize,
}

/// What a subscription's message id stands for: a topic instance and its
/// layout (shared by every instance of the topic), flattened at the first
/// data message, so that what a log makes is bounded by the data it holds.
#[derive(Clone, Debug)]
struct Subscription {
    key: (String, u8),
    layout: Option<Rc<Layout>>,
}

/// The longest flattened column name: PX4's are a few dozen characters,
/// and the bound keeps a small malicious file from naming gigabytes.
const MAX_NAME: usize = 255;

/// A topic's data: the columns by name, one value per logged message.
#[derive(Clone, Debug, Default)]
pub struct Topic {
    names: Vec<String>,
    index: HashMap<String, usize>,
    integer: Vec<bool>,
    values: Vec<Vec<f64>>,
}

impl Topic {
    /// The column `name` (pyulog's CSV header name: `gyro_rad[0]`), one
    /// value per message, or `None` when the topic has no such field.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.index.get(name).map(|&i| self.values[i].as_slice())
    }

    /// The column names, in the format's order (padding left out).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Whether column `name` is logged as an integer (`uint32_t`, …) rather
    /// than a float; `None` when the topic has no such column. PX4 changed
    /// some fields' types between versions (`gyro_integral_dt`: `float`
    /// seconds, then `uint32_t` microseconds).
    pub fn is_integer(&self, name: &str) -> Option<bool> {
        self.index.get(name).map(|&i| self.integer[i])
    }

    /// The number of logged messages.
    pub fn len(&self) -> usize {
        self.values.first().map_or(0, Vec::len)
    }

    /// Whether no message of the topic was logged.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A parameter's value: PX4 logs `int32_t` and `float` parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Param {
    /// An integer parameter.
    Int(i32),
    /// A real parameter.
    Float(f32),
}

impl Param {
    /// The value as `f64`.
    pub fn value(self) -> f64 {
        match self {
            Param::Int(i) => f64::from(i),
            Param::Float(x) => f64::from(x),
        }
    }
}

/// A whole ULog file, read: its topics by name and instance, and its
/// parameters (the last value logged for each: PX4 logs changes in flight).
#[derive(Clone, Debug, Default)]
pub struct Ulog {
    /// The log's start time, microseconds (the header's timestamp).
    pub start_us: u64,
    topics: HashMap<(String, u8), Topic>,
    params: HashMap<String, Param>,
}

impl Ulog {
    /// Reads the file at `path`.
    ///
    /// # Errors
    ///
    /// [`UlogError`] naming the byte offset and what is wrong there; an
    /// unreadable file is [`UlogErrorKind::Io`] at offset 0.
    pub fn read(path: impl AsRef<Path>) -> Result<Ulog, UlogError> {
        let bytes = std::fs::read(path.as_ref())
            .map_err(|e| UlogError { offset: 0, kind: UlogErrorKind::Io(e.to_string()) })?;
        Ulog::parse(&bytes)
    }

    /// Reads a ULog file from its bytes.
    ///
    /// # Errors
    ///
    /// As [`Ulog::read`].
    pub fn parse(bytes: &[u8]) -> Result<Ulog, UlogError> {
        const MAGIC: &[u8] = b"ULog\x01\x12\x35";
        let err = |offset, kind| Err(UlogError { offset, kind });
        if bytes.len() < 16 {
            let n = bytes.len().min(MAGIC.len());
            return err(0, if bytes[..n] == MAGIC[..n] { UlogErrorKind::Truncated } else { UlogErrorKind::NotUlog });
        }
        if &bytes[..7] != MAGIC {
            return err(0, UlogErrorKind::NotUlog);
        }
        let mut log =
            Ulog { start_us: u64::from_le_bytes(bytes[8..16].try_into().unwrap_or([0; 8])), ..Ulog::default() };
        let mut formats: HashMap<String, (String, usize)> = HashMap::new();
        let mut layouts: HashMap<String, Rc<Layout>> = HashMap::new();
        let mut subscriptions: HashMap<u16, Subscription> = HashMap::new();
        // offsets where appended data starts (flag bits): a message cut by
        // the end of the first part is dropped there, not read across
        let mut appended: Vec<usize> = Vec::new();
        let mut at = 16;
        while at < bytes.len() {
            let end = appended.iter().copied().find(|&a| a > at).unwrap_or(bytes.len());
            if end - at < 3 {
                at = end;
                continue;
            }
            let size = usize::from(u16::from_le_bytes([bytes[at], bytes[at + 1]]));
            let kind = bytes[at + 2];
            if at + 3 + size > end {
                // cut: by the end of the file (read up to here) or of the
                // part before appended data (go on from the appended data)
                at = end;
                continue;
            }
            let body = &bytes[at + 3..at + 3 + size];
            match kind {
                b'B' if at == 16 => {
                    // compat[8], incompat[8], appended offsets[3] (u64)
                    if body.len() < 40 {
                        return err(at, UlogErrorKind::Truncated);
                    }
                    // incompat bit 0 of byte 0: data appended; any other is unknown
                    if body[8] & !1 != 0 || body[9..16].iter().any(|&b| b != 0) {
                        return err(at, UlogErrorKind::IncompatibleFlags);
                    }
                    if body[8] & 1 == 1 {
                        for k in 0..3 {
                            let o = u64::from_le_bytes(body[16 + 8 * k..24 + 8 * k].try_into().unwrap_or([0; 8]));
                            if o > 0 && (o as usize) < bytes.len() {
                                appended.push(o as usize);
                            }
                        }
                        appended.sort_unstable();
                    }
                }
                b'F' => {
                    let text = String::from_utf8_lossy(body).into_owned();
                    let Some((name, _)) = text.split_once(':') else {
                        return err(at, UlogErrorKind::BadFormat(text));
                    };
                    formats.insert(name.to_string(), (text.clone(), at));
                }
                b'P' => {
                    let (key, value) =
                        key_value(body).ok_or(UlogError { offset: at, kind: UlogErrorKind::BadKeyValue })?;
                    if let Some((ty, name)) = key.split_once(' ') {
                        let param = match (ty, value.len()) {
                            ("int32_t", 4) => Param::Int(i32::from_le_bytes([value[0], value[1], value[2], value[3]])),
                            ("float", 4) => Param::Float(f32::from_le_bytes([value[0], value[1], value[2], value[3]])),
                            _ => return err(at, UlogErrorKind::BadKeyValue),
                        };
                        log.params.insert(name.to_string(), param);
                    } else {
                        return err(at, UlogErrorKind::BadKeyValue);
                    }
                }
                b'A' => {
                    if body.len() < 3 {
                        return err(at, UlogErrorKind::Truncated);
                    }
                    let multi = body[0];
                    let id = u16::from_le_bytes([body[1], body[2]]);
                    let topic = String::from_utf8_lossy(&body[3..]).trim_end_matches('\0').to_string();
                    if !formats.contains_key(&topic) {
                        return err(at, UlogErrorKind::UnknownTopic(topic));
                    }
                    subscriptions.insert(id, Subscription { key: (topic, multi), layout: None });
                }
                b'D' => {
                    if body.len() < 2 {
                        return err(at, UlogErrorKind::Truncated);
                    }
                    let id = u16::from_le_bytes([body[0], body[1]]);
                    let Some(Subscription { key, layout }) = subscriptions.get_mut(&id) else {
                        return err(at, UlogErrorKind::UnknownMessageId(id));
                    };
                    let layout = match layout {
                        Some(l) => Rc::clone(l),
                        None => {
                            let l = flatten(&key.0, &formats, &mut layouts, 0)
                                .map_err(|(offset, kind)| UlogError { offset, kind })?
                                .ok_or(UlogError { offset: at, kind: UlogErrorKind::UnknownTopic(key.0.clone()) })?;
                            *layout = Some(Rc::clone(&l));
                            l
                        }
                    };
                    let payload = &body[2..];
                    // the last field's padding may be cut; a field itself may not
                    let needed = layout.columns.last().map_or(0, |c| c.offset + c.scalar.size());
                    if payload.len() < needed || payload.len() > layout.size {
                        return err(at, UlogErrorKind::SizeMismatch(key.0.clone()));
                    }
                    // a topic's columns are made at its first data message,
                    // so subscriptions alone cost nothing
                    let data = log.topics.entry(key.clone()).or_default();
                    if data.values.len() != layout.columns.len() {
                        data.names = layout.columns.iter().map(|c| c.name.clone()).collect();
                        data.index = data.names.iter().enumerate().map(|(i, n)| (n.clone(), i)).collect();
                        data.integer = layout.columns.iter().map(|c| c.scalar.is_integer()).collect();
                        data.values = vec![Vec::new(); layout.columns.len()];
                    }
                    for (values, c) in data.values.iter_mut().zip(&layout.columns) {
                        values.push(c.scalar.read(&payload[c.offset..]));
                    }
                }
                // information, defaults, removal, log strings, sync and
                // dropout markers: nothing the estimator reads
                _ => {}
            }
            at += 3 + size;
        }
        Ok(log)
    }

    /// The data of `topic`'s instance `multi` (0 for the first), or `None`
    /// when the log has no subscription to it.
    pub fn topic(&self, topic: &str, multi: u8) -> Option<&Topic> {
        self.topics.get(&(topic.to_string(), multi))
    }

    /// The last logged value of parameter `name`, or `None`.
    pub fn param(&self, name: &str) -> Option<Param> {
        self.params.get(name).copied()
    }
}

/// A `P`/`I` message's key (`type name`) and value bytes.
fn key_value(body: &[u8]) -> Option<(String, &[u8])> {
    let n = usize::from(*body.first()?);
    let key = body.get(1..1 + n)?;
    Some((String::from_utf8_lossy(key).into_owned(), &body[1 + n..]))
}

/// The flattened columns of format `topic` and its size in bytes; `None`
/// when no format defines it. Nested formats are flattened as
/// `field.subfield`, arrays as `field[i]`; padding is skipped. Each format is
/// flattened once (`done`); an error names the offset of the format message
/// at fault.
fn flatten(
    topic: &str,
    formats: &HashMap<String, (String, usize)>,
    done: &mut HashMap<String, Rc<Layout>>,
    depth: usize,
) -> Result<Option<Rc<Layout>>, (usize, UlogErrorKind)> {
    if let Some(l) = done.get(topic) {
        return Ok(Some(Rc::clone(l)));
    }
    let Some((text, at)) = formats.get(topic) else { return Ok(None) };
    // PX4's topics nest a few levels; a chain deeper than any message could
    // hold (each level at least a byte) is a cycle
    if depth > 64 {
        return Err((*at, UlogErrorKind::RecursiveFormat(topic.to_string())));
    }
    let bad = || (*at, UlogErrorKind::BadFormat(text.clone()));
    let fields = text.split_once(':').map_or("", |(_, f)| f);
    let mut columns = Vec::new();
    let mut offset = 0;
    // a data message is at most 65535 bytes (its size is a u16), so no
    // format is larger, and none has more columns; checked before the
    // columns are made
    const MAX: usize = u16::MAX as usize;
    for field in fields.split(';').filter(|f| !f.trim().is_empty()) {
        let (ty, name) = field.trim().split_once(' ').ok_or_else(bad)?;
        let (base, count) = match ty.split_once('[') {
            Some((base, n)) => (
                base,
                n.strip_suffix(']')
                    .filter(|n| n.bytes().all(|b| b.is_ascii_digit()))
                    .and_then(|n| n.parse::<usize>().ok())
                    .ok_or_else(bad)?,
            ),
            None => (ty, 1),
        };
        if count > MAX || name.trim() != name || name.is_empty() || name.len() > MAX_NAME {
            return Err(bad());
        }
        let label = |i: usize| if ty.contains('[') { format!("{name}[{i}]") } else { name.to_string() };
        let padding = name.starts_with("_padding");
        if let Some(scalar) = Scalar::parse(base) {
            if offset + count * scalar.size() > MAX {
                return Err(bad());
            }
            for i in 0..count {
                if !padding {
                    columns.push(Column { name: label(i), offset: offset + i * scalar.size(), scalar });
                }
            }
            offset += count * scalar.size();
        } else {
            let inner = flatten(base, formats, done, depth + 1)?
                .ok_or_else(|| (*at, UlogErrorKind::UnknownType(base.to_string())))?;
            if offset + count * inner.size > MAX || columns.len() + count * inner.columns.len() > MAX {
                return Err(bad());
            }
            for i in 0..count {
                for c in &inner.columns {
                    let name = format!("{}.{}", label(i), c.name);
                    if name.len() > MAX_NAME {
                        return Err(bad());
                    }
                    columns.push(Column { name, offset: offset + i * inner.size + c.offset, scalar: c.scalar });
                }
            }
            offset += count * inner.size;
        }
    }
    let l = Rc::new(Layout { columns, size: offset });
    done.insert(topic.to_string(), Rc::clone(&l));
    Ok(Some(l))
}
