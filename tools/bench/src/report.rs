//! The benchmark table and what follows from its rows.

use crate::row::{Row, H, RATE};

pub(crate) fn load_avg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

pub(crate) fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    format!("{cpu}, {n} cores (every row runs on one)")
}

/// The reference row a row is compared with: ours of the same kind (the coupled
/// system at 200 s, where the initialisation no longer counts).
pub(crate) fn reference(name: &str) -> &'static str {
    if name.starts_with("sweep") {
        "sweep-1core"
    } else if name.starts_with("detector") || name.starts_with("numpy-ccc") {
        "detector"
    } else if name.starts_with("coupled") || name.starts_with("fmpy-coupled") {
        "coupled-200s"
    } else {
        "bogie-2048"
    }
}

pub(crate) fn print_table(rows: &[Row]) {
    println!();
    println!(
        "| {:<22} | {:>7} | {:>10} | {:>10} | {:>10} | {:>11} | {:>9} | {:>8} | note |",
        "row", "sim. s", "ns/sample", "CPU ns/s.", "samples/s", "x real time", "vs ours", "peak MiB"
    );
    println!("|{:-<24}|{:->9}|{:->12}|{:->12}|{:->12}|{:->13}|{:->11}|{:->10}|------|", "", "", "", "", "", "", "", "");
    for r in rows {
        let base = rows.iter().find(|b| b.name == reference(&r.name));
        let ratio = base.map(|b| format!("{:.3}x", r.steady_ns() / b.steady_ns())).unwrap_or_else(|| "-".into());
        let cpu = if r.cpu_timed() { format!("{:.1}", r.cpu_ns_per_sample()) } else { "-".into() };
        println!(
            "| {:<22} | {:>7} | {:>10.1} | {:>10} | {:>10.3e} | {:>11.1} | {:>9} | {:>8.1} | {} |",
            r.name,
            r.sim_s,
            r.ns_per_sample(),
            cpu,
            1e9 / r.steady_ns(),
            1e9 / r.steady_ns() / RATE,
            ratio,
            r.peak_kib / 1024.0,
            r.note
        );
    }
    println!("ns/sample: wall time per 2048 Hz communication point (best of the repeats); CPU ns/s.: the same in thread CPU time;");
    println!("samples/s, x real time and vs ours are from the CPU time (steadier on a shared machine; equal to wall on an idle one);");
    println!("vs ours: time relative to our row of the same kind (bogie-2048, coupled-200s, detector), > 1 is slower.");
    print_derived(rows);
}

/// The coupled system's cost split into a fixed initialisation (BogieTrack's track
/// synthesis, the detector's buffers) and a cost per sample: a line through the two
/// longest runs, whose slope is the steady-state cost.
pub(crate) fn print_derived(rows: &[Row]) {
    let get = |n: &str| rows.iter().find(|r| r.name == n);
    if let (Some(a), Some(b)) = (get("sweep-1core"), get("sweep-2core")) {
        let runs = a.samples * H / a.sim_s;
        println!(
            "sweep, default study runs: {:.2} runs/s on 1 core, {:.2} runs/s on 2 ({:.2}x)",
            runs / a.wall_s,
            runs / b.wall_s,
            a.wall_s / b.wall_s
        );
        if let Some(d) = get("sweep-dask") {
            println!("sweep on a Dask LocalCluster (2 workers): {:.2} runs/s, overhead {:.1} ms per run against the local sweep on 2 cores", runs / d.wall_s, (d.wall_s - b.wall_s) / runs * 1e3);
        }
    }
    if let Some(s) = get("sweep-summary") {
        println!(
            "sweep summary writing: {:.1} µs per run (journal line flushed + Parquet summary)",
            s.wall_s / s.samples * 1e6
        );
    }
    let coupled: Vec<&Row> = {
        let mut v: Vec<&Row> = rows
            .iter()
            .filter(|r| r.name.starts_with("coupled-") && r.name.ends_with('s') && !r.name.contains("loop"))
            .filter(|r| r.cpu_s.is_finite())
            .collect();
        v.sort_by(|a, b| a.samples.total_cmp(&b.samples));
        v
    };
    if let [.., a, b] = coupled[..] {
        let slope = (b.cpu_s - a.cpu_s) / (b.samples - a.samples);
        let init = a.cpu_s - slope * a.samples;
        println!(
            "coupled system, line through {} and {}: {:.1} ns per sample ({:.0}x real time) plus {:.1} ms of initialisation per run",
            a.name,
            b.name,
            slope * 1e9,
            1.0 / (slope * RATE),
            init * 1e3
        );
        // Two threads: the same initialisation (it runs on one), the steps in wall time.
        if let Some(t) = rows.iter().find(|r| r.name.ends_with("-2threads")) {
            let per = (t.wall_s - init) / t.samples;
            println!(
                "coupled system on two threads ({}, wall): {:.1} ns per sample after the same initialisation ({:.0}x real time), {:.2}x faster than on one",
                t.name,
                per * 1e9,
                1.0 / (per * RATE),
                slope / per
            );
        }
    }
}
