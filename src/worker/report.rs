//! What a command run by `besd run` reports on stdout, read one line at a time: `{"tau": ..,
//! "y": .., "y_var"?: ..}` checkpoints as it passes budgets, and its result, a `{"y": ..,
//! "y_var"?: ..}` line or a bare number on the last line. Any other line is the command's
//! own output and is ignored, but a line that starts with `{` must be one of the two objects:
//! a misspelt field is a failed trial, never a silently lost result.

use serde::Deserialize;

/// The largest |y| the server accepts (docs/api.md).
const MAX_ABS_Y: f64 = 1e12;

/// A score as the server will accept it: finite y within ±1e12, a finite y_var ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    pub y: f64,
    pub y_var: Option<f64>,
}

impl Score {
    fn new(y: f64, y_var: Option<f64>) -> Result<Score, String> {
        if !(y.is_finite() && y.abs() <= MAX_ABS_Y) {
            return Err(format!(
                "y = {y} is not a finite number within ±{MAX_ABS_Y:e}"
            ));
        }
        if let Some(v) = y_var {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("y_var = {v} is not a finite number ≥ 0"));
            }
        }
        Ok(Score { y, y_var })
    }
}

/// A score at one of the study's budgets, to post as soon as it is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkpoint {
    pub tau: u64,
    pub score: Score,
}

impl Checkpoint {
    /// A result that repeats this checkpoint: the same y, and the same y_var if it has one.
    fn agrees_with(&self, r: Score) -> bool {
        r.y == self.score.y && (r.y_var.is_none() || r.y_var == self.score.y_var)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Object {
    tau: Option<u64>,
    y: f64,
    y_var: Option<f64>,
}

/// The last non-empty line, which is the result when it is a number.
#[derive(Debug, Clone, PartialEq)]
enum Last {
    Number(f64),
    Other(String),
}

/// The output of one run so far, checked against the study's budgets and the trial's τ.
#[derive(Debug)]
pub struct Transcript {
    budgets: Vec<u64>,
    tau: u64,
    lines: usize,
    checkpoints: Vec<Checkpoint>,
    result: Option<(usize, Score)>,
    last: Option<Last>,
}

impl Transcript {
    pub fn new(budgets: &[u64], tau: u64) -> Transcript {
        Transcript {
            budgets: budgets.to_vec(),
            tau,
            lines: 0,
            checkpoints: Vec::new(),
            result: None,
            last: None,
        }
    }

    /// Reads one line (without its newline): a new checkpoint to post, nothing, or why the
    /// output is malformed. A checkpoint repeated with the same score is posted once.
    pub fn feed(&mut self, line: &str) -> Result<Option<Checkpoint>, String> {
        self.lines += 1;
        let n = self.lines;
        let text = line.trim();
        if text.is_empty() {
            return Ok(None);
        }
        if !text.starts_with('{') {
            self.last = Some(match text.parse::<f64>() {
                Ok(y) => Last::Number(y),
                Err(_) => Last::Other(text.to_string()),
            });
            return Ok(None);
        }
        self.last = Some(Last::Other(text.to_string()));
        let object: Object = serde_json::from_str(text).map_err(|e| {
            format!(
                "output line {n} is not {{\"y\": .., \"y_var\": ..}} or {{\"tau\": .., \"y\": ..}}: \
                 {e}: {}",
                clip(text)
            )
        })?;
        let score =
            Score::new(object.y, object.y_var).map_err(|e| format!("output line {n}: {e}"))?;
        let Some(tau) = object.tau else {
            if let Some((first, _)) = self.result {
                return Err(format!("output lines {first} and {n} are both a result"));
            }
            self.result = Some((n, score));
            return Ok(None);
        };
        if !self.budgets.contains(&tau) {
            return Err(format!(
                "output line {n}: tau = {tau} is not one of the study's budgets {:?}",
                self.budgets
            ));
        }
        if tau > self.tau {
            return Err(format!(
                "output line {n}: tau = {tau} is above this trial's budget {}",
                self.tau
            ));
        }
        match self.checkpoints.iter().find(|c| c.tau == tau) {
            Some(c) if c.score == score => Ok(None),
            Some(c) => Err(format!(
                "output line {n}: tau = {tau} was already reported with y = {}",
                c.score.y
            )),
            None => {
                let c = Checkpoint { tau, score };
                self.checkpoints.push(c);
                Ok(Some(c))
            }
        }
    }

    /// After a successful exit: the score to post at the trial's τ, `None` when a checkpoint
    /// at τ already reported it, or why there is no result.
    pub fn finish(&self) -> Result<Option<Score>, String> {
        let at_tau = self.checkpoints.iter().find(|c| c.tau == self.tau);
        let result = match (&self.result, &self.last) {
            (Some((_, score)), _) => Some(*score),
            (None, Some(Last::Number(y))) => {
                Some(Score::new(*y, None).map_err(|e| format!("the last output line: {e}"))?)
            }
            (None, _) => None,
        };
        match (result, at_tau) {
            (Some(r), Some(c)) if !c.agrees_with(r) => Err(format!(
                "the result y = {} differs from the checkpoint at the trial's budget {} (y = {})",
                r.y, self.tau, c.score.y
            )),
            (Some(_), Some(_)) => Ok(None),
            (Some(r), None) => Ok(Some(r)),
            (None, Some(_)) => Ok(None),
            (None, None) => Err(match &self.last {
                Some(Last::Other(text)) => format!(
                    "no result: the last output line is neither a number nor {{\"y\": ..}}: {}",
                    clip(text)
                ),
                _ => "no result: the command printed nothing".to_string(),
            }),
        }
    }
}

/// A line as quoted in a reason: the server keeps at most 2000 characters of it.
fn clip(text: &str) -> String {
    const MAX: usize = 200;
    if text.chars().count() <= MAX {
        format!("{text:?}")
    } else {
        let head: String = text.chars().take(MAX).collect();
        format!("{head:?}…")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        budgets: &[u64],
        tau: u64,
        lines: &[&str],
    ) -> Result<(Vec<Checkpoint>, Option<Score>), String> {
        let mut t = Transcript::new(budgets, tau);
        let mut posted = Vec::new();
        for line in lines {
            posted.extend(t.feed(line)?);
        }
        Ok((posted, t.finish()?))
    }

    fn score(y: f64, y_var: Option<f64>) -> Score {
        Score { y, y_var }
    }

    #[test]
    fn a_bare_number_on_the_last_line_is_the_result() {
        let (posted, result) =
            run(&[1, 2], 2, &["epoch 1", "17", "loss 0.3", "  -0.25  ", ""]).unwrap();
        assert!(posted.is_empty());
        assert_eq!(result, Some(score(-0.25, None)));
        // A number earlier on is the command's own output.
        let err = run(&[1, 2], 2, &["17", "done"]).unwrap_err();
        assert!(err.contains("\"done\""), "{err}");
    }

    #[test]
    fn an_object_is_the_result_wherever_it_is() {
        let (_, result) = run(&[1], 1, &[r#"{"y": 3, "y_var": 0.5}"#, "bye"]).unwrap();
        assert_eq!(result, Some(score(3.0, Some(0.5))));
        let err = run(&[1], 1, &[r#"{"y": 3}"#, r#"{"y": 4}"#]).unwrap_err();
        assert_eq!(err, "output lines 1 and 2 are both a result");
    }

    #[test]
    fn checkpoints_are_posted_once_each_and_one_at_tau_is_the_result() {
        let lines = [
            r#"{"tau": 1, "y": 0.5}"#,
            r#"{"tau": 1, "y": 0.5}"#,
            r#"{"tau": 4, "y": 0.25, "y_var": 0.125}"#,
        ];
        let (posted, result) = run(&[1, 2, 4], 4, &lines).unwrap();
        assert_eq!(
            posted,
            [
                Checkpoint {
                    tau: 1,
                    score: score(0.5, None)
                },
                Checkpoint {
                    tau: 4,
                    score: score(0.25, Some(0.125))
                }
            ]
        );
        // Already posted at τ: nothing more to post.
        assert_eq!(result, None);
        // A final number that repeats it agrees; one that does not is refused.
        assert_eq!(run(&[1, 2, 4], 4, &[lines[2], "0.25"]).unwrap().1, None);
        let err = run(&[1, 2, 4], 4, &[lines[2], "0.3"]).unwrap_err();
        assert!(err.contains("differs from the checkpoint"), "{err}");
        // Checkpoints below τ alone are no result.
        assert!(run(&[1, 2, 4], 4, &[lines[0]])
            .unwrap_err()
            .starts_with("no result"));
    }

    #[test]
    fn checkpoints_must_be_budgets_up_to_the_trials_and_not_change() {
        let mut t = Transcript::new(&[1, 2, 4], 2);
        assert_eq!(
            t.feed(r#"{"tau": 3, "y": 1}"#).unwrap_err(),
            "output line 1: tau = 3 is not one of the study's budgets [1, 2, 4]"
        );
        assert_eq!(
            t.feed(r#"{"tau": 4, "y": 1}"#).unwrap_err(),
            "output line 2: tau = 4 is above this trial's budget 2"
        );
        t.feed(r#"{"tau": 1, "y": 1}"#).unwrap();
        assert_eq!(
            t.feed(r#"{"tau": 1, "y": 2}"#).unwrap_err(),
            "output line 4: tau = 1 was already reported with y = 1"
        );
    }

    #[test]
    fn malformed_objects_and_numbers_are_refused_with_the_line() {
        for (line, why) in [
            (r#"{"y": 1, "y_variance": 2}"#, "unknown field `y_variance`"),
            (r#"{"y": "1"}"#, "invalid type: string \"1\""),
            (r#"{"y_var": 1}"#, "missing field `y`"),
            (r#"{"y": 1, "y": 2}"#, "duplicate field `y`"),
            (r#"{"tau": 1.5, "y": 2}"#, "invalid type: floating point"),
            (r#"{"y": 1"#, "EOF while parsing"),
            (r#"{"y": NaN}"#, "expected value"),
            (r#"{"y": 2e12}"#, "not a finite number within ±1e12"),
            (
                r#"{"y": 1, "y_var": -1}"#,
                "y_var = -1 is not a finite number ≥ 0",
            ),
        ] {
            let err = Transcript::new(&[1], 1).feed(line).unwrap_err();
            assert!(err.starts_with("output line 1"), "{err}");
            assert!(err.contains(why), "{line}: {err}");
        }
        for last in ["nan", "inf", "-infinity", "1e13"] {
            let err = run(&[1], 1, &[last]).unwrap_err();
            assert!(err.contains("is not a finite number"), "{last}: {err}");
        }
        assert_eq!(
            run(&[1], 1, &["", "  "]).unwrap_err(),
            "no result: the command printed nothing"
        );
    }

    #[test]
    fn quoted_lines_are_clipped() {
        let long = "x".repeat(5000);
        let err = run(&[1], 1, &[&long]).unwrap_err();
        assert!(err.len() < 400, "{}", err.len());
        assert!(err.ends_with('…'));
    }
}
