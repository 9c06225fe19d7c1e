//! The simulator and the real controller core wired in one process (sensor → controller.step →
//! command → sim.step), as the lockstep mode runs them: demonstrations must succeed by the
//! task judges, and the physics must be sane (arms hold still, forces mirror at the master).
//!
//! Run with `cargo test --release -p bilateral-sim --test closed_loop -- --nocapture` to see
//! the summary numbers (success per condition, sync RMS, forces, master lead).

use analysis::judge::{judge_drawing, judge_erasing, judge_writing, DEMONSTRATION_LETTERS};
use controller::core::{BilateralController, ControllerConfig};
use shared::msg::{BilateralState, WorldSample};
use shared::task::geometry::Ruler;
use shared::task::{Condition, Task};
use sim::{SimConfig, Simulator, TraceMark};

/// One closed-loop trial, recorded.
struct Trial {
    world: Vec<WorldSample>,
    states: Vec<BilateralState>,
    marks: Vec<TraceMark>,
    /// The hand's aim per cycle, m.
    targets: Vec<[f64; 3]>,
    saturated_cycles: usize,
    safe_stop: bool,
}

fn run(config: SimConfig) -> Trial {
    let mut sim = Simulator::new(config).expect("demonstration conditions are reachable");
    let first = sim.sensor();
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &first);
    let n = sim.duration_cycles() as usize;
    let mut world = Vec::with_capacity(n);
    let mut states = Vec::with_capacity(n);
    let mut saturated_cycles = 0;
    let mut targets = Vec::with_capacity(n);
    for _ in 0..n {
        let sample = sim.sensor();
        let out = ctrl.step(&sample);
        states.push(out.state);
        let report = sim.step(&out.command);
        saturated_cycles += usize::from(report.saturated);
        world.push(sim.world());
        let a = sim.operator().target_m();
        targets.push([a.x, a.y, a.z]);
    }
    Trial {
        world,
        states,
        marks: sim.marks().to_vec(),
        targets,
        saturated_cycles,
        safe_stop: ctrl.safe_stop().is_some(),
    }
}

/// Whether the trial succeeded by the shared judges, and why not.
fn judge(condition: &Condition, t: &Trial) -> (bool, String) {
    match *condition {
        Condition::Drawing {
            inclination_deg,
            line,
        } => {
            let v = judge_drawing(&t.marks, &Ruler::new(inclination_deg, line));
            (
                v.success,
                format!("line along edge {:.1} mm", v.line_along_edge_m * 1e3),
            )
        }
        Condition::Erasing { .. } => {
            let x: Vec<f64> = t.world.iter().map(|w| w.slave_tip_m[0]).collect();
            let v = judge_erasing(&x, 1, &t.marks);
            let xs: Vec<String> = v
                .reversals
                .iter()
                .map(|r| format!("{:+.1}", r.x_m * 1e3))
                .collect();
            (
                v.success,
                format!(
                    "{} reversals ({} in band, {} required), running {}, erased {:.0} %: [{}]",
                    v.reversals.len(),
                    v.reversals_in_band,
                    v.reversals_required,
                    v.kept_running,
                    v.erased_fraction * 100.0,
                    xs.join(" ")
                ),
            )
        }
        Condition::Writing { letter, .. } => {
            let v = judge_writing(&t.marks, letter, DEMONSTRATION_LETTERS);
            (
                v.success,
                format!(
                    "{} letters, run {}, {}",
                    v.letters_attempted,
                    v.longest_correct_run,
                    v.first_failure.unwrap_or_default()
                ),
            )
        }
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// RMS distance between master and slave tips, m.
fn sync_rms_m(t: &Trial) -> f64 {
    let s: f64 = t
        .world
        .iter()
        .map(|w| dist(&w.master_tip_m, &w.slave_tip_m).powi(2))
        .sum();
    (s / t.world.len() as f64).sqrt()
}

/// Mean paper normal force while marking, N.
fn mean_marking_force_n(t: &Trial) -> f64 {
    if t.marks.is_empty() {
        return 0.0;
    }
    t.marks.iter().map(|m| m.normal_force_n).sum::<f64>() / t.marks.len() as f64
}

/// Lag (ms) at which the slave's x best matches the master's x: positive = master leads.
fn master_lead_ms(t: &Trial) -> i64 {
    let m: Vec<f64> = t.world.iter().map(|w| w.master_tip_m[0]).collect();
    let s: Vec<f64> = t.world.iter().map(|w| w.slave_tip_m[0]).collect();
    let mut best = (0i64, f64::INFINITY);
    for lag in -50i64..=150 {
        let mut e = 0.0;
        let mut n = 0;
        for (k, sk) in s.iter().enumerate().skip(1000) {
            let j = k as i64 - lag;
            if j >= 0 && (j as usize) < m.len() {
                e += (sk - m[j as usize]).powi(2);
                n += 1;
            }
        }
        let e = e / n.max(1) as f64;
        if e < best.1 {
            best = (lag, e);
        }
    }
    best.0
}

/// Mean |F_op + F_env| and mean |F_env| over the cycles where the slave pushes the paper
/// harder than `min_n`, both low-passed over 50 ms (the hand cannot feel faster), N.
fn force_mirror_n(t: &Trial, min_n: f64) -> (f64, f64) {
    let a = 1.0 / 50.0;
    let (mut op, mut env) = ([0.0; 3], [0.0; 3]);
    let (mut err, mut mag, mut n) = (0.0, 0.0, 0);
    for w in &t.world {
        for i in 0..3 {
            op[i] += a * (w.operator_force_n[i] - op[i]);
            env[i] += a * (w.environment_force_n[i] - env[i]);
        }
        if w.paper_normal_force_n > min_n {
            err += dist(&op, &env.map(|v| -v));
            mag += dist(&env, &[0.0; 3]);
            n += 1;
        }
    }
    (err / n.max(1) as f64, mag / n.max(1) as f64)
}

/// Standard deviation of the high-passed (above ~5 Hz) tip motion, master and slave, m: how
/// noisy each robot's signal is.
fn tip_noise_m(t: &Trial) -> (f64, f64) {
    let hp = |get: &dyn Fn(&WorldSample) -> [f64; 3]| {
        let a = 1.0 / 30.0;
        let mut lp = get(&t.world[0]);
        let mut s = 0.0;
        for w in &t.world {
            let p = get(w);
            let mut d2 = 0.0;
            for i in 0..3 {
                lp[i] += a * (p[i] - lp[i]);
                d2 += (p[i] - lp[i]).powi(2);
            }
            s += d2;
        }
        (s / t.world.len() as f64).sqrt()
    };
    (hp(&|w| w.master_tip_m), hp(&|w| w.slave_tip_m))
}

const SEEDS: u64 = 20;

/// Seeds per condition: [`SEEDS`], or `SIM_SEEDS` when set (for tuning sweeps).
fn seeds() -> u64 {
    std::env::var("SIM_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(SEEDS)
}

fn task_success(task: Task) {
    let seeds = seeds();
    let mut all_ok = true;
    for c in task.demonstration_conditions() {
        let (mut ok, mut sync, mut force, mut lead, mut sat) = (0, 0.0, 0.0, 0.0, 0);
        let mut noise = (0.0, 0.0);
        for seed in 0..seeds {
            let t = run(SimConfig::new(c, seed));
            let (success, why) = judge(&c, &t);
            assert!(
                !t.safe_stop,
                "{c} seed {seed}: controller entered safe stop"
            );
            if success {
                ok += 1;
            } else {
                println!("  FAIL {c} seed {seed}: {why}");
            }
            sync += sync_rms_m(&t) / seeds as f64;
            force += mean_marking_force_n(&t) / seeds as f64;
            lead += master_lead_ms(&t) as f64 / seeds as f64;
            let (nm, ns) = tip_noise_m(&t);
            noise.0 += nm / seeds as f64;
            noise.1 += ns / seeds as f64;
            sat += t.saturated_cycles;
            let _ = &t.states;
        }
        let rate = ok as f64 / seeds as f64;
        println!(
            "{task} {c}: success {ok}/{seeds} ({:.0} %), sync RMS {:.2} mm, marking force {:.2} N, \
             master lead {lead:.0} ms, hf noise master {:.3} / slave {:.3} mm, saturated cycles {sat}",
            rate * 100.0,
            sync * 1e3,
            force,
            noise.0 * 1e3,
            noise.1 * 1e3
        );
        all_ok &= rate >= 0.9;
    }
    assert!(all_ok, "a {task} condition is below 90 % success");
}

#[test]
fn drawing_demonstrations_succeed() {
    task_success(Task::Drawing);
}

#[test]
fn erasing_demonstrations_succeed() {
    task_success(Task::Erasing);
}

/// Four letters in 15 s at each paper height, by the shared judge. The operator writes each
/// stroke leading the pen by the bilateral lag, aims against the pen's outward swing in
/// curves and at stroke ends, watches the pen and corrects across and along the stroke,
/// lands the pen slowly and lifts it clear, and from one letter to the next aims against
/// where the last one ran wide or low (see `operator` and `plan`).
#[test]
fn writing_demonstrations_succeed() {
    task_success(Task::Writing);
}

/// Ablations for diagnosis, e.g. `SIM_ABLATE=drift,tremor,coulomb,mismatch`.
fn ablate(config: &mut SimConfig) {
    let ablate = std::env::var("SIM_ABLATE").unwrap_or_default();
    for what in ablate.split(',').filter(|w| !w.is_empty()) {
        match what {
            "drift" => config.operator.drift_force_n = 0.0,
            "tremor" => config.operator.tremor_rms_m = [0.0, 0.0],
            "force-noise" => config.operator.force_noise_cv = [0.0, 0.0],
            "coulomb" => config.plant.coulomb_friction_nm = [0.0, 0.0],
            "viscous" => config.plant.extra_viscous_nms = [0.0, 0.0],
            "mismatch" => config.plant.mismatch_fraction = 0.0,
            "encoder" => config.plant.encoder_resolution_rad = 0.0,
            "offset" => {
                config.operator.start_offset_m = 0.0;
                config.operator.drawing_start_offset_m = 0.0;
            }
            "direction" => {
                config.operator.direction_error_deg = 0.0;
                config.operator.stroke_direction_error_deg = 0.0;
            }
            "speed" => config.operator.speed_spread = 0.0,
            other => panic!("unknown ablation {other}"),
        }
    }
}

/// First seed of a tuning sweep: `SIM_SEED0`, else 0 (sweep seeds you did not tune on).
fn seed0() -> u64 {
    std::env::var("SIM_SEED0")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

/// The inked strokes of a trial, one line each: first cycle, cycles, ink length, start and
/// end (mm) (`SIM_VERBOSE=2`).
fn describe_strokes(t: &Trial) -> String {
    use analysis::judge::strokes;
    strokes(&t.marks)
        .iter()
        .map(|s| {
            let (a, b) = (s[0], s[s.len() - 1]);
            let len: f64 = s
                .windows(2)
                .map(|w| ((w[1].x_m - w[0].x_m).powi(2) + (w[1].y_m - w[0].y_m).powi(2)).sqrt())
                .sum();
            format!(
                "    c{} n{} {:.1} mm ({:+.1},{:+.1})->({:+.1},{:+.1})\n",
                a.cycle,
                s.len(),
                len * 1e3,
                a.x_m * 1e3,
                a.y_m * 1e3,
                b.x_m * 1e3,
                b.y_m * 1e3
            )
        })
        .collect()
}

/// The farthest any ink lies from the letter's template strokes, m (the outline allows 4 mm).
fn worst_ink_m(t: &Trial, letter: shared::task::Letter) -> (f64, f64, f64) {
    let template = shared::task::geometry::letter_strokes(letter);
    t.marks
        .iter()
        .map(|m| {
            let p = nalgebra::Vector2::new(m.x_m, m.y_m);
            let d = template
                .iter()
                .flat_map(|s| s.windows(2))
                .map(|w| {
                    let ab = w[1] - w[0];
                    let u = ((p - w[0]).dot(&ab) / ab.norm_squared().max(1e-18)).clamp(0.0, 1.0);
                    (w[0] + ab * u - p).norm()
                })
                .fold(f64::INFINITY, f64::min);
            (d, m.x_m, m.y_m)
        })
        .fold((0.0, 0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

/// Tuning aid: per writing condition, the longest run of correct letters and the first
/// failure of each seed (`SIM_SEEDS`, `SIM_SEED0`, `SIM_LETTERS` = A,B, `SIM_HEIGHTS` =
/// 35,55,75).
#[test]
#[ignore]
fn writing_sweep() {
    let seeds = seeds();
    let seed0 = seed0();
    let letters = std::env::var("SIM_LETTERS").unwrap_or_else(|_| "A,B".into());
    let heights = std::env::var("SIM_HEIGHTS").unwrap_or_else(|_| "35,55,75".into());
    let mut total = (0, 0);
    for letter in letters.split(',') {
        for h in heights.split(',') {
            let c = Condition::parse(Task::Writing, &format!("height={h},letter={letter}"))
                .expect("condition");
            let Condition::Writing { letter: l, .. } = c else {
                unreachable!()
            };
            let mut runs = Vec::new();
            let mut ok = 0;
            let mut worst = Vec::new();
            for seed in seed0..seed0 + seeds {
                let mut config = SimConfig::new(c, seed);
                config.duration_s = std::env::var("SIM_DURATION")
                    .ok()
                    .and_then(|v| v.parse().ok());
                ablate(&mut config);
                let t = run(config);
                let v = judge_writing(&t.marks, l, DEMONSTRATION_LETTERS);
                runs.push(v.longest_correct_run);
                let w = worst_ink_m(&t, l);
                worst.push(w.0);
                if std::env::var("SIM_VERBOSE").is_ok_and(|v| v == "3") {
                    println!(
                        "  seed {seed}: worst ink {:.2} mm at ({:+.1}, {:+.1})",
                        w.0 * 1e3,
                        w.1 * 1e3,
                        w.2 * 1e3
                    );
                }
                ok += usize::from(v.success);
                let verbose = std::env::var("SIM_VERBOSE").unwrap_or_default();
                if !v.success && !verbose.is_empty() {
                    println!("  {c} seed {seed}: {}", v.first_failure.unwrap_or_default());
                    if verbose == "2" {
                        print!("{}", describe_strokes(&t));
                    }
                }
            }
            total.0 += ok;
            total.1 += seeds as usize;
            worst.sort_by(f64::total_cmp);
            let q = |f: f64| worst[((worst.len() - 1) as f64 * f) as usize] * 1e3;
            println!(
                "{c}: {ok}/{seeds} worst ink median {:.2} / 90 % {:.2} / max {:.2} mm, runs {runs:?}",
                q(0.5),
                q(0.9),
                q(1.0)
            );
        }
    }
    println!("TOTAL {}/{}", total.0, total.1);
}

#[test]
fn arms_hold_still_without_operator_or_contact() {
    let c = Task::Drawing.demonstration_conditions()[0];
    let mut config = SimConfig::new(c, 7).without_operator();
    config.duration_s = Some(2.0);
    let t = run(config);
    let start = &t.world[0];
    let drift = t
        .world
        .iter()
        .map(|w| {
            dist(&w.master_tip_m, &start.master_tip_m).max(dist(&w.slave_tip_m, &start.slave_tip_m))
        })
        .fold(0.0, f64::max);
    println!(
        "hold still: largest tip drift {:.3} mm over 2 s",
        drift * 1e3
    );
    assert!(drift < 1e-3, "arms drifted {drift} m");
}

#[test]
fn contact_forces_are_mirrored_at_the_master() {
    let c = Task::Erasing.demonstration_conditions()[1];
    let t = run(SimConfig::new(c, 3));
    let (err, mag) = force_mirror_n(&t, 0.3);
    println!(
        "force mirror (erasing): mean |F_env| {mag:.2} N, mean |F_op + F_env| {err:.2} N ({:.0} %)",
        100.0 * err / mag
    );
    assert!(
        err < 0.35 * mag,
        "hand force does not mirror the contact: {err} vs {mag}"
    );
}

#[test]
fn same_seed_same_trial_bit_for_bit() {
    let c = Task::Writing.demonstration_conditions()[1];
    let mut config = SimConfig::new(c, 11);
    config.duration_s = Some(2.0);
    let a = run(config);
    let b = run(config);
    assert!(a.world == b.world && a.marks == b.marks);
    let mut other = config;
    other.seed = 12;
    assert!(run(other).world != a.world);
}

/// Writes one trial as CSV for inspection: `SIM_DUMP_TASK=writing SIM_DUMP_COND=height=55,letter=A
/// SIM_DUMP_SEED=0 cargo test --release -p bilateral-sim --test closed_loop dump -- --ignored`.
#[test]
#[ignore]
fn dump_trial() {
    use std::io::Write;
    let task: Task = std::env::var("SIM_DUMP_TASK")
        .unwrap_or_else(|_| "writing".into())
        .parse()
        .expect("task");
    let cond = Condition::parse(task, &std::env::var("SIM_DUMP_COND").unwrap_or_default())
        .expect("condition");
    let seed = std::env::var("SIM_DUMP_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let mut config = SimConfig::new(cond, seed);
    config.duration_s = std::env::var("SIM_DURATION")
        .ok()
        .and_then(|v| v.parse().ok());
    ablate(&mut config);
    let t = run(config);
    println!("{:?}", judge(&cond, &t));
    let path = std::env::var("SIM_DUMP_OUT").unwrap_or_else(|_| "/tmp/sim_dump.csv".into());
    let mut f = std::fs::File::create(path).expect("dump file");
    writeln!(
        f,
        "cycle,seg,px,py,pz,mx,my,mz,sx,sy,sz,fopx,fopy,fopz,fenvx,fenvy,fenvz,fn,mark,\
         e1,e2,e3,sum1,sum2,sum3,faults,tx,ty,tz,qs1,qs2,qs3,qm1,qm2,qm3"
    )
    .expect("write");
    for ((w, st), a) in t.world.iter().zip(&t.states).zip(&t.targets) {
        let p = w.planned_tip_m;
        let m = w.master_tip_m;
        let s = w.slave_tip_m;
        let o = w.operator_force_n;
        let e = w.environment_force_n;
        writeln!(
            f,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            w.cycle,
            w.plan_segment,
            p[0],
            p[1],
            p[2],
            m[0],
            m[1],
            m[2],
            s[0],
            s[1],
            s[2],
            o[0],
            o[1],
            o[2],
            e[0],
            e[1],
            e[2],
            w.paper_normal_force_n,
            w.marking,
            st.master.theta_rad[0] - st.slave.theta_rad[0],
            st.master.theta_rad[1] - st.slave.theta_rad[1],
            st.master.theta_rad[2] - st.slave.theta_rad[2],
            st.master.tau_nm[0] + st.slave.tau_nm[0],
            st.master.tau_nm[1] + st.slave.tau_nm[1],
            st.master.tau_nm[2] + st.slave.tau_nm[2],
            st.faults,
            a[0],
            a[1],
            a[2],
            st.slave.theta_rad[0],
            st.slave.theta_rad[1],
            st.slave.theta_rad[2],
            st.master.theta_rad[0],
            st.master.theta_rad[1],
            st.master.theta_rad[2]
        )
        .expect("write");
    }
}

/// The lockstep simulator starts each period while the controller computes
/// (`Simulator::prepare`, after the world sample of the instant is taken): the trial must be
/// the one a simulator that never prepares produces, bit for bit, for every task.
#[test]
fn a_period_prepared_early_steps_bit_for_bit_as_one_that_is_not() {
    let bits = |w: &WorldSample| {
        let mut v: Vec<u64> = [
            w.operator_force_n,
            w.environment_force_n,
            w.master_tip_m,
            w.slave_tip_m,
            w.planned_tip_m,
        ]
        .iter()
        .flatten()
        .map(|x| x.to_bits())
        .collect();
        v.extend([w.paper_normal_force_n.to_bits(), u64::from(w.marking)]);
        v
    };
    for task in [Task::Drawing, Task::Erasing, Task::Writing] {
        let c = task.demonstration_conditions()[0];
        let mut config = SimConfig::new(c, 3);
        config.duration_s = Some(4.0);
        let mut plain = Simulator::new(config).unwrap();
        let mut early = Simulator::new(config).unwrap();
        let mut ctrl = BilateralController::new(ControllerConfig::default(), &plain.sensor());
        let mut marking = 0;
        for cycle in 0..plain.duration_cycles() {
            let (a, b) = (plain.sensor(), early.sensor());
            assert_eq!(a, b, "{c}: sensor at cycle {cycle}");
            assert_eq!(
                bits(&plain.world()),
                bits(&early.world()),
                "{c}: world at cycle {cycle}"
            );
            early.prepare();
            let command = ctrl.step(&a).command;
            plain.step(&command);
            early.step(&command);
            marking += usize::from(plain.world().marking != 0);
        }
        assert!(
            marking > 100,
            "{c}: the trial should touch the paper ({marking} cycles)"
        );
        let marks = |s: &Simulator| {
            s.marks()
                .iter()
                .map(|m| [m.x_m.to_bits(), m.y_m.to_bits(), m.normal_force_n.to_bits()])
                .collect::<Vec<_>>()
        };
        assert_eq!(marks(&plain), marks(&early), "{c}: marks");
    }
}

/// The erasing person sweeps wider than planned (the amplitude adaptation), but holds the
/// eraser where it is before the first stroke: scaling the rest position dragged it 7–10 mm
/// to the left in the first 0.1 s, and that drag was the first "reversal" of 17 of the 18
/// demonstrations. The hand's aim stays put until the stroke begins, and the first reversal
/// is the first stroke's, on the right.
#[test]
fn erasing_person_holds_the_eraser_still_before_the_first_stroke() {
    for c in Task::Erasing.demonstration_conditions() {
        for seed in 0..4 {
            let t = run(SimConfig::new(c, seed));
            // Where the eraser rests at the start; the plan holds it there for 0.4 s (the
            // hand aims one lead ahead, so the first 0.3 s).
            let rest = t.world[0].master_tip_m[0];
            for (k, (aim, w)) in t.targets.iter().zip(&t.world).take(300).enumerate() {
                for (what, x) in [
                    ("the hand's aim", aim[0]),
                    ("the master", w.master_tip_m[0]),
                ] {
                    assert!(
                        (x - rest).abs() < 1e-3,
                        "{c} seed {seed}: {what} {:+.1} mm from the rest at cycle {k}",
                        (x - rest) * 1e3
                    );
                }
            }
            let x: Vec<f64> = t.world.iter().map(|w| w.slave_tip_m[0]).collect();
            let v = judge_erasing(&x, 1, &t.marks);
            let first = v.reversals.first().expect("the demonstration reverses");
            assert!(
                first.right && first.x_m > 0.0,
                "{c} seed {seed}: first reversal at {:+.1} mm",
                first.x_m * 1e3
            );
        }
    }
}
