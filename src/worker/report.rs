//! What a command run by `besd run` reports on stdout, read one line at a time: `{"tau": ..,
//! "y": .., "y_var"?: ..}` checkpoints as it passes budgets, and its result, a `{"y": ..,
//! "y_var"?: ..}` line or a bare number on the last line. Any other line is the command's
//! own output and is ignored, but a line that starts with `{` must be one of the two objects:
//! a misspelt field is a failed trial, never a silently lost result.

use serde::Deserialize;

/// The largest |y| the server accepts (DESIGN §6).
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
