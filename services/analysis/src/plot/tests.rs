use super::*;
use crate::summary::tests::{autonomous, drawing, erasing, synthetic, writing};
use shared::task::Letter;

/// Width and height from a PNG's IHDR chunk (after checking the signature).
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    if bytes.len() < 24 || &bytes[..8] != b"\x89PNG\r\n\x1a\n" || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    Some((be(&bytes[16..20]), be(&bytes[20..24])))
}

#[test]
fn plots_every_task_as_a_full_size_png() {
    // Set BILATERAL_KEEP_PLOTS=1 to keep the images for a look.
    let dir = std::env::temp_dir().join(format!("bilateral-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (c, secs) in [
        (drawing(), 3.0),
        (erasing(), 8.0),
        (writing(Letter::B), 15.0),
        (writing(Letter::A), 15.0),
    ] {
        let (s, m) = synthetic(&c, secs);
        let sum = TrialSummary::compute(&s, &m, &c, 42, "lockstep", 5).unwrap();
        let path = dir.join(format!(
            "{}-{}.png",
            c.task(),
            c.to_string().replace([',', '='], "_")
        ));
        plot_trial(&path, &s, &m, &c, &sum).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(png_size(&bytes), Some(SIZE_PX), "{}", path.display());
        assert!(
            bytes.len() > 40_000,
            "{} is only {} bytes",
            path.display(),
            bytes.len()
        );
    }
    if std::env::var_os("BILATERAL_KEEP_PLOTS").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    } else {
        println!("plots kept in {}", dir.display());
    }
}

#[test]
fn an_autonomous_plot_draws_the_model_command_and_its_predictions() {
    let c = erasing();
    let (s, m) = autonomous(&c, 8.0);
    let sum = TrialSummary::compute(&s, &m, &c, 42, "lockstep", 5).unwrap();
    for q in [Quantity::Angle, Quantity::Torque] {
        let (slave, command, predictions) = joint_series(&s, 1, q);
        assert_eq!((slave.len(), command.len()), (s.len(), s.len()));
        // The dashed line is the command, not the idle master.
        let (cmd, master) = match q {
            Quantity::Angle => (s[4000].theta_cmd2, s[4000].theta_m2),
            Quantity::Torque => (s[4000].tau_cmd2, s[4000].tau_m2),
        };
        assert_eq!(command[4000].1, cmd);
        assert_ne!(command[4000].1, master);
        // One dot per 20 ms prediction, at the cycle it applied from.
        assert_eq!(predictions.len(), 400, "{q:?}");
        assert!((predictions[1].0 - 0.020).abs() < 1e-9);
    }
    // A teleoperated trial has no prediction dots.
    let (ts, _) = synthetic(&c, 1.0);
    assert!(joint_series(&ts, 1, Quantity::Angle).2.is_empty());
    let path = std::env::temp_dir().join(format!("bilateral-plot-auto-{}.png", std::process::id()));
    plot_trial(&path, &s, &m, &c, &sum).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(png_size(&bytes), Some(SIZE_PX));
    let _ = std::fs::remove_file(&path);
}

#[test]
fn errors_name_the_file() {
    let c = erasing();
    let (s, m) = synthetic(&c, 1.0);
    let sum = TrialSummary::compute(&s, &m, &c, 0, "x", 5).unwrap();
    let e = plot_trial("/nonexistent-folder/p.png", &s, &m, &c, &sum).unwrap_err();
    assert!(e.to_string().contains("/nonexistent-folder/p.png"), "{e}");
    assert!(matches!(
        plot_trial("/tmp/x.png", &[], &m, &c, &sum),
        Err(PlotError::NoSamples)
    ));
}
