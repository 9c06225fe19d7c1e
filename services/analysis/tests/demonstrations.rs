//! What the simulated person's demonstrations carry, measured by `analysis::demonstration`
//! on the simulator and the real controller core stepped in one process (as lockstep runs
//! them): the master leads the slave, and across what holds the slave (paper, ruler) the
//! master fluctuates clearly more. Seeds the operator was never tuned on.
//!
//! `cargo test --release -p bilateral-analysis --test demonstrations -- --ignored --nocapture` prints
//! the ablation table of docs/results/demonstrations.md (each part of the person switched off
//! in turn, 24 drawing and 15 erasing demonstrations each).

use analysis::demonstration::{DemonstrationStats, GroupStats};
use controller::core::{BilateralController, ControllerConfig};
use dataset::SampleRecord;
use shared::task::Task;
use sim::{SimConfig, Simulator};

/// One demonstration's 1 ms records, as the recorder would write them.
fn record(config: SimConfig) -> Vec<SampleRecord> {
    let condition = config.condition;
    let mut sim = Simulator::new(config).expect("demonstration conditions are reachable");
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &sim.sensor());
    let n = sim.duration_cycles() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let world = sim.world();
        let step = ctrl.step(&sim.sensor());
        out.push(SampleRecord::new(
            k as f64 * 1e-3,
            &step.state,
            Some(&world),
            &condition,
        ));
        sim.step(&step.command);
    }
    out
}

/// The set's statistics over `per_condition` seeds from `seed0` per demonstration condition.
fn set(task: Task, seed0: u64, per_condition: u64, tweak: &dyn Fn(&mut SimConfig)) -> GroupStats {
    let mut stats = Vec::new();
    for (i, c) in task.demonstration_conditions().iter().enumerate() {
        for s in 0..per_condition {
            let mut config = SimConfig::new(*c, seed0 + 100 * i as u64 + s);
            tweak(&mut config);
            stats.push(DemonstrationStats::compute(&record(config)).expect("tips are known"));
        }
    }
    GroupStats::of("all", &stats)
}

#[test]
fn drawing_master_leads_and_fluctuates_across_the_restraint() {
    let g = set(Task::Drawing, 9001, 2, &|_| {});
    println!("{}", g.line());
    let lead = g.median_master_lead_s.unwrap();
    assert!(lead > 0.005, "the master leads by {lead} s");
    let ratio = g.median_restrained_fluctuation_ratio.unwrap();
    assert!(ratio >= 1.5, "master / slave across the restraint {ratio}");
}

#[test]
fn erasing_master_leads_by_tens_of_ms() {
    let g = set(Task::Erasing, 9001, 1, &|_| {});
    println!("{}", g.line());
    let lead = g.median_master_lead_s.unwrap();
    assert!((0.02..0.2).contains(&lead), "the master leads by {lead} s");
}

#[test]
#[ignore = "an ablation study for the docs (about a minute)"]
fn ablation_table() {
    type Tweak = Box<dyn Fn(&mut SimConfig)>;
    let rows: Vec<(&str, Tweak)> = vec![
        ("the person as shipped", Box::new(|_| {})),
        (
            "no tremor",
            Box::new(|c| c.operator.tremor_rms_m = [0.0, 0.0]),
        ),
        (
            "no force-regulation noise",
            Box::new(|c| c.operator.force_noise_cv = [0.0, 0.0]),
        ),
        ("no drift", Box::new(|c| c.operator.drift_force_n = 0.0)),
        (
            "no direction error",
            Box::new(|c| {
                c.operator.direction_error_deg = 0.0;
                c.operator.stroke_direction_error_deg = 0.0;
            }),
        ),
        (
            "no start offset",
            Box::new(|c| {
                c.operator.start_offset_m = 0.0;
                c.operator.drawing_start_offset_m = 0.0;
            }),
        ),
        (
            "no speed spread",
            Box::new(|c| c.operator.speed_spread = 0.0),
        ),
        (
            "reaction delay 0",
            Box::new(|c| c.operator.reaction_delay_s = [0.0, 0.0]),
        ),
        (
            "tremor ×2",
            Box::new(|c| c.operator.tremor_rms_m = [50e-6, 120e-6]),
        ),
    ];
    println!(
        "| variant | drawing lead, ms | drawing fluctuation ratio | across the restraint | above 5 Hz | erasing lead, ms |"
    );
    println!("|---|---|---|---|---|---|");
    let f = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.2}"));
    let ms = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{:+.0}", v * 1e3));
    for (name, tweak) in &rows {
        let d = set(Task::Drawing, 5001, 8, tweak.as_ref());
        let e = set(Task::Erasing, 5001, 5, tweak.as_ref());
        println!(
            "| {name} | {} | {} | {} | {} | {} |",
            ms(d.median_master_lead_s),
            f(d.median_fluctuation_ratio),
            f(d.median_restrained_fluctuation_ratio),
            f(d.median_high_frequency_ratio),
            ms(e.median_master_lead_s)
        );
    }
}
