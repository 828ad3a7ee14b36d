//! Seeded fuzzing of the robot-file loader (issue 8): the bundled robot files
//! mutated (numbers replaced by 0, -1, 1e300, 1e-300, NaN, huge orders,
//! intervals and counts, deleted keys, duplicated tables, truncation, random
//! bytes, non-UTF-8). Every case either loads into a model whose derived
//! quantities are all finite and whose straight-arm solve is finite or a typed
//! error, or raises `Error::RobotFile`; never a panic, a hang or a silent
//! non-finite result. Prints a table of the outcome classes.

use gvs_core::kinematics::{forward, frame_at, ChainBuffer};
use gvs_core::lengths::length_change;
use gvs_core::model::LinkKind;
use gvs_core::{solve_statics, Error, Limits, Model, SolveOptions, StaticsInput, Workspace};
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

const ROBOTS: [(&str, &str); 3] = [
    ("rdsr_2module", include_str!("../../robots/rdsr_2module.toml")),
    ("rdsr_1module", include_str!("../../robots/rdsr_1module.toml")),
    ("tendon_3", include_str!("../../robots/tendon_3.toml")),
];

/// Seed of the whole run (fixed: the cases are the same on every run).
const SEED: u64 = 0x5eed_0008;
/// Cases per robot and mutation class.
const CASES: usize = 64;
/// A case taking longer than this (load + solve) is a hang, s.
const HANG_S: f64 = 10.0;

/// SplitMix64: a small, well-mixed seeded generator.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a>(&mut self, xs: &[&'a str]) -> &'a str {
        xs[self.below(xs.len())]
    }
}

/// Byte spans of the numeric literals of a TOML text (values, not keys or comments).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut in_comment = false;
    while i < b.len() {
        let c = b[i];
        if c == b'#' {
            in_comment = true;
        }
        if c == b'\n' {
            in_comment = false;
        }
        let starts =
            (c.is_ascii_digit() || c == b'-' || c == b'.') && i > 0 && matches!(b[i - 1], b' ' | b'=' | b'[' | b',');
        if !in_comment && starts {
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_alphanumeric() || matches!(b[j], b'.' | b'-' | b'+' | b'_')) {
                j += 1;
            }
            if text[i..j].replace('_', "").parse::<f64>().is_ok() {
                out.push((i, j));
            }
            i = j;
            continue;
        }
        i += 1;
    }
    out
}

const VALUES: [&str; 16] = [
    "0",
    "-1",
    "1e300",
    "-1e300",
    "1e-300",
    "1e150",
    "1e-150",
    "nan",
    "inf",
    "-inf",
    "\"NaN\"",
    "1e15",
    "4097",
    "100000",
    "18446744073709551616",
    "0.5",
];

/// Whole-file mutations, by class.
fn mutate(class: &str, text: &str, rng: &mut Rng) -> Vec<u8> {
    let lines: Vec<&str> = text.lines().collect();
    match class {
        "number" => {
            let spans = numbers(text);
            let mut t = text.to_string();
            // Replace one to three numbers, from the back so spans stay valid.
            let mut picks: Vec<(usize, usize)> = (0..1 + rng.below(3)).map(|_| spans[rng.below(spans.len())]).collect();
            picks.sort();
            picks.dedup();
            for (a, b) in picks.into_iter().rev() {
                t.replace_range(a..b, rng.pick(&VALUES));
            }
            t.into_bytes()
        }
        "huge" => {
            // Orders, intervals, length points and counts far above the limits.
            let big = rng.pick(&["16", "4096", "4097", "33", "1000000", "0", "9223372036854775807"]);
            let t = match rng.below(5) {
                0 => text.replacen("bend_y = 3", &format!("bend_y = {big}"), 1),
                1 => text.replace("intervals = 8", &format!("intervals = {big}")),
                2 => text.replace("length_points = 3", &format!("length_points = {big}")),
                3 => {
                    // All six strains at order 15 on every soft link, links repeated.
                    let all = "strain = { torsion = 15, bend_y = 15, bend_z = 15, elongation = 15, shear_y = 15, shear_z = 15 }";
                    let mut t: String = text
                        .lines()
                        .map(|l| if l.starts_with("strain =") { all } else { l })
                        .collect::<Vec<_>>()
                        .join("\n");
                    let links = t.find("[[links]]").unwrap_or(0);
                    let block = t[links..].split("[[actuators]]").next().unwrap_or("").to_string();
                    let copies = 1 + rng.below(40);
                    let mut extra = String::new();
                    for k in 0..copies {
                        extra.push_str(&block.replace("name = \"", &format!("name = \"c{k}_")));
                    }
                    t.push('\n');
                    t.push_str(&extra);
                    t
                }
                _ => {
                    // Many sensors or actuators: one table repeated with fresh names.
                    let table = if rng.below(2) == 0 { "[[sensors]]" } else { "[[actuators]]" };
                    match text.find(table) {
                        Some(at) => {
                            let block = text[at..][table.len()..].split("[[").next().unwrap_or("");
                            let mut t = text.to_string();
                            for k in 0..2000 + rng.below(3000) {
                                t.push_str(&format!(
                                    "\n{table}{}",
                                    block.replacen("name = \"", &format!("name = \"f{k}_"), 1)
                                ));
                            }
                            t
                        }
                        None => text.to_string(),
                    }
                }
            };
            t.into_bytes()
        }
        "delete" => {
            let keyed: Vec<usize> = lines.iter().enumerate().filter(|(_, l)| l.contains('=')).map(|(i, _)| i).collect();
            let drop = keyed[rng.below(keyed.len())];
            lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != drop)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("\n")
                .into_bytes()
        }
        "duplicate" => {
            let heads: Vec<usize> =
                lines.iter().enumerate().filter(|(_, l)| l.starts_with('[')).map(|(i, _)| i).collect();
            let h = heads[rng.below(heads.len())];
            let end = heads.iter().copied().find(|&k| k > h).unwrap_or(lines.len());
            let mut out: Vec<&str> = lines.clone();
            let block: Vec<&str> = lines[h..end].to_vec();
            for (k, l) in block.into_iter().enumerate() {
                out.insert(end + k, l);
            }
            out.join("\n").into_bytes()
        }
        "truncate" => text.as_bytes()[..rng.below(text.len())].to_vec(),
        "bytes" => {
            let mut b = text.as_bytes().to_vec();
            for _ in 0..1 + rng.below(8) {
                let at = rng.below(b.len());
                b[at] = rng.next() as u8;
            }
            b
        }
        "utf8" => {
            let mut b = text.as_bytes().to_vec();
            let at = rng.below(b.len());
            let bad: &[u8] = match rng.below(4) {
                0 => &[0xff],
                1 => &[0xc3],
                2 => &[0xed, 0xa0, 0x80],
                _ => &[0xe2, 0x28, 0xa1],
            };
            b.splice(at..at, bad.iter().copied());
            b
        }
        other => panic!("unknown mutation class {other}"),
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Outcome {
    TypedError,
    SolveTypedError,
    LoadedOk,
    Crash,
    Hang,
    Silent,
}

/// The first non-finite derived quantity of a loaded model, if any.
fn non_finite_derived(m: &Model) -> Option<String> {
    let bad = |v: f64| !v.is_finite();
    if m.stiffness.iter().any(|v| bad(*v)) {
        return Some("K".into());
    }
    if (0..m.n_dof).any(|i| m.stiffness[(i, i)] <= 0.0) {
        return Some("K diagonal <= 0".into());
    }
    if bad(m.length) || bad(m.total_mass()) || m.gravity.iter().any(|v| bad(*v)) {
        return Some("length, mass or gravity".into());
    }
    if m.base.p.iter().chain(m.base.r.iter()).any(|v| bad(*v)) {
        return Some("base".into());
    }
    for l in &m.links {
        if bad(l.start) || bad(l.length) {
            return Some(format!("link {} start/length", l.name));
        }
        if let LinkKind::Soft(s) = &l.kind {
            if s.section_stiffness.iter().any(|v| bad(*v) || *v <= 0.0) || bad(s.mass_per_length) {
                return Some(format!("link {} section", l.name));
            }
        }
    }
    if m.segments.iter().any(|s| bad(s.x0) || bad(s.h)) {
        return Some("segments".into());
    }
    if m.mass_points.iter().any(|p| bad(p.mass) || bad(p.point.x) || bad(p.point.a)) {
        return Some("mass points".into());
    }
    if m.length_slots.iter().any(|s| bad(s.x) || s.basis.p.iter().any(|v| bad(*v))) {
        return Some("length slots".into());
    }
    let paths = m.actuators.iter().map(|a| (&a.name, &a.path)).chain(m.sensors.iter().map(|s| (&s.name, &s.path)));
    for (name, path) in paths {
        let pt_bad = |p: &gvs_core::model::LengthPoint| {
            bad(p.weight) || bad(p.reference_norm) || p.d.iter().chain(p.d_prime.iter()).any(|v| bad(*v))
        };
        if path.points.iter().any(pt_bad) {
            return Some(format!("path {name}"));
        }
    }
    if m.actuators.iter().any(|a| bad(a.nominal_length) || bad(a.rod_bending_stiffness)) {
        return Some("actuators".into());
    }
    if m.sensors.iter().any(|s| bad(s.rest_length) || s.rest_length <= 0.0) {
        return Some("sensor rest length".into());
    }
    None
}

/// Loads `bytes`, checks the model and solves the straight arm (zero actuation).
fn run_case(bytes: &[u8]) -> (Outcome, String) {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let model = match Model::from_toml_bytes_with_limits(bytes, "fuzz.toml", &Limits::default()) {
            Err(Error::RobotFile { .. }) => return (Outcome::TypedError, String::new()),
            Err(e) => return (Outcome::Crash, format!("untyped load error {e}")),
            Ok(m) => m,
        };
        if let Some(what) = non_finite_derived(&model) {
            return (Outcome::Silent, format!("non-finite derived {what}"));
        }
        let mut ws = Workspace::new(&model);
        let act = vec![0.0; model.actuators.len()];
        let input = StaticsInput { actuation: &act, loads: &[], gravity: model.gravity };
        let opts = SolveOptions { max_time_s: 2.0, ..SolveOptions::default() };
        match solve_statics(&model, &mut ws, &input, false, &opts) {
            Err(_) => (Outcome::SolveTypedError, String::new()),
            Ok(_) => {
                let q = ws.q().to_vec();
                let mut chain = ChainBuffer::new(&model);
                forward(&model, &mut chain, &q);
                let tip = frame_at(&model, &chain, &q, &model.locate(model.length).unwrap());
                let lengths = model.sensors.iter().map(|s| length_change(&model, &s.path, &q));
                let finite = q.iter().chain(ws.u()).all(|v| v.is_finite())
                    && tip.p.iter().chain(tip.r.iter()).all(|v| v.is_finite())
                    && lengths.clone().all(|v| v.is_finite());
                if finite {
                    (Outcome::LoadedOk, String::new())
                } else {
                    (Outcome::Silent, format!("converged with a non-finite result, tip {:?}", tip.p))
                }
            }
        }
    }));
    r.unwrap_or_else(|p| {
        let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
        (Outcome::Crash, format!("panic: {}", msg.unwrap_or_default()))
    })
}

#[test]
fn mutated_robot_files_load_or_fail_with_a_typed_error() {
    let classes = ["number", "huge", "delete", "duplicate", "truncate", "bytes", "utf8"];
    let mut rng = Rng(SEED);
    let mut table: BTreeMap<&str, [usize; 6]> = BTreeMap::new();
    let mut failures = Vec::new();
    let t_all = Instant::now();
    let mut slowest = (0.0, String::new());
    for (robot, text) in ROBOTS {
        for class in classes {
            for case in 0..CASES {
                let bytes = mutate(class, text, &mut rng);
                let t0 = Instant::now();
                let (mut outcome, detail) = run_case(&bytes);
                let dt = t0.elapsed().as_secs_f64();
                if dt > HANG_S {
                    outcome = Outcome::Hang;
                }
                if dt > slowest.0 {
                    slowest = (dt, format!("{robot} {class} #{case}"));
                }
                table.entry(class).or_default()[outcome as usize] += 1;
                if matches!(outcome, Outcome::Crash | Outcome::Hang | Outcome::Silent) {
                    failures.push(format!("{robot} {class} #{case}: {outcome:?} {detail} ({dt:.2} s)"));
                    std::fs::write(format!("{}/fuzz-{robot}-{class}-{case}.toml", env!("CARGO_TARGET_TMPDIR")), &bytes)
                        .ok();
                }
            }
        }
    }
    eprintln!("seed {SEED:#x}, {CASES} cases per robot and class, {:.1} s", t_all.elapsed().as_secs_f64());
    eprintln!("slowest case {:.2} s ({})", slowest.0, slowest.1);
    eprintln!(
        "{:10} {:>6} {:>12} {:>12} {:>10} {:>6} {:>5} {:>7}",
        "class", "tried", "typed(load)", "typed(solve)", "loaded OK", "crash", "hang", "silent"
    );
    let mut total = [0usize; 6];
    for (class, c) in &table {
        let tried: usize = c.iter().sum();
        eprintln!("{class:10} {tried:>6} {:>12} {:>12} {:>10} {:>6} {:>5} {:>7}", c[0], c[1], c[2], c[3], c[4], c[5]);
        for k in 0..6 {
            total[k] += c[k];
        }
    }
    eprintln!(
        "{:10} {:>6} {:>12} {:>12} {:>10} {:>6} {:>5} {:>7}",
        "all",
        total.iter().sum::<usize>(),
        total[0],
        total[1],
        total[2],
        total[3],
        total[4],
        total[5]
    );
    assert!(failures.is_empty(), "{} bad cases:\n{}", failures.len(), failures.join("\n"));
    // The mutations reach both outcomes: some files still load, most are refused.
    assert!(total[2] > 0 && total[0] > 0, "{total:?}");
}
