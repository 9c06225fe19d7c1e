//! Runs each section, turns what it measured into rows (ours, baseline, ratio), and writes the
//! table, `bench.json` and the PNGs. A section that cannot run says why and the rest go on.

use crate::exchange::{self, Kind, Measured};
use crate::report::{render, Entry, Metric, Row};
use crate::{e2e, infer, lstm, plot, throughput, wake, Args};
use anyhow::Context;
use shared::task::Task;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One section's body: appends rows and notes.
type Section<'a> = &'a mut dyn FnMut(&mut Vec<Row>, &mut Vec<String>) -> anyhow::Result<()>;

fn repo_root() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    p.canonicalize().unwrap_or(p)
}

fn bin_dir(args: &Args) -> PathBuf {
    if let Some(d) = &args.bin_dir {
        return d.clone();
    }
    let exe = std::env::current_exe().unwrap_or_default();
    match exe.parent() {
        Some(d) if d.join("bilateral").is_file() => d.to_path_buf(),
        _ => repo_root().join("target/release"),
    }
}

fn first_line(path: &str, key: &str) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("?")
        .trim()
        .to_string()
}

fn machine() -> serde_json::Value {
    let proc = |p: &str| {
        std::fs::read_to_string(p)
            .unwrap_or_default()
            .trim()
            .to_string()
    };
    serde_json::json!({
        "cpu": first_line("/proc/cpuinfo", "model name"),
        "nproc": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        "kernel": proc("/proc/sys/kernel/osrelease"),
        "kernel_version": proc("/proc/sys/kernel/version"),
        "loadavg_start": std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim(),
    })
}

fn ipc(
    quick: bool,
    rows: &mut Vec<Row>,
    raw: &mut serde_json::Map<String, serde_json::Value>,
) -> anyhow::Result<()> {
    let n = if quick { 3_000 } else { 20_000 };
    for pinned in [true, false] {
        let tag = if pinned { "pinned 0/1" } else { "unpinned" };
        let mut m: Vec<(Kind, Measured)> = Vec::new();
        for k in Kind::ALL {
            let r = exchange::measure(k, n, 1_000, pinned)
                .with_context(|| format!("{} {tag}", k.as_str()))?;
            raw.insert(format!("{} {tag}", k.as_str()), serde_json::to_value(r)?);
            m.push((k, r));
        }
        let get = |k: Kind| {
            m.iter()
                .find(|(x, _)| *x == k)
                .map(|(_, r)| *r)
                .expect("measured")
        };
        let name = |k: Kind, what: &str| {
            let t = match k {
                Kind::IoxHandoff => "iceoryx2 blackboard handoff, busy-poll (lockstep)",
                Kind::IoxPoll => "iceoryx2 publish-subscribe, busy-poll (lockstep before)",
                Kind::IoxEvent => "iceoryx2 + event (realtime, lead 0)",
                Kind::IoxPhased => "iceoryx2 phased (realtime, as deployed)",
                Kind::Uds => "Unix datagram socket, blocking",
                Kind::UdsSpin => "Unix datagram socket, polled",
                Kind::Pipe => "pipe pair, blocking",
            };
            format!("{t}, {what}, {tag}")
        };
        let lost = |a: Measured, b: Measured| {
            if a.lost + b.lost > 0 {
                format!("lost replies: {} / {}", a.lost, b.lost)
            } else {
                String::new()
            }
        };
        for (ours, base) in [
            (Kind::IoxHandoff, Kind::IoxPoll),
            (Kind::IoxHandoff, Kind::Uds),
            (Kind::IoxPoll, Kind::Uds),
            (Kind::IoxPoll, Kind::UdsSpin),
            (Kind::IoxPoll, Kind::Pipe),
            (Kind::IoxPhased, Kind::Uds),
            (Kind::IoxPhased, Kind::UdsSpin),
            (Kind::IoxPhased, Kind::Pipe),
            (Kind::IoxEvent, Kind::Uds),
            (Kind::IoxEvent, Kind::Pipe),
        ] {
            let (a, b) = (get(ours), get(base));
            rows.push(
                Row::new(
                    "ipc",
                    Entry::lat(name(ours, "round trip"), a.round_trip),
                    Entry::lat(name(base, "round trip"), b.round_trip),
                    Metric::P50,
                    "µs",
                )
                .note(lost(a, b)),
            );
        }
        // Not a transport to choose instead: the hardware's floor, so the row says how much of
        // a lockstep cycle's handoff is iceoryx2's (issue 18).
        let floor = exchange::cross_core_floor(n, 1_000, pinned)
            .with_context(|| format!("cross-core floor {tag}"))?;
        raw.insert(
            format!("cross-core floor {tag}"),
            serde_json::to_value(floor)?,
        );
        for ours in [Kind::IoxHandoff, Kind::IoxPoll] {
            rows.push(Row::new(
                "ipc",
                Entry::lat(name(ours, "round trip"), get(ours).round_trip),
                Entry::lat(
                    format!("cross-core floor: two threads, an atomic each way, round trip, {tag}"),
                    floor,
                ),
                Metric::P50,
                "µs",
            ));
        }
        let (a, b) = (get(Kind::IoxHandoff), get(Kind::IoxPoll));
        rows.push(Row::new(
            "ipc",
            Entry::lat(
                name(Kind::IoxHandoff, "one way sensor→controller"),
                a.one_way,
            ),
            Entry::lat(name(Kind::IoxPoll, "one way sensor→controller"), b.one_way),
            Metric::P50,
            "µs",
        ));
        let (a, b) = (get(Kind::IoxPoll), get(Kind::Uds));
        rows.push(Row::new(
            "ipc",
            Entry::lat(name(Kind::IoxPoll, "one way sensor→controller"), a.one_way),
            Entry::lat(name(Kind::Uds, "one way sensor→controller"), b.one_way),
            Metric::P50,
            "µs",
        ));
        for ours in [Kind::IoxPhased, Kind::IoxEvent] {
            let (a, b) = (get(ours), get(Kind::Uds));
            rows.push(Row::new(
                "ipc",
                Entry::lat(name(ours, "one way sensor→controller"), a.one_way),
                Entry::lat(name(Kind::Uds, "one way sensor→controller"), b.one_way),
                Metric::P50,
                "µs",
            ));
        }
    }
    Ok(())
}

fn wake_up(quick: bool, rows: &mut Vec<Row>, notes: &mut Vec<String>) -> anyhow::Result<()> {
    let cycles = if quick { 3_000 } else { 20_000 };
    let cyclic = match wake::install_cyclictest() {
        Ok(p) => Some(p),
        Err(why) => {
            notes.push(format!("cyclictest rows skipped: {why}"));
            None
        }
    };
    for loaded in [false, true] {
        let load = if loaded {
            Some(wake::start_load(1)?)
        } else {
            None
        };
        let tag = if loaded { "core 1 busy" } else { "idle" };
        let result = (|| -> anyhow::Result<()> {
            let (ours, missing) = wake::ours(cycles, 0, false)?;
            let (ours_dma, _) = wake::ours(cycles, 0, true)?;
            let ours = Entry::lat(format!("controller loop (FIFO 80, core 0), {tag}"), ours);
            let ours_dma = Entry::lat(
                format!("controller loop + cpu_dma_latency=0, {tag}"),
                ours_dma,
            );
            let note = missing.join("; ");
            let Some(bin) = &cyclic else {
                let none = Entry::lat("cyclictest (not installed)", Default::default());
                rows.push(Row::new("wake-up", ours, none, Metric::P99, "µs").note(note));
                return Ok(());
            };
            let base = wake::cyclictest(bin, cycles, 0, false)?;
            let laptop = wake::cyclictest(bin, cycles, 0, true)?;
            let base = Entry::lat(format!("cyclictest -p80 -i1000 -a0 -m, {tag}"), base);
            let laptop = Entry::lat(format!("cyclictest … --laptop, {tag}"), laptop);
            rows.push(
                Row::new("wake-up", ours.clone(), base.clone(), Metric::P99, "µs").note(
                    "cyclictest holds /dev/cpu_dma_latency at 0 while it runs; our loop does not",
                ),
            );
            rows.push(
                Row::new("wake-up", ours, laptop, Metric::P99, "µs")
                    .note("--laptop: cyclictest leaves cpu_dma_latency alone, as our loop does"),
            );
            rows.push(Row::new("wake-up", ours_dma, base, Metric::P99, "µs").note(note));
            Ok(())
        })();
        if let Some(mut l) = load {
            let _ = l.kill();
            let _ = l.wait();
        }
        result?;
    }
    Ok(())
}

fn inference(quick: bool, rows: &mut Vec<Row>, notes: &mut Vec<String>) -> anyhow::Result<()> {
    let steps = if quick { 500 } else { 2_000 };
    let lib = ort_library()?;
    let env = inference::session::environment(&lib)?;
    let models = repo_root().join("services/bench/models");
    for layers in [2, 4, 6] {
        let path = models.join(format!("lstm-{layers}x50.onnx"));
        let mut nal = lstm::Lstm::load(&path)?;
        let (n_in, n_out, shape) = (nal.n_in(), nal.n_out(), nal.shape());
        let state = shape.0 * shape.1;
        let mut ort = infer::Ort::load(&env, &path, shape, 1, false)?;
        let mut tract = infer::TractEngine::load(&path, shape)?;
        let d_tract = infer::max_diff(&mut ort, &mut tract, n_in, n_out, state)?;
        let d_nal = infer::max_diff(&mut ort, &mut nal, n_in, n_out, state)?;
        let eq = |d: f32| {
            format!(
                "max |diff| vs ONNX Runtime over 20 chained steps {d:.1e}{}",
                if d <= 1e-5 {
                    " (equal to 1e-5)"
                } else {
                    " — NOT EQUAL to 1e-5"
                }
            )
        };
        let t_ort = infer::time(&mut ort, n_in, n_out, state, steps)?;
        let t_tract = infer::time(&mut tract, n_in, n_out, state, steps)?;
        let t_nal = infer::time(&mut nal, n_in, n_out, state, steps)?;
        let ours = || {
            Entry::lat(
                format!("ONNX Runtime {layers}x50 (1 thread, no spin)"),
                t_ort,
            )
        };
        rows.push(
            Row::new(
                "inference",
                ours(),
                Entry::lat(format!("tract {layers}x50"), t_tract),
                Metric::P50,
                "µs",
            )
            .note(eq(d_tract)),
        );
        rows.push(
            Row::new(
                "inference",
                ours(),
                Entry::lat(format!("nalgebra LSTM {layers}x50"), t_nal),
                Metric::P50,
                "µs",
            )
            .note(eq(d_nal)),
        );
        if layers == 6 {
            for (threads, spin) in [(2, false), (2, true), (1, true)] {
                let mut o = infer::Ort::load(&env, &path, shape, threads, spin)?;
                let t = infer::time(&mut o, n_in, n_out, state, steps)?;
                rows.push(Row::new(
                    "inference",
                    ours(),
                    Entry::lat(
                        format!("ONNX Runtime 6x50, intra_threads={threads} spinning={spin}"),
                        t,
                    ),
                    Metric::P99,
                    "µs",
                ));
            }
        }
    }
    notes.push(format!("ONNX Runtime library: {}", lib.display()));
    Ok(())
}

/// `$ORT_DYLIB_PATH`, else the ONNX Runtime library `onnx/setup.sh` put into `.venv`.
fn ort_library() -> anyhow::Result<PathBuf> {
    inference::session::find_library(None)
        .filter(|p| p.is_file())
        .or_else(venv_ort)
        .context("ONNX Runtime not found: `bash onnx/setup.sh` or ORT_DYLIB_PATH")
}

/// The ONNX Runtime library `onnx/setup.sh` put into the repository's `.venv`.
fn venv_ort() -> Option<PathBuf> {
    let lib = repo_root().join(".venv/lib");
    for py in std::fs::read_dir(lib).ok()?.flatten() {
        let capi = py.path().join("site-packages/onnxruntime/capi");
        for f in std::fs::read_dir(capi).into_iter().flatten().flatten() {
            if f.file_name()
                .to_string_lossy()
                .starts_with("libonnxruntime.so.")
            {
                return Some(f.path());
            }
        }
    }
    None
}

fn end_to_end(quick: bool, bins: &Path, rows: &mut Vec<Row>) -> anyhow::Result<()> {
    let model = repo_root().join("services/inference/tests/fixtures/hold.onnx");
    let seconds = if quick { 2.0 } else { 5.0 };
    let ort = ort_library()?;
    // As deployed (the hardware's default phase lead), and with the hardware reading right
    // after it writes the torques (phase_lead_us = 0), so a sample waits for the next tick.
    let r = e2e::measure(bins, &model, &ort, seconds, None)?;
    let unphased = e2e::measure(bins, &model, &ort, seconds, Some(0.0))?;
    let lead_us = driver_kit::DEFAULT_PHASE_LEAD_NS as f64 / 1e3;
    let stale = |e: &e2e::EndToEnd| {
        let ticks = match e.ticks_stale {
            Some((ticks, stale)) => format!(
                "{stale} of {ticks} ticks without a fresh sample ({:.2} %)",
                100.0 * stale as f64 / ticks.max(1) as f64
            ),
            None => "stale ticks unknown".into(),
        };
        if e.completed {
            ticks
        } else {
            format!("{ticks}, trial refused by the recorder (a watchdog gap)")
        }
    };
    rows.push(
        Row::new(
            "end to end",
            Entry::lat(
                format!("sample age at the controller tick that stepped it, lead {lead_us:.0} µs"),
                r.sample_age_at_tick,
            ),
            Entry::lat(
                "the same, hardware reading right after the torques (lead 0)",
                unphased.sample_age_at_tick,
            ),
            Metric::P50,
            "µs",
        )
        .note(format!("{}; lead 0: {}", stale(&r), stale(&unphased))),
    );
    rows.push(
        Row::new(
            "end to end",
            Entry::lat(
                format!("sensor timestamp → its motor command (probe on command-ready), lead {lead_us:.0} µs"),
                r.sensor_to_command,
            ),
            Entry::lat(
                "the same, lead 0",
                unphased.sensor_to_command,
            ),
            Metric::P99,
            "µs",
        )
        .note(match r.controller_compute {
            Some(c) => format!(
                "includes the probe's own wake-up; controller compute (wake → sent) p50 {:.1} / p99 {:.1} µs",
                c.p50, c.p99
            ),
            None => String::new(),
        }),
    );
    rows.push(Row::new(
        "end to end",
        Entry::lat(
            "model state timestamp → ModelCommand published",
            r.state_to_model_command,
        ),
        Entry::value("the 20 ms model period (deadline)", 20_000.0),
        Metric::P99,
        "µs",
    ));
    // The real controller binary's wake-up in that run, against cyclictest run right after on
    // the same core, period and priority with the other core busy (as the run's hardware,
    // inference and recorder kept it).
    if let Some(bin) = wake::cyclictest_path() {
        let mut load = wake::start_load(1)?;
        let cycles = r.controller_wake.map_or(1000, |w| w.count.max(1000));
        let cyclic = wake::cyclictest(&bin, cycles, e2e::CONTROLLER_CPU, false);
        let _ = load.kill();
        let _ = load.wait();
        let cyclic = cyclic?;
        for (run, what) in [
            (&r, format!("lead {lead_us:.0} µs")),
            (&unphased, "lead 0".to_string()),
        ] {
            let Some(wake) = run.controller_wake else {
                continue;
            };
            rows.push(
                Row::new(
                    "wake-up",
                    Entry::lat(
                        format!(
                            "bilateral-controller in the realtime run, {what} (core {}, FIFO 80)",
                            e2e::CONTROLLER_CPU
                        ),
                        wake,
                    ),
                    Entry::lat(
                        format!(
                            "cyclictest -p80 -i1000 -a{} -m right after, core 1 busy",
                            e2e::CONTROLLER_CPU
                        ),
                        cyclic,
                    ),
                    Metric::P99,
                    "µs",
                )
                .note("the process itself, from its timing-controller.json; it holds cpu_dma_latency=0 as cyclictest does"),
            );
        }
    }
    Ok(())
}

fn throughput_rows(
    args: &Args,
    bins: &Path,
    rows: &mut Vec<Row>,
    notes: &mut Vec<String>,
) -> anyhow::Result<()> {
    let trials = if args.quick { 10 } else { 30 };
    let set = throughput::lockstep_set(bins, trials, false)?;
    let fresh = throughput::lockstep_set(bins, trials, true)?;
    let single = throughput::in_process_median(5)?;
    // Where the in-process baseline's time goes (issue 18: once the exchange and the trial
    // boundaries are cheap, what is left is the stepping itself).
    let (sim_only, ctrl_only) = throughput::in_process_split(5)?;
    let t = throughput::TRIAL_S;
    rows.push(
        Row::new(
            "throughput",
            Entry::value(
                format!("lockstep drawing set of {trials}: one set of processes over iceoryx2, per trial"),
                t / set.processes_s,
            ),
            Entry::value("same sim + controller in one process, no IPC", t / single),
            Metric::Higher,
            "× real time",
        )
        .note(format!(
            "issue 18's target: ≥ 200× on this 2-core machine; of the in-process trial's {:.1} ms \
             the simulator's steps alone take {:.1} ms and the controller's {:.2} ms, on the same \
             trajectory",
            single * 1e3,
            sim_only * 1e3,
            ctrl_only * 1e3
        )),
    );
    rows.push(Row::new(
        "throughput",
        Entry::value(
            "same set, fresh processes for every trial (processes_per_trial), per trial",
            t / fresh.processes_s,
        ),
        Entry::value("same sim + controller in one process, no IPC", t / single),
        Metric::Higher,
        "× real time",
    ));
    rows.push(Row::new(
        "throughput",
        Entry::value(
            format!("the whole `bilateral teleop` of {trials} trials (analysis included), one set of processes"),
            trials as f64 * t / set.command_s,
        ),
        Entry::value("same, fresh processes for every trial", trials as f64 * t / fresh.command_s),
        Metric::Higher,
        "× real time",
    ));
    let root = repo_root();
    // What `bilateral eval` does by default: half the cores (each trial's simulator and
    // controller keep a core busy in lockstep).
    let jobs = std::thread::available_parallelism().map_or(1, |n| (n.get() / 2).max(1));
    let trials = if args.quick { 1 } else { 3 };
    for task in [Task::Drawing, Task::Erasing, Task::Writing] {
        let Some(model) = throughput::sweep_model(&root.join("onnx/models"), task) else {
            notes.push(format!(
                "{task} sweep row skipped: no onnx/models/{task}-*sm2sm-ar.onnx"
            ));
            continue;
        };
        let (wall, robot_s) = throughput::eval_sweep(bins, task, &model, trials, jobs, false)?;
        let (before, _) = throughput::eval_sweep(bins, task, &model, trials, jobs, true)?;
        let name = model.file_stem().unwrap_or_default().to_string_lossy();
        // From the sweep's own results: a one-letter writing model runs its letter's
        // conditions only.
        let swept = (robot_s / task.validation_duration_s()).round() as usize;
        let row = Row::new(
            "throughput",
            Entry::value(
                format!(
                    "bilateral eval --task {task}, {name}: {swept} trials ({trials} per condition), {jobs} jobs, one set of processes per job"
                ),
                wall,
            ),
            Entry::value("same sweep, fresh processes for every trial", before),
            Metric::Lower,
            "s per sweep",
        );
        rows.push(if task == Task::Drawing {
            row.note("issue 18's target: a third of the 22 s before")
        } else {
            row
        });
    }
    let data = args.train_data.clone().or_else(|| {
        [
            root.join("runs/drawing"),
            PathBuf::from("/work/data/drawing-demo"),
        ]
        .into_iter()
        .find(|d| d.is_dir())
    });
    match data {
        None => notes.push("training row skipped: no demonstrations (--train-data DIR)".into()),
        Some(d) if root.join(".venv/bin/python").is_file() => {
            let (tf, ar) = throughput::training(&root, &d, 1)?;
            rows.push(Row::new(
                "throughput",
                Entry::value("training SM2SM 6x50, autoregressive, 1 thread", ar),
                Entry::value("same, teacher forcing", tf),
                Metric::Lower,
                "s/epoch",
            ));
        }
        Some(_) => notes.push("training row skipped: no .venv (bash onnx/setup.sh)".into()),
    }
    Ok(())
}

/// Runs every section asked for and writes the outputs.
pub fn run_all(args: &Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let mut m = machine();
    std::fs::create_dir_all(&args.out)?;
    let bins = bin_dir(args);
    let want = |s: &str| args.only.is_empty() || args.only.iter().any(|o| o == s);
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let mut raw = serde_json::Map::new();
    let mut timings = serde_json::Map::new();
    let mut section = |name: &str, f: Section| {
        if !want(name) {
            return;
        }
        let t = Instant::now();
        eprintln!("bilateral-bench: {name} …");
        if let Err(e) = f(&mut rows, &mut notes) {
            notes.push(format!("{name} section skipped: {e:#}"));
        }
        timings.insert(name.to_string(), t.elapsed().as_secs_f64().into());
    };
    section("ipc", &mut |r, _| ipc(args.quick, r, &mut raw));
    section("wake", &mut |r, n| wake_up(args.quick, r, n));
    section("inference", &mut |r, n| inference(args.quick, r, n));
    section("e2e", &mut |r, _| end_to_end(args.quick, &bins, r));
    section("throughput", &mut |r, n| throughput_rows(args, &bins, r, n));
    m["loadavg_end"] = std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .trim()
        .into();
    let text = render(&rows);
    println!(
        "machine: {} ({} CPUs), kernel {}; load {} → {}",
        m["cpu"], m["nproc"], m["kernel"], m["loadavg_start"], m["loadavg_end"]
    );
    println!("{text}");
    for n in &notes {
        println!("note: {n}");
    }
    let total = t0.elapsed().as_secs_f64();
    println!("total {total:.0} s");
    let json = serde_json::json!({
        "machine": m, "quick": args.quick, "rows": rows, "notes": notes,
        "ipc_raw": raw, "section_seconds": timings, "total_seconds": total,
    });
    std::fs::write(
        args.out.join("bench.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    std::fs::write(args.out.join("bench.txt"), &text)?;
    for (name, title) in [
        (
            "ipc",
            "IPC round trip and one way, 72 B messages, two processes [µs]",
        ),
        ("wake-up", "1 kHz wake-up latency, p99 [µs]"),
        ("inference", "LSTM step latency [µs]"),
        ("end to end", "End to end in realtime mode, p99 [µs]"),
    ] {
        let sel: Vec<&Row> = rows.iter().filter(|r| r.section == name).collect();
        let file = args.out.join(format!("{}.png", name.replace(' ', "-")));
        if let Err(e) = plot::section(&file, title, &sel) {
            eprintln!("bilateral-bench: {e:#}");
        }
    }
    for (unit, file) in [
        ("× real time", "throughput-speed.png"),
        ("s/epoch", "throughput-training.png"),
        ("s per sweep", "throughput-eval.png"),
    ] {
        let sel: Vec<&Row> = rows.iter().filter(|r| r.unit == unit).collect();
        plot::section(&args.out.join(file), &format!("Throughput [{unit}]"), &sel)?;
    }
    Ok(())
}
