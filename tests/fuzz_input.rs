//! Random and mutated experiment files never make the parser, the validator or a run panic:
//! every input is either an experiment or an error.

use eventmimo::experiments::{ExperimentFile, PAPER_EXPERIMENT, run_point};
use proptest::prelude::*;

/// Values that break assumptions: zero, negatives, extremes, non-finite, other types.
const HOSTILE: &[&str] = &[
    "0",
    "-1",
    "1",
    "0.5",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "\"x\"",
    "\"\"",
    "[]",
    "[1, 2]",
    "[[1]]",
    "[[1, 2], [3]]",
    "{}",
    "true",
    "99999999999999999999",
    "2147483648",
    "[nan, 1]",
    "\"proposed\"",
    "\"periodic\"",
    "\"event\"",
];

#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize),
    Duplicate(usize),
    ReplaceValue(usize, usize),
    Truncate(usize),
    Insert(usize, String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Delete),
        any::<usize>().prop_map(Mutation::Duplicate),
        (any::<usize>(), 0..HOSTILE.len()).prop_map(|(l, v)| Mutation::ReplaceValue(l, v)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), "[a-z_\\[\\]=\" 0-9.]{0,20}").prop_map(|(l, s)| Mutation::Insert(l, s)),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let n = lines.len().max(1);
    match m {
        Mutation::Delete(l) => {
            if !lines.is_empty() {
                lines.remove(l % n);
            }
        }
        Mutation::Duplicate(l) => {
            if !lines.is_empty() {
                let line = lines[l % n].clone();
                lines.insert(l % n, line);
            }
        }
        Mutation::ReplaceValue(l, v) => {
            if let Some(line) = lines.get_mut(l % n)
                && let Some(eq) = line.find('=')
            {
                *line = format!("{}= {}", &line[..eq], HOSTILE[*v]);
            }
        }
        Mutation::Truncate(at) => {
            let joined = lines.join("\n");
            let mut cut = at % (joined.len() + 1);
            while !joined.is_char_boundary(cut) {
                cut -= 1;
            }
            return joined[..cut].to_string();
        }
        Mutation::Insert(l, s) => lines.insert(l % (lines.len() + 1), s.clone()),
    }
    lines.join("\n")
}

/// Parses, validates and — when valid — runs one realization of the first point (with the
/// horizon and arrays capped so the test stays fast): must not panic.
fn exercise(text: &str) {
    let Ok(mut file) = ExperimentFile::parse(text) else {
        return;
    };
    file.runs = 1;
    file.scenario.horizon = file.scenario.horizon.clamp(-1.0, 3.0);
    file.link.leader_antennas = file.link.leader_antennas.min(12);
    file.link.follower_antennas = file.link.follower_antennas.min(12);
    if let Some(t) = &mut file.trajectory {
        t.realization = 0;
    }
    let Ok(experiment) = file.resolve() else {
        return;
    };
    let _ = run_point(&experiment, 0, 0, &|_: u64| {});
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn mutated_paper_files_never_panic(mutations in prop::collection::vec(mutation(), 1..4)) {
        let mut text = PAPER_EXPERIMENT.to_string();
        for m in &mutations {
            text = apply(&text, m);
        }
        exercise(&text);
    }

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        exercise(&text);
    }
}

/// The mutations do reach the validator and the runner, not only the parser: a fair share of
/// mutants parse, some of those validate and run their first point to the end, and some
/// are rejected by validation.
#[test]
fn mutations_exercise_every_stage() {
    let (mut parsed, mut valid, mut invalid, mut ran) = (0, 0, 0, 0);
    for (line, value) in
        (0..PAPER_EXPERIMENT.lines().count()).flat_map(|l| (0..HOSTILE.len()).map(move |v| (l, v)))
    {
        let text = apply(PAPER_EXPERIMENT, &Mutation::ReplaceValue(line, value));
        if let Ok(mut file) = ExperimentFile::parse(&text) {
            parsed += 1;
            file.runs = 1;
            file.scenario.horizon = file.scenario.horizon.clamp(-1.0, 3.0);
            if let Some(t) = &mut file.trajectory {
                t.realization = 0;
            }
            match file.resolve() {
                Ok(experiment) => {
                    valid += 1;
                    if let Ok(point) = run_point(&experiment, 0, 0, &|_: u64| {}) {
                        ran += 1;
                        assert!(point.schemes.iter().all(|s| s.slots > 0));
                    }
                }
                Err(_) => invalid += 1,
            }
        }
    }
    assert!(
        parsed > 200 && valid > 50 && invalid > 100 && ran > 50,
        "parsed {parsed}, valid {valid}, invalid {invalid}, ran {ran}"
    );
}
