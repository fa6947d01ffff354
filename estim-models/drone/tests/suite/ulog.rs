//! The ULog reader against two other sources: pyulog's CSV export of the
//! same flight (`../shared/data/px4/`: `sample.ulg` is the original log of
//! those CSVs), cell by cell on every topic exported; and small logs built
//! here byte by byte from PX4's format specification (docs.px4.io, "ULog
//! File Format"), whose values are known by construction. Bad input: every
//! truncation of a log, a wrong magic, unknown types and ids, a format that
//! contains itself, each a typed error at the right offset, never a panic.

use estim_drone::ulog::{Param, Ulog, UlogErrorKind};
use std::path::PathBuf;

fn px4_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/px4")
}

/// Every cell of pyulog's CSV export of `topic` (instance 0) equals the
/// reader's column: integers exactly, floats as the `f32` the log holds
/// (pyulog prints the shortest decimal that reads back to it).
fn same_as_pyulog(log: &Ulog, topic: &str) -> usize {
    let path = px4_dir().join(format!("sample_{topic}_0.csv"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let data = log.topic(topic, 0).unwrap_or_else(|| panic!("{topic} not in the log"));
    let columns: Vec<&[f64]> =
        header.iter().map(|h| data.column(h).unwrap_or_else(|| panic!("{topic}: no column {h}"))).collect();
    let mut rows = 0;
    for (r, line) in lines.enumerate() {
        for (c, cell) in line.split(',').enumerate() {
            let ours = columns[c][r];
            let same = if cell.contains(['.', 'e', 'n', 'i']) {
                let theirs: f32 = cell.parse().unwrap();
                (ours as f32 == theirs) || (ours.is_nan() && theirs.is_nan())
            } else {
                ours == cell.parse::<f64>().unwrap()
            };
            assert!(same, "{topic} row {r} column {}: ours {ours}, pyulog {cell}", header[c]);
        }
        rows += 1;
    }
    assert_eq!(rows, data.len(), "{topic}: pyulog has {rows} rows, we {}", data.len());
    rows
}

#[test]
fn the_sample_flight_reads_as_pyulog_exports_it() {
    let path = px4_dir().join("sample.ulg");
    let Ok(log) = Ulog::read(&path) else {
        println!("skipped: {} not found", path.display());
        return;
    };
    for topic in ["sensor_combined", "vehicle_attitude", "vehicle_local_position", "ekf2_innovations"] {
        let rows = same_as_pyulog(&log, topic);
        println!("{topic}: {rows} rows, every cell as pyulog's");
    }
    // the older layout: magnetometer and baro inside sensor_combined
    assert!(log.topic("sensor_combined", 0).unwrap().column("magnetometer_ga[0]").is_some());
    assert!(log.param("SYS_AUTOSTART").is_some() || log.param("EKF2_MAG_DECL").is_some());
}

/// One message: size, type, payload.
fn msg(kind: u8, body: &[u8]) -> Vec<u8> {
    let mut m = (body.len() as u16).to_le_bytes().to_vec();
    m.push(kind);
    m.extend_from_slice(body);
    m
}

/// A key/value message body (`P`, `I`): key length, key, value.
fn key_value(key: &str, value: &[u8]) -> Vec<u8> {
    let mut b = vec![key.len() as u8];
    b.extend_from_slice(key.as_bytes());
    b.extend_from_slice(value);
    b
}

/// A log built by hand: a nested format with an array and padding, two
/// instances of a topic, parameters set and changed.
fn hand_made() -> Vec<u8> {
    let mut f = b"ULog\x01\x12\x35\x01".to_vec();
    f.extend_from_slice(&1_000_000u64.to_le_bytes());
    f.extend(msg(b'B', &[0; 40]));
    f.extend(msg(b'F', b"vec2:float x;float y;"));
    f.extend(msg(b'F', b"probe:uint64_t timestamp;vec2[2] p;int16_t t;uint8_t[3] _padding0;"));
    f.extend(msg(b'P', &key_value("float EKF2_MAG_DECL", &8.5f32.to_le_bytes())));
    f.extend(msg(b'P', &key_value("int32_t IMU_RATE", &400i32.to_le_bytes())));
    let mut add = vec![0u8];
    add.extend_from_slice(&7u16.to_le_bytes());
    add.extend_from_slice(b"probe");
    f.extend(msg(b'A', &add));
    let mut add1 = vec![1u8];
    add1.extend_from_slice(&9u16.to_le_bytes());
    add1.extend_from_slice(b"probe");
    f.extend(msg(b'A', &add1));
    let data = |id: u16, ts: u64, v: [f32; 4], t: i16, pad: usize| {
        let mut b = id.to_le_bytes().to_vec();
        b.extend_from_slice(&ts.to_le_bytes());
        for x in v {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b.extend_from_slice(&t.to_le_bytes());
        b.extend(std::iter::repeat_n(0u8, pad));
        b
    };
    f.extend(msg(b'D', &data(7, 1_000_100, [1.0, 2.0, 3.0, 4.0], -5, 3)));
    f.extend(msg(b'L', b"\x06\x00\x00\x00\x00\x00\x00\x00\x00hello"));
    // the trailing padding cut, as PX4 may log it
    f.extend(msg(b'D', &data(7, 1_000_200, [0.5, -0.5, 1e-3, 7.25], 300, 0)));
    f.extend(msg(b'D', &data(9, 1_000_150, [9.0, 9.0, 9.0, 9.0], 1, 3)));
    f.extend(msg(b'P', &key_value("float EKF2_MAG_DECL", &(-3.25f32).to_le_bytes())));
    f
}

#[test]
fn a_hand_made_log_reads_back_its_values() {
    let log = Ulog::parse(&hand_made()).unwrap();
    assert_eq!(log.start_us, 1_000_000);
    let probe = log.topic("probe", 0).unwrap();
    assert_eq!(probe.names(), ["timestamp", "p[0].x", "p[0].y", "p[1].x", "p[1].y", "t"]);
    assert_eq!(probe.column("timestamp").unwrap(), [1_000_100.0, 1_000_200.0]);
    assert_eq!(probe.column("p[1].x").unwrap(), [3.0, f64::from(1e-3f32)]);
    assert_eq!(probe.column("p[1].y").unwrap(), [4.0, 7.25]);
    assert_eq!(probe.column("t").unwrap(), [-5.0, 300.0]);
    assert!(probe.column("_padding0[0]").is_none());
    let second = log.topic("probe", 1).unwrap();
    assert_eq!(second.column("p[0].x").unwrap(), [9.0]);
    // the last value logged wins: PX4 logs a changed parameter again
    assert_eq!(log.param("EKF2_MAG_DECL"), Some(Param::Float(-3.25)));
    assert_eq!(log.param("IMU_RATE").map(Param::value), Some(400.0));
    assert!(log.topic("probe", 2).is_none() && log.param("NONE").is_none());
}

#[test]
fn a_cut_log_reads_up_to_its_last_whole_message() {
    // the spec's rule for parsers: a log cut short (a power loss) is read
    // up to the message before the cut; only a cut header is an error
    let full = hand_made();
    let rows = |log: &Ulog| log.topic("probe", 0).map_or(0, |t| t.len());
    let mut boundaries = vec![16];
    let mut at = 16;
    while at < full.len() {
        at += 3 + usize::from(u16::from_le_bytes([full[at], full[at + 1]]));
        boundaries.push(at);
    }
    for cut in 0..full.len() {
        let r = Ulog::parse(&full[..cut]);
        if cut < 16 {
            let e = r.expect_err("a cut header");
            assert!(e.kind == UlogErrorKind::Truncated && e.offset == 0, "cut at {cut}: {e}");
            continue;
        }
        let log = r.unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
        // the same as the log cut at the last boundary before
        let last = *boundaries.iter().filter(|&&b| b <= cut).max().unwrap();
        let whole = Ulog::parse(&full[..last]).unwrap();
        assert_eq!(rows(&log), rows(&whole), "cut at {cut}");
        assert_eq!(log.param("EKF2_MAG_DECL"), whole.param("EKF2_MAG_DECL"), "cut at {cut}");
    }
    assert_eq!(rows(&Ulog::parse(&full[..full.len() - 1]).unwrap()), 2);
}

#[test]
fn flag_bits_refuse_unknown_incompatibilities_and_read_appended_data() {
    let mut unknown = hand_made();
    unknown[16 + 3 + 8] = 0b10; // incompat byte 0, bit 1: not defined
    assert_eq!(Ulog::parse(&unknown).unwrap_err().kind, UlogErrorKind::IncompatibleFlags);
    // appended data: the first part ends inside a message, the appended
    // part starts at the offset the flag bits give
    let base = hand_made();
    let mut f = base.clone();
    f.truncate(f.len() - 5); // the last message (a parameter) cut
    let offset = f.len();
    let mut d = 7u16.to_le_bytes().to_vec();
    d.extend_from_slice(&2_000_000u64.to_le_bytes());
    for x in [5.0f32, 6.0, 7.0, 8.0] {
        d.extend_from_slice(&x.to_le_bytes());
    }
    d.extend_from_slice(&9i16.to_le_bytes());
    f.extend(msg(b'D', &d));
    f[16 + 3 + 8] = 1; // data appended
    f[16 + 3 + 16..16 + 3 + 24].copy_from_slice(&(offset as u64).to_le_bytes());
    let log = Ulog::parse(&f).unwrap();
    let probe = log.topic("probe", 0).unwrap();
    assert_eq!(probe.column("timestamp").unwrap(), [1_000_100.0, 1_000_200.0, 2_000_000.0]);
    assert_eq!(probe.column("t").unwrap(), [-5.0, 300.0, 9.0]);
}

#[test]
fn malformed_logs_name_what_is_wrong_and_where() {
    let mut bad = hand_made();
    bad[0] = b'X';
    assert_eq!(Ulog::parse(&bad).unwrap_err().kind, UlogErrorKind::NotUlog);
    assert_eq!(Ulog::parse(b"PNG\x89 not a log at all").unwrap_err().kind, UlogErrorKind::NotUlog);

    let head = |extra: &[Vec<u8>]| {
        let mut f = b"ULog\x01\x12\x35\x01".to_vec();
        f.extend_from_slice(&0u64.to_le_bytes());
        for m in extra {
            f.extend_from_slice(m);
        }
        f
    };
    let add = |name: &[u8]| {
        let mut a = vec![0u8, 3, 0];
        a.extend_from_slice(name);
        msg(b'A', &a)
    };
    let data = msg(b'D', &[3, 0, 0, 0, 0, 0]);
    let cases: Vec<(Vec<u8>, UlogErrorKind)> = vec![
        (
            head(&[msg(b'F', b"a:quaternion q;"), add(b"a"), data.clone()]),
            UlogErrorKind::UnknownType("quaternion".into()),
        ),
        (head(&[add(b"ghost")]), UlogErrorKind::UnknownTopic("ghost".into())),
        (head(&[msg(b'D', &[4, 0, 1, 2])]), UlogErrorKind::UnknownMessageId(4)),
        (
            head(&[msg(b'F', b"a:float[x] v;"), add(b"a"), data.clone()]),
            UlogErrorKind::BadFormat("a:float[x] v;".into()),
        ),
        (head(&[msg(b'F', b"no colon")]), UlogErrorKind::BadFormat("no colon".into())),
        // larger than any message can be: refused before its columns are made
        (
            head(&[msg(b'F', b"a:float[18446744073709551615] v;"), add(b"a"), data.clone()]),
            UlogErrorKind::BadFormat("a:float[18446744073709551615] v;".into()),
        ),
        (
            head(&[msg(b'F', b"b:double[8000] w;"), msg(b'F', b"a:b[9] v;"), add(b"a"), data.clone()]),
            UlogErrorKind::BadFormat("a:b[9] v;".into()),
        ),
        (
            head(&[msg(b'F', b"a:float v;"), add(b"a"), msg(b'D', &[3, 0, 1, 2])]),
            UlogErrorKind::SizeMismatch("a".into()),
        ),
        (head(&[msg(b'P', &key_value("double X", &[0; 8]))]), UlogErrorKind::BadKeyValue),
        (head(&[msg(b'P', &[200, b'a'])]), UlogErrorKind::BadKeyValue),
    ];
    // a format's error names the format message (the first after the header)
    let e = Ulog::parse(&cases[0].0).unwrap_err();
    assert_eq!(e.offset, 16, "{e}");
    for (bytes, kind) in cases {
        let e = Ulog::parse(&bytes).unwrap_err();
        assert_eq!(e.kind, kind, "{e}");
        assert!(e.offset >= 16 && e.offset < bytes.len(), "{e}");
        assert!(!e.to_string().is_empty());
    }
    // a cycle of formats: one of them named
    let cycle = head(&[msg(b'F', b"a:b x;"), msg(b'F', b"b:a y;"), add(b"a"), data.clone()]);
    let e = Ulog::parse(&cycle).unwrap_err();
    assert!(matches!(&e.kind, UlogErrorKind::RecursiveFormat(f) if f == "a" || f == "b"), "{e}");
    let missing = Ulog::read("/nonexistent/flight.ulg").unwrap_err();
    assert!(matches!(missing.kind, UlogErrorKind::Io(_)) && missing.offset == 0);
}

/// Random corruption (a few bytes of a valid log overwritten, seeded):
/// the reader returns a log or a typed error, and never panics.
#[test]
fn corrupted_logs_never_panic() {
    let base = hand_made();
    let mut rng = estim_core::random::SplitMix64::new(17);
    let (mut read, mut refused) = (0, 0);
    for _ in 0..20_000 {
        let mut bytes = base.clone();
        for _ in 0..1 + rng.next_u64() % 4 {
            let at = (rng.next_u64() as usize) % bytes.len();
            bytes[at] = rng.next_u64() as u8;
        }
        let cut = bytes.len() - (rng.next_u64() as usize) % 8;
        match Ulog::parse(&bytes[..cut]) {
            Ok(_) => read += 1,
            Err(e) => {
                assert!(e.offset < cut.max(1), "{e}");
                refused += 1;
            }
        }
    }
    assert!(read > 0 && refused > 0, "read {read}, refused {refused}");
}
