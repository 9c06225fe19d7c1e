use super::*;
use std::collections::HashMap;

fn join(v: &[&str]) -> String {
    v.join(",")
}

fn good(kind: ModelKind) -> HashMap<String, String> {
    let inl = kind.input_layout();
    let outl = kind.output_layout();
    let units = |l: &[&str]| -> String {
        l.iter()
            .map(|n| {
                if n.starts_with("theta") {
                    "rad"
                } else if n.starts_with("dtheta") {
                    "rad/s"
                } else {
                    "N*m"
                }
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    let zeros = |n: usize| vec!["-1"; n].join(",");
    let ones = |n: usize| vec!["1"; n].join(",");
    let training = if kind == ModelKind::S2m {
        "teacher-forcing"
    } else {
        "autoregressive"
    };
    [
        ("bilateral.contract", "1".to_string()),
        ("bilateral.kind", kind.name().to_string()),
        ("bilateral.training", training.to_string()),
        ("bilateral.ar_reset_steps", "10".to_string()),
        ("bilateral.task", "drawing".to_string()),
        ("bilateral.layers", "6".to_string()),
        ("bilateral.units", "50".to_string()),
        ("bilateral.step_period_s", "0.02".to_string()),
        ("bilateral.input_layout", join(&inl)),
        ("bilateral.output_layout", join(&outl)),
        ("bilateral.input_units", units(&inl)),
        ("bilateral.output_units", units(&outl)),
        ("bilateral.input_min", zeros(inl.len())),
        ("bilateral.input_max", ones(inl.len())),
        ("bilateral.output_min", zeros(outl.len())),
        ("bilateral.output_max", ones(outl.len())),
        ("bilateral.epochs", "120".to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

fn parse(m: &HashMap<String, String>) -> Result<ModelContract, ContractError> {
    let lookup = |k: &str| m.get(k).cloned();
    parse_metadata(Path::new("m.onnx"), &lookup)
}

#[test]
fn every_kind_parses_with_its_layout() {
    for kind in [ModelKind::S2s, ModelKind::S2m, ModelKind::Sm2sm] {
        let c = parse(&good(kind)).unwrap();
        assert_eq!(c.kind, kind);
        assert_eq!(c.n_in(), if kind == ModelKind::Sm2sm { 18 } else { 9 });
        assert_eq!(c.n_out(), c.n_in());
        assert_eq!((c.layers, c.units), (6, 50));
        assert_eq!(c.epochs, Some(120));
        assert_eq!(
            c.prime_steps, 0,
            "absent bilateral.prime_steps means no priming"
        );
    }
}

#[test]
fn prime_steps_are_read_and_bounded() {
    let mut m = good(ModelKind::Sm2sm);
    m.insert("bilateral.prime_steps".into(), "10".into());
    assert_eq!(parse(&m).unwrap().prime_steps, 10);
    for (value, reason) in [
        ("-1", "not a number"),
        ("ten", "not a number"),
        ("51", "at most 50"),
    ] {
        m.insert("bilateral.prime_steps".into(), value.into());
        let e = parse(&m).unwrap_err().to_string();
        assert!(
            e.contains("bilateral.prime_steps") && e.contains(reason),
            "{value}: {e}"
        );
    }
}

#[test]
fn trained_conditions_are_read_and_checked() {
    let mut m = good(ModelKind::Sm2sm);
    assert!(
        parse(&m).unwrap().conditions.is_empty(),
        "absent: every condition"
    );
    m.insert("bilateral.conditions".into(), "letter=A".into());
    let c = parse(&m).unwrap();
    assert_eq!(c.conditions, ["letter=A"]);
    assert!(c.describe().contains("letter=A"), "{}", c.describe());
    for bad in ["letter", "=A", "letter=A,height"] {
        m.insert("bilateral.conditions".into(), bad.into());
        let e = parse(&m).unwrap_err().to_string();
        assert!(
            e.contains("bilateral.conditions") && e.contains("key=value"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn a_missing_key_is_named() {
    let mut m = good(ModelKind::Sm2sm);
    m.remove("bilateral.output_max");
    let e = parse(&m).unwrap_err().to_string();
    assert!(
        e.contains("m.onnx") && e.contains("bilateral.output_max") && e.contains("missing"),
        "{e}"
    );
}

#[test]
fn wrong_values_are_named_with_the_reason() {
    let cases: [(&str, &str, &str); 8] = [
        ("bilateral.kind", "s2x", "expected s2s, s2m or sm2sm"),
        ("bilateral.contract", "2", "contract version 1"),
        ("bilateral.step_period_s", "0.01", "steps every 0.02 s"),
        ("bilateral.layers", "six", "not a number"),
        ("bilateral.input_layout", "theta_s1", "expected \"theta_s1,"),
        (
            "bilateral.input_units",
            "rad",
            "expected \"rad,rad,rad,rad/s",
        ),
        ("bilateral.input_min", "0,0", "2 values, expected 18"),
        (
            "bilateral.output_max",
            "nan,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1",
            "not finite",
        ),
    ];
    for (key, value, reason) in cases {
        let mut m = good(ModelKind::Sm2sm);
        m.insert(key.into(), value.into());
        let e = parse(&m).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains(reason), "{key}: {e}");
    }
}

#[test]
fn inverted_ranges_and_s2m_ar_are_refused() {
    let mut m = good(ModelKind::S2s);
    m.insert("bilateral.output_max".into(), ["-2"; 9].join(","));
    let e = parse(&m).unwrap_err().to_string();
    assert!(e.contains("below min"), "{e}");
    let mut m = good(ModelKind::S2m);
    m.insert("bilateral.training".into(), "autoregressive".into());
    let e = parse(&m).unwrap_err().to_string();
    assert!(e.contains("cannot be trained autoregressively"), "{e}");
}

#[test]
fn graph_shapes_are_checked_per_tensor() {
    let c = parse(&good(ModelKind::S2s)).unwrap();
    let t = |name: &str, shape: &[i64]| TensorInfo {
        name: name.into(),
        is_f32: true,
        shape: shape.to_vec(),
    };
    let inputs = vec![
        t("state_in", &[1, 9]),
        t("h_in", &[6, 1, 50]),
        t("c_in", &[6, 1, 50]),
    ];
    let outputs = vec![
        t("state_out", &[-1, 9]),
        t("h_out", &[6, 1, 50]),
        t("c_out", &[6, 1, 50]),
    ];
    check_graph(&c, &inputs, &outputs).unwrap();

    let mut wrong = inputs.clone();
    wrong[0] = t("state_in", &[1, 7]);
    let e = check_graph(&c, &wrong, &outputs).unwrap_err().to_string();
    assert!(
        e.contains("state_in") && e.contains("[1, 7]") && e.contains("[1, 9]"),
        "{e}"
    );

    let mut wrong = outputs.clone();
    wrong[1] = t("h_out", &[4, 1, 50]);
    let e = check_graph(&c, &inputs, &wrong).unwrap_err().to_string();
    assert!(e.contains("output `h_out`"), "{e}");

    let e = check_graph(&c, &inputs[..2], &outputs)
        .unwrap_err()
        .to_string();
    assert!(e.contains("2 inputs"), "{e}");
}

#[test]
fn a_trained_range_beyond_the_robot_is_refused_naming_the_value_and_the_limit() {
    let limits = shared::params::SafetyLimits::DEFAULT;
    let layout = ModelKind::Sm2sm.output_layout();
    let zeros = vec!["0"; layout.len()].join(",");
    let mut m = good(ModelKind::Sm2sm);
    m.insert("bilateral.output_min".into(), zeros.clone());
    m.insert(
        "bilateral.output_max".into(),
        vec!["0.3"; layout.len()].join(","),
    );
    parse(&m)
        .unwrap()
        .check_robot(&limits)
        .expect("0 … 0.3 is inside every limit");
    for (name, value, says) in [
        ("theta_s1", "1.2", "soft joint limits"),
        ("tau_m2", "0.7", "motor limit"),
    ] {
        let i = layout.iter().position(|n| *n == name).unwrap();
        let mut max: Vec<String> = vec!["0.3".into(); layout.len()];
        max[i] = value.into();
        let mut m = good(ModelKind::Sm2sm);
        m.insert("bilateral.output_min".into(), zeros.clone());
        m.insert("bilateral.output_max".into(), max.join(","));
        let e = parse(&m)
            .unwrap()
            .check_robot(&limits)
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains(says), "{name}: {e}");
    }
}
