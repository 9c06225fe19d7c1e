use super::*;
use std::process::Command;

/// A fresh folder under the system temp dir, removed on drop (no tempfile dependency needed).
struct TestDir(PathBuf);

impl TestDir {
    fn new(name: &str) -> Self {
        let p =
            std::env::temp_dir().join(format!("bilateral-dataset-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&p);
        fs::create_dir_all(&p).unwrap();
        Self(p)
    }
    fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn sample(i: u64) -> SampleRecord {
    let f = i as f64;
    SampleRecord {
        cycle: 1000 + i,
        time_s: f * 1e-3,
        theta_s1: 0.1 + f,
        tau_m3: -2.5 * f,
        motor_s2: 0.25,
        f_op_z: -1.0,
        tip_s_y: 0.165,
        plan_z: 0.05,
        f_paper: 0.7,
        paper_height_m: 0.055,
        inclination_deg: f64::NAN,
        line_shift_m: f64::NAN,
        mode: 1,
        faults: 8,
        marking: (i % 2) as u32,
        plan_segment: 7,
        ..Default::default()
    }
}

fn same_bits(a: &SampleRecord, b: &SampleRecord) -> bool {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    a.write_le(&mut x);
    b.write_le(&mut y);
    x == y
}

#[test]
fn sample_record_has_the_documented_columns_in_order() {
    let names: Vec<&str> = SampleRecord::FIELDS.iter().map(|f| f.0).collect();
    let mut expected = vec!["cycle", "time_s"];
    let joints = |p: &'static str| [1, 2, 3].map(|j| format!("{p}{j}"));
    let owned: Vec<String> = [
        "theta_s", "dtheta_s", "tau_s", "theta_m", "dtheta_m", "tau_m",
    ]
    .into_iter()
    .chain(["motor_s", "motor_m"])
    .flat_map(joints)
    .chain(
        ["f_op_", "f_env_", "tip_s_", "tip_m_", "plan_"]
            .iter()
            .flat_map(|p| ["x", "y", "z"].map(|a| format!("{p}{a}"))),
    )
    .collect();
    expected.extend(owned.iter().map(String::as_str));
    expected.extend([
        "f_paper",
        "paper_height_m",
        "inclination_deg",
        "line_shift_m",
        "mode",
        "faults",
        "marking",
        "plan_segment",
    ]);
    assert_eq!(SampleRecord::BASE_FIELDS, expected.len());
    let appended: Vec<String> = ["theta_cmd", "dtheta_cmd", "tau_cmd"]
        .into_iter()
        .chain(["theta_pred", "dtheta_pred", "tau_pred"])
        .flat_map(joints)
        .chain(["model_steps".to_string()])
        .collect();
    expected.extend(appended.iter().map(String::as_str));
    assert_eq!(names, expected);
    let base = SampleRecord::BASE_FIELDS;
    assert!(SampleRecord::FIELDS[1..base - 4]
        .iter()
        .all(|f| f.1 == NpyType::F64));
    assert!(SampleRecord::FIELDS[base - 4..base]
        .iter()
        .all(|f| f.1 == NpyType::U32));
    assert_eq!(SampleRecord::FIELDS.last().unwrap().1, NpyType::U64);
}

#[test]
fn roles_name_the_paper_values_in_order() {
    let of = |role: Role| -> Vec<&str> {
        SampleRecord::COLUMNS
            .iter()
            .filter(|c| c.role == role)
            .map(|c| c.name)
            .collect()
    };
    let nine = |robot: &str| -> Vec<String> {
        ["theta", "dtheta", "tau"]
            .iter()
            .flat_map(|q| [1, 2, 3].map(|j| format!("{q}_{robot}{j}")))
            .collect()
    };
    assert_eq!(of(Role::Observation), nine("s"));
    assert_eq!(of(Role::Action), nine("m"));
    let cmd: Vec<String> = ["theta_cmd", "dtheta_cmd", "tau_cmd"]
        .iter()
        .flat_map(|q| [1, 2, 3].map(|j| format!("{q}{j}")))
        .collect();
    assert_eq!(of(Role::Command), cmd);
    // Units follow the quantity, whatever the role.
    for c in SampleRecord::COLUMNS.iter().chain(TraceRecord::COLUMNS) {
        let expected = if c.name.starts_with("dtheta") {
            "rad/s"
        } else if c.name.starts_with("theta") {
            "rad"
        } else if c.name.starts_with("tau") || c.name.starts_with("motor") {
            "N·m"
        } else if c.name.starts_with("f_") || c.name == "normal_force_n" {
            "N"
        } else {
            continue;
        };
        assert_eq!(c.unit, expected, "{}", c.name);
        assert!(!c.description.trim().is_empty(), "{}", c.name);
    }
}

#[test]
fn schema_json_lists_every_field_with_its_type_unit_and_role() {
    let s = schema::schema();
    assert_eq!(s["schema"], schema::SCHEMA);
    assert_eq!(s["control_rate_hz"], 1000.0);
    assert_eq!(s["model_rate_hz"], 50.0);
    for (file, fields) in [
        ("samples.npy", SampleRecord::FIELDS),
        ("trace.npy", TraceRecord::FIELDS),
    ] {
        let listed = s["files"][file]["fields"].as_array().unwrap();
        assert_eq!(listed.len(), fields.len(), "{file}");
        for (f, (name, ty)) in listed.iter().zip(fields) {
            assert_eq!(f["name"], *name);
            assert_eq!(f["dtype"], ty.descr());
            let role = f["role"].as_str().unwrap();
            assert!(s["roles"].get(role).is_some(), "{name}: role {role}");
        }
    }
    let theta_s1 = &s["files"]["samples.npy"]["fields"][2];
    assert_eq!(theta_s1["unit"], "rad");
    assert_eq!(theta_s1["role"], "observation");
    assert_eq!(theta_s1["since_version"], 1);
    assert_eq!(
        s["files"]["samples.npy"]["fields"][49]["name"],
        "theta_cmd1"
    );
    assert_eq!(s["files"]["samples.npy"]["fields"][49]["since_version"], 2);
}

#[test]
fn a_recording_from_before_the_appended_fields_still_reads() {
    let dir = TestDir::new("v1");
    let path = dir.path("samples.npy");
    let base = SampleRecord::BASE_FIELDS;
    let (full, old) = (
        record_size::<SampleRecord>(),
        fields_size(SampleRecord::FIELDS, base),
    );
    let mut data = Vec::new();
    for i in 0..3 {
        let mut r = Vec::new();
        sample(i).write_le(&mut r);
        assert_eq!(r.len(), full);
        data.extend_from_slice(&r[..old]);
    }
    let fields = &SampleRecord::FIELDS[..base];
    let len = header::reserved_len(fields);
    let mut bytes = header::encode(fields, 3, len).unwrap();
    bytes.extend_from_slice(&data);
    fs::write(&path, &bytes).unwrap();
    let back: Vec<SampleRecord> = read_npy(&path).unwrap();
    assert_eq!(back.len(), 3);
    assert_eq!(back[2].cycle, 1002);
    assert_eq!(back[2].tau_m3, -5.0);
    assert_eq!(back[2].plan_segment, 7);
    assert!(back[2].theta_cmd1.is_nan() && back[2].tau_pred3.is_nan());
    assert_eq!(back[2].model_steps, 0);
    // One field short of the first version is refused, naming the missing field.
    let fields = &SampleRecord::FIELDS[..base - 1];
    let mut bytes = header::encode(fields, 0, header::reserved_len(fields)).unwrap();
    bytes.truncate(bytes.len());
    fs::write(&path, &bytes).unwrap();
    let e = read_npy::<SampleRecord>(&path).unwrap_err();
    assert!(e.to_string().contains("'plan_segment'"), "{e}");
}

#[test]
fn rust_layout_equals_file_layout() {
    fn check<R: NpyRecord>(offsets: Vec<usize>) {
        assert_eq!(core::mem::size_of::<R>(), record_size::<R>());
        let mut at = 0;
        for (i, (name, ty)) in R::FIELDS.iter().enumerate() {
            assert_eq!(offsets[i], at, "offset of {name}");
            at += ty.size();
        }
    }
    check::<SampleRecord>(SampleRecord::rust_field_offsets());
    check::<TraceRecord>(TraceRecord::rust_field_offsets());
    assert_eq!(record_size::<SampleRecord>(), 528);
}

#[test]
fn round_trips_through_the_file_and_renames_only_at_finish() {
    let dir = TestDir::new("roundtrip");
    let path = dir.path("samples.npy");
    let mut w = DatasetWriter::<SampleRecord>::create(&path).unwrap();
    let records: Vec<_> = (0..2500).map(sample).collect();
    for r in &records {
        w.append(r).unwrap();
    }
    assert!(
        !path.exists(),
        "the final name must not exist before finish"
    );
    assert!(partial_path(&path).exists());
    assert_eq!(w.finish().unwrap(), 2500);
    assert!(path.exists() && !partial_path(&path).exists());
    let back: Vec<SampleRecord> = read_npy(&path).unwrap();
    assert_eq!(back.len(), records.len());
    assert!(records.iter().zip(&back).all(|(a, b)| same_bits(a, b)));
    let header_len = fs::metadata(&path).unwrap().len() as usize - 2500 * 528;
    assert_eq!(header_len % 64, 0);
}

#[test]
fn an_empty_dataset_is_valid() {
    let dir = TestDir::new("empty");
    let path = dir.path("trace.npy");
    assert_eq!(
        DatasetWriter::<TraceRecord>::create(&path)
            .unwrap()
            .finish()
            .unwrap(),
        0
    );
    assert!(read_npy::<TraceRecord>(&path).unwrap().is_empty());
}

#[test]
fn dropping_an_unfinished_writer_leaves_only_the_partial_file() {
    let dir = TestDir::new("drop");
    let path = dir.path("trace.npy");
    {
        let mut w = DatasetWriter::<TraceRecord>::create(&path).unwrap();
        w.append(&TraceRecord::default()).unwrap();
    }
    assert!(!path.exists());
    assert!(partial_path(&path).exists());
}

#[test]
fn an_unfinished_file_is_readable_up_to_its_last_checkpoint() {
    // A recorder killed after 2 389 records: the .partial header counts the 2 000 of the last
    // checkpoint (all on disk), so NumPy loads them; before, it said 0 records.
    let dir = TestDir::new("checkpoint");
    let path = dir.path("samples.npy");
    let n = 2 * CHECKPOINT_RECORDS + 389;
    {
        let mut w = DatasetWriter::<SampleRecord>::create(&path).unwrap();
        for i in 0..n {
            w.append(&sample(i)).unwrap();
        }
        std::mem::forget(w); // no flush on the way out, as after kill -9
    }
    let bytes = std::fs::read(partial_path(&path)).unwrap();
    let (count, _, data) = crate::header::decode(
        &partial_path(&path),
        &bytes,
        SampleRecord::FIELDS,
        SampleRecord::FIELDS.len(),
    )
    .unwrap();
    assert_eq!(count, 2 * CHECKPOINT_RECORDS);
    assert!(data.len() as u64 >= count * record_size::<SampleRecord>() as u64);
    // And a finished file is exactly as before: the final count, nothing after the records.
    let mut w = DatasetWriter::<SampleRecord>::create(&path).unwrap();
    for i in 0..n {
        w.append(&sample(i)).unwrap();
    }
    assert_eq!(w.finish().unwrap(), n);
    let back: Vec<SampleRecord> = read_npy(&path).unwrap();
    assert_eq!(back.len() as u64, n);
    assert!(same_bits(&back[2100], &sample(2100)));
}

#[test]
fn io_errors_name_the_path_and_the_operation() {
    let dir = TestDir::new("ioerr");
    let path = dir.path("no/such/folder/samples.npy");
    let e = DatasetWriter::<SampleRecord>::create(&path).err().unwrap();
    assert!(matches!(
        e,
        DatasetError::Io {
            op: DatasetOp::Create,
            ..
        }
    ));
    let msg = e.to_string();
    assert!(
        msg.contains("cannot create") && msg.contains("samples.npy.partial"),
        "{msg}"
    );
    let e = read_npy::<SampleRecord>(dir.path("missing.npy")).unwrap_err();
    assert!(e.to_string().starts_with("cannot read") && e.to_string().contains("missing.npy"));
}

fn write_traces(path: &Path, n: u64) {
    let mut w = DatasetWriter::<TraceRecord>::create(path).unwrap();
    for i in 0..n {
        w.append(&TraceRecord {
            cycle: i,
            x_m: i as f64,
            ..Default::default()
        })
        .unwrap();
    }
    w.finish().unwrap();
}

/// Rewrites the header text in place (same length, so the file stays well-formed otherwise).
fn patch_header(path: &Path, from: &str, to: &str) {
    assert_eq!(from.len(), to.len());
    let mut b = fs::read(path).unwrap();
    let at = b
        .windows(from.len())
        .position(|w| w == from.as_bytes())
        .unwrap();
    b[at..at + from.len()].copy_from_slice(to.as_bytes());
    fs::write(path, b).unwrap();
}

#[test]
fn reader_rejects_each_kind_of_mismatch() {
    let dir = TestDir::new("mismatch");
    let p = dir.path("t.npy");

    write_traces(&p, 3);
    let e = read_npy::<SampleRecord>(&p).unwrap_err();
    assert!(matches!(e, DatasetError::DtypeMismatch { .. }), "{e}");
    assert!(e.to_string().contains("'time_s'"), "{e}");

    patch_header(&p, "'x_m', '<f8'", "'x_m', '<f4'");
    let e = read_npy::<TraceRecord>(&p).unwrap_err();
    assert!(e.to_string().contains("field 1"), "{e}");

    write_traces(&p, 3);
    patch_header(&p, "False", "True ");
    assert!(matches!(
        read_npy::<TraceRecord>(&p),
        Err(DatasetError::FortranOrder { .. })
    ));

    write_traces(&p, 3);
    patch_header(&p, "(3,), }", "(3,1),}");
    assert!(matches!(
        read_npy::<TraceRecord>(&p),
        Err(DatasetError::BadShape { .. })
    ));

    write_traces(&p, 3);
    let mut b = fs::read(&p).unwrap();
    b.truncate(b.len() - 1);
    fs::write(&p, &b).unwrap();
    let e = read_npy::<TraceRecord>(&p).unwrap_err();
    assert!(matches!(e, DatasetError::Length { records: 3, .. }), "{e}");

    b[6] = 9;
    fs::write(&p, &b).unwrap();
    assert!(matches!(
        read_npy::<TraceRecord>(&p),
        Err(DatasetError::UnsupportedVersion { major: 9, .. })
    ));

    fs::write(&p, b"PK\x03\x04 not numpy at all").unwrap();
    assert!(matches!(
        read_npy::<TraceRecord>(&p),
        Err(DatasetError::NotNpy { .. })
    ));
}

#[test]
fn numpy_and_pandas_load_the_file_in_one_call() {
    let probe = Command::new("python3")
        .args(["-c", "import numpy"])
        .output();
    if !probe.map(|o| o.status.success()).unwrap_or(false) {
        println!("NOTICE: python3 with numpy not found; skipping the NumPy round-trip test");
        return;
    }
    let dir = TestDir::new("python");
    let path = dir.path("samples.npy");
    let mut w = DatasetWriter::<SampleRecord>::create(&path).unwrap();
    for i in 0..5 {
        w.append(&sample(i)).unwrap();
    }
    w.finish().unwrap();
    let names: Vec<String> = SampleRecord::FIELDS
        .iter()
        .map(|f| format!("'{}'", f.0))
        .collect();
    let script = format!(
        r#"
import sys, math, numpy as np
a = np.load(sys.argv[1])
assert a.shape == (5,), a.shape
assert list(a.dtype.names) == [{names}], a.dtype.names
assert a['cycle'].dtype == np.uint64 and a['mode'].dtype == np.uint32
assert list(a['cycle']) == [1000, 1001, 1002, 1003, 1004]
assert a['theta_s1'][3] == 3.1 and a['tau_m3'][2] == -5.0 and a['f_paper'][0] == 0.7
assert math.isnan(a['inclination_deg'][0]) and a['paper_height_m'][4] == 0.055
assert list(a['marking']) == [0, 1, 0, 1, 0] and a['faults'][1] == 8
try:
    import pandas as pd
except ImportError:
    print("pandas missing: DataFrame check skipped")
else:
    df = pd.DataFrame(a)
    assert df.shape == (5, {ncols}), df.shape
    assert df['plan_segment'].tolist() == [7] * 5
print("ok")
"#,
        names = names.join(", "),
        ncols = SampleRecord::FIELDS.len()
    );
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn reads_a_file_numpy_saved() {
    let dir = TestDir::new("npsave");
    let path = dir.path("np.npy");
    let script = "import sys, numpy as np\n\
        a = np.zeros(4, dtype=[('cycle','<u8'),('x_m','<f8'),('y_m','<f8'),('z_m','<f8'),('normal_force_n','<f8')])\n\
        a['cycle'] = [5, 6, 7, 9]; a['x_m'] = 0.25\n\
        np.save(sys.argv[1], a)";
    let ok = Command::new("python3")
        .args(["-c", script])
        .arg(&path)
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        println!("NOTICE: python3 with numpy not found; skipping the np.save read test");
        return;
    }
    let t: Vec<TraceRecord> = read_npy(&path).unwrap();
    assert_eq!(t.iter().map(|r| r.cycle).collect::<Vec<_>>(), [5, 6, 7, 9]);
    assert!(t.iter().all(|r| r.x_m == 0.25));
}

#[test]
fn a_full_disk_is_told_apart_by_the_exit_status() {
    // /dev/full answers every write with ENOSPC, as a full disk does.
    let dir = TestDir::new("full");
    let path = dir.path("samples.npy");
    std::os::unix::fs::symlink("/dev/full", partial_path(&path)).unwrap();
    let result = DatasetWriter::<SampleRecord>::create(&path).and_then(|mut w| {
        for i in 0..(1 << 12) {
            w.append(&sample(i))?;
        }
        w.finish()
    });
    let e = result.unwrap_err();
    assert!(
        matches!(&e, DatasetError::Io { source, .. } if source.raw_os_error() == Some(libc::ENOSPC)),
        "{e}"
    );
    assert_eq!(
        shared::process::failure_exit_code(&e),
        shared::process::EXIT_NO_SPACE
    );
    let other = DatasetError::NotNpy { path: path.clone() };
    assert_eq!(shared::process::failure_exit_code(&other), 1);
    assert!(shared::process::exit_reason(28).is_some_and(|r| r.contains("no space left")));
}

#[test]
fn a_committer_dataset_is_complete_on_finish_and_its_committer_syncs_it() {
    let dir = TestDir::new("committer");
    let path = dir.path("samples.npy");
    let mut w = DatasetWriter::<SampleRecord>::create(&path)
        .unwrap()
        .durability(Durability::Committer);
    for i in 0..2500 {
        w.append(&sample(i)).unwrap();
    }
    assert_eq!(w.finish().unwrap(), 2500);
    assert!(!partial_path(&path).exists());
    let back: Vec<SampleRecord> = read_npy(&path).unwrap();
    assert_eq!(back.len(), 2500);
    assert!(same_bits(&back[2499], &sample(2499)));
    make_durable(&[path.as_path()]).unwrap();

    let missing = dir.path("trace.npy");
    let e = make_durable(&[path.as_path(), missing.as_path()]).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("fsync") && text.contains("trace.npy"),
        "{text}"
    );
}
