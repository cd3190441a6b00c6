//! The study specification: the space Θ of design parameters (floats, ints, categories), the ordered budgets with their
//! costs, the goal and the strategy. Values of these types are valid by construction, so
//! everything downstream (engine, server, workers) can rely on them without re-checking.

mod encoding;
mod param;
mod value;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::gp::fidelity::FidelityKernel;
pub use param::{
    Param, ParamType, Scale, MAX_BOUND, MAX_CHOICES, MAX_CHOICE_LEN, MAX_INT_BOUND, MIN_LOG_WIDTH,
    MIN_WIDTH,
};
pub use value::{ParamValue, Params};

/// Why a specification, a design point or a budget was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    #[error("the space needs 1 to {MAX_PARAMS} parameters, not {0}")]
    BadDimension(usize),
    #[error(
        "parameter {name:?}: need low < high within ±{MAX_BOUND:e} and high - low >= {MIN_WIDTH:e} \
         (got low {low}, high {high})"
    )]
    BadInterval { name: String, low: f64, high: f64 },
    #[error("parameter {name:?}: {why}")]
    BadParam { name: String, why: String },
    #[error("parameter names must be unique and non-empty; {0:?} is not")]
    BadParamName(String),
    #[error("budgets must be a strictly increasing list of 1 to {MAX_BUDGETS} positive integers")]
    BadBudgets,
    #[error(
        "costs must be numbers between {MIN_COST:e} and {MAX_COST:e}, one per budget \
         ({budgets} budgets, {costs} costs)"
    )]
    BadCosts { budgets: usize, costs: usize },
    #[error("theta has {got} coordinates but the space has {want}")]
    ThetaLength { got: usize, want: usize },
    #[error("theta[{index}] = {value} is outside [{low}, {high}] ({name})")]
    ThetaOutside {
        index: usize,
        name: String,
        value: f64,
        low: f64,
        high: f64,
    },
    #[error("theta[{index}] = {value} must be an integer ({name} is an int parameter)")]
    ThetaNotInteger {
        index: usize,
        name: String,
        value: f64,
    },
    #[error("theta[{index}] = {value:?} is not one of {name}'s choices {choices:?}")]
    UnknownChoice {
        index: usize,
        name: String,
        value: String,
        choices: Vec<String>,
    },
    #[error("theta[{index}] must be {want} ({name})")]
    ThetaType {
        index: usize,
        name: String,
        want: String,
    },
    #[error("params has no parameter {0:?}")]
    UnknownParam(String),
    #[error("params lacks parameter {0:?}")]
    MissingParam(String),
    #[error("tau = {0} is not one of the study's budgets {1:?}")]
    UnknownBudget(u64, Vec<u64>),
    #[error("initial_design must be between 1 and 10000, got {0}")]
    BadInitialDesign(usize),
    #[error("recommend_from applies to strategy besd alone")]
    RecommendFromNotBesd,
}

/// Limits that keep the model's arithmetic finite: the GP works in θ's own units (squared
/// distances over squared widths), and the acquisition divides by costs and sums them.
pub const MAX_PARAMS: usize = 1000;
pub const MAX_BUDGETS: usize = 1000;
pub const MIN_COST: f64 = 1e-12;
pub const MAX_COST: f64 = 1e20;

/// Whether the score is a cost to minimise or a reward to maximise.
// The core works in the maximise frame throughout (see `Goal::sign`), so one code path serves both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Goal {
    #[default]
    Minimize,
    Maximize,
}

impl Goal {
    /// The factor that turns the user's score into one to maximise.
    pub fn sign(self) -> f64 {
        match self {
            Goal::Minimize => -1.0,
            Goal::Maximize => 1.0,
        }
    }
}

/// How a study chooses its trials: BESD (the paper's method, gain per cost over every budget)
/// or one of the baselines it is compared with (EI and LCB at τ_max, Hyperband, random search).
// The engine turns a strategy into behaviour in one place (`engine/strategies.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    #[default]
    Besd,
    Ei,
    Lcb,
    Hyperband,
    Random,
}

/// The search space Θ × {τ₁ < … < τ_max} with a cost per budget: where trials may run and what
/// each budget costs, so that the acquisition can weigh gain against cost. Validated once at
/// creation, so the core never meets a malformed box or budget list.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Space {
    params: Vec<Param>,
    budgets: Vec<u64>,
    costs: Vec<f64>,
}

impl Space {
    /// `costs` defaults to the budgets themselves.
    pub fn new(
        params: Vec<Param>,
        budgets: Vec<u64>,
        costs: Option<Vec<f64>>,
    ) -> Result<Self, SpecError> {
        if params.is_empty() || params.len() > MAX_PARAMS {
            return Err(SpecError::BadDimension(params.len()));
        }
        for (i, p) in params.iter().enumerate() {
            if p.name.is_empty() || params[..i].iter().any(|q| q.name == p.name) {
                return Err(SpecError::BadParamName(p.name.clone()));
            }
            p.check()?;
        }
        if budgets.is_empty()
            || budgets.len() > MAX_BUDGETS
            || budgets[0] == 0
            || budgets.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(SpecError::BadBudgets);
        }
        let costs = costs.unwrap_or_else(|| budgets.iter().map(|&b| b as f64).collect());
        if costs.len() != budgets.len() || costs.iter().any(|c| !(MIN_COST..=MAX_COST).contains(c))
        {
            return Err(SpecError::BadCosts {
                budgets: budgets.len(),
                costs: costs.len(),
            });
        }
        Ok(Space {
            params,
            budgets,
            costs,
        })
    }

    pub fn params(&self) -> &[Param] {
        &self.params
    }

    pub fn dim(&self) -> usize {
        self.params.len()
    }

    pub fn budgets(&self) -> &[u64] {
        &self.budgets
    }

    pub fn costs(&self) -> &[f64] {
        &self.costs
    }

    pub fn tau_max(&self) -> u64 {
        *self.budgets.last().expect("budgets are non-empty")
    }

    /// The lowest values of θ's numeric form (a categorical parameter's first index).
    pub fn lows(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.lo()).collect()
    }

    /// The highest values of θ's numeric form (a categorical parameter's last index).
    pub fn highs(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.hi()).collect()
    }

    /// Index of a budget, or an error naming the allowed ones.
    pub fn budget_index(&self, tau: u64) -> Result<usize, SpecError> {
        self.budgets
            .iter()
            .position(|&b| b == tau)
            .ok_or_else(|| SpecError::UnknownBudget(tau, self.budgets.clone()))
    }

    pub fn cost_of(&self, tau: u64) -> Result<f64, SpecError> {
        Ok(self.costs[self.budget_index(tau)?])
    }

    /// Checks that θ (numeric form) has the right length, lies in the box (NaN is never
    /// inside) and is a whole number where the parameter is an int or a category's index.
    pub fn check_theta(&self, theta: &[f64]) -> Result<(), SpecError> {
        if theta.len() != self.dim() {
            return Err(SpecError::ThetaLength {
                got: theta.len(),
                want: self.dim(),
            });
        }
        for (index, (&value, p)) in theta.iter().zip(&self.params).enumerate() {
            if !(value >= p.lo() && value <= p.hi()) {
                return Err(SpecError::ThetaOutside {
                    index,
                    name: p.name.clone(),
                    value,
                    low: p.lo(),
                    high: p.hi(),
                });
            }
            if p.is_discrete() && value.fract() != 0.0 {
                return Err(SpecError::ThetaNotInteger {
                    index,
                    name: p.name.clone(),
                    value,
                });
            }
        }
        Ok(())
    }
}

/// How a study starts, before the model chooses. `Points(n)`: n points of a Latin hypercube,
/// each run at every budget (one run to τ_max with checkpoints). `CostAware`, a new study's
/// default: few points, most of them at the cheap budgets (docs/acquisition.md says which and
/// why).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(untagged)]
pub enum InitialDesign {
    Points(usize),
    Rule(InitialDesignRule),
}

impl<'de> Deserialize<'de> for InitialDesign {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // The same two forms as serialised; one message for anything else, where serde's
        // own for an untagged enum would name neither.
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Wire {
            Points(usize),
            Rule(InitialDesignRule),
        }
        match Wire::deserialize(d) {
            Ok(Wire::Points(n)) => Ok(InitialDesign::Points(n)),
            Ok(Wire::Rule(r)) => Ok(InitialDesign::Rule(r)),
            Err(_) => Err(serde::de::Error::custom(
                "expected a number of points (1 to 10000) or \"cost_aware\"",
            )),
        }
    }
}

/// The named initial designs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialDesignRule {
    CostAware,
}

impl InitialDesign {
    pub const COST_AWARE: InitialDesign = InitialDesign::Rule(InitialDesignRule::CostAware);

    fn check(self) -> Result<Self, SpecError> {
        match self {
            InitialDesign::Points(n) if !(1..=10_000).contains(&n) => {
                Err(SpecError::BadInitialDesign(n))
            }
            _ => Ok(self),
        }
    }
}

impl utoipa::PartialSchema for InitialDesign {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{ObjectBuilder, OneOfBuilder, Type};
        OneOfBuilder::new()
            .item(
                ObjectBuilder::new()
                    .schema_type(Type::Integer)
                    .minimum(Some(1))
                    .maximum(Some(10_000))
                    .description(Some("points, each run at every budget")),
            )
            .item(
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .enum_values(Some(["cost_aware"])),
            )
            .into()
    }
}

impl ToSchema for InitialDesign {}

impl std::fmt::Display for InitialDesign {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InitialDesign::Points(n) => write!(f, "{n}"),
            InitialDesign::Rule(InitialDesignRule::CostAware) => f.write_str("cost-aware"),
        }
    }
}

impl From<usize> for InitialDesign {
    fn from(points: usize) -> Self {
        InitialDesign::Points(points)
    }
}

/// Which θs BESD's recommendation is chosen among: anywhere in Θ (the paper's argmax of the
/// posterior mean at τ_max), or the θs run to at least half of τ_max, a new checkpointed
/// study's default (docs/acquisition.md says why).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RecommendFrom {
    #[default]
    Space,
    LongRuns,
}

impl RecommendFrom {
    /// A new study's: long runs where they are plentiful (a checkpointed run reports every
    /// budget it passes), the whole space elsewhere.
    pub fn default_for(checkpoints: bool) -> Self {
        if checkpoints {
            RecommendFrom::LongRuns
        } else {
            RecommendFrom::Space
        }
    }

    pub fn is_space(&self) -> bool {
        *self == RecommendFrom::Space
    }
}

/// Everything the optimisation engine needs to know about a study: the space, the goal, the
/// strategy, the size of the initial design and the seed. An engine's answers are a pure
/// function of its spec and its history, which is what makes restarts reproducible.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudySpec {
    pub space: Space,
    pub goal: Goal,
    pub strategy: Strategy,
    pub initial_design: InitialDesign,
    pub seed: u64,
    /// One run to τ_max reports every smaller budget it passes (simulated workers).
    pub checkpoints: bool,
    /// The model's budget feature; [`StudySpec::new`] gives the paper's `linear`.
    pub fidelity_kernel: FidelityKernel,
    /// Where besd's θ* comes from; [`StudySpec::new`] gives the paper's whole space.
    pub recommend_from: RecommendFrom,
}

impl StudySpec {
    /// The size of a checkpointed study's cost-aware design, and of every design before
    /// cost-aware ones (the paper's).
    pub const PAPER_INITIAL_DESIGN: usize = 10;

    pub fn new(
        space: Space,
        goal: Goal,
        strategy: Strategy,
        initial_design: impl Into<InitialDesign>,
        seed: u64,
        checkpoints: bool,
    ) -> Result<Self, SpecError> {
        Ok(StudySpec {
            space,
            goal,
            strategy,
            initial_design: initial_design.into().check()?,
            seed,
            checkpoints,
            fidelity_kernel: FidelityKernel::Linear,
            recommend_from: RecommendFrom::Space,
        })
    }

    pub fn with_recommend_from(self, recommend_from: RecommendFrom) -> Self {
        StudySpec {
            recommend_from,
            ..self
        }
    }

    /// The number of θ points of the initial design's Latin hypercube. A cost-aware design
    /// has d + 1 (at least 3): on bench-optimizer's functions it was best or level with 10
    /// and 2(d + 1) at every cost fraction. A checkpointed study keeps the paper's 10 runs to
    /// τ_max: each reports every budget, and fewer, cheaper runs did worse on GW20.
    pub fn initial_points(&self) -> usize {
        match self.initial_design {
            InitialDesign::Points(n) => n,
            InitialDesign::Rule(InitialDesignRule::CostAware) if self.checkpoints => {
                Self::PAPER_INITIAL_DESIGN
            }
            InitialDesign::Rule(InitialDesignRule::CostAware) => (self.space.dim() + 1).max(3),
        }
    }

    pub fn with_fidelity_kernel(self, fidelity_kernel: FidelityKernel) -> Self {
        StudySpec {
            fidelity_kernel,
            ..self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(name: &str, low: f64, high: f64) -> Param {
        Param::float(name, low, high)
    }

    #[test]
    fn costs_default_to_budgets() {
        let s = Space::new(vec![p("a", 0.0, 1.0)], vec![2, 5, 9], None).unwrap();
        assert_eq!(s.costs(), &[2.0, 5.0, 9.0]);
        assert_eq!(s.tau_max(), 9);
        assert_eq!(s.cost_of(5).unwrap(), 5.0);
        assert!(matches!(s.cost_of(4), Err(SpecError::UnknownBudget(4, _))));
    }

    #[test]
    fn rejects_bad_specs() {
        assert_eq!(
            Space::new(vec![], vec![1], None),
            Err(SpecError::BadDimension(0))
        );
        assert!(matches!(
            Space::new(vec![p("a", 1.0, 1.0)], vec![1], None),
            Err(SpecError::BadInterval { .. })
        ));
        assert!(matches!(
            Space::new(vec![p("a", f64::NAN, 1.0)], vec![1], None),
            Err(SpecError::BadInterval { .. })
        ));
        assert!(matches!(
            Space::new(vec![p("a", 0.0, 1.0), p("a", 0.0, 1.0)], vec![1], None),
            Err(SpecError::BadParamName(_))
        ));
        for budgets in [vec![], vec![0, 1], vec![3, 3], vec![4, 2]] {
            assert_eq!(
                Space::new(vec![p("a", 0.0, 1.0)], budgets, None),
                Err(SpecError::BadBudgets)
            );
        }
        assert!(matches!(
            Space::new(vec![p("a", 0.0, 1.0)], vec![1, 2], Some(vec![1.0])),
            Err(SpecError::BadCosts { .. })
        ));
        assert!(matches!(
            Space::new(vec![p("a", 0.0, 1.0)], vec![1], Some(vec![-1.0])),
            Err(SpecError::BadCosts { .. })
        ));
    }

    #[test]
    fn rejects_specs_whose_arithmetic_would_overflow() {
        for (low, high) in [
            (-1e308, 1e308),
            (1e300, 1.5e300),
            (0.0, 5e-324),
            (0.0, 1e-101),
        ] {
            assert!(
                matches!(
                    Space::new(vec![p("a", low, high)], vec![1], None),
                    Err(SpecError::BadInterval { .. })
                ),
                "[{low}, {high}]"
            );
        }
        for (low, high) in [(-MAX_BOUND, MAX_BOUND), (0.0, MIN_WIDTH)] {
            assert!(Space::new(vec![p("a", low, high)], vec![1], None).is_ok());
        }
        for cost in [1e-300, 1e-13, 1e21, f64::MAX] {
            assert!(matches!(
                Space::new(vec![p("a", 0.0, 1.0)], vec![1], Some(vec![cost])),
                Err(SpecError::BadCosts { .. })
            ));
        }
        // Default costs are the budgets, and every u64 budget is a valid cost.
        assert!(Space::new(vec![p("a", 0.0, 1.0)], vec![1, u64::MAX], None).is_ok());
        let many: Vec<Param> = (0..=MAX_PARAMS)
            .map(|i| p(&format!("p{i}"), 0.0, 1.0))
            .collect();
        assert_eq!(
            Space::new(many, vec![1], None),
            Err(SpecError::BadDimension(MAX_PARAMS + 1))
        );
        let budgets: Vec<u64> = (1..=MAX_BUDGETS as u64 + 1).collect();
        assert_eq!(
            Space::new(vec![p("a", 0.0, 1.0)], budgets, None),
            Err(SpecError::BadBudgets)
        );
    }

    #[test]
    fn theta_must_be_inside_the_box() {
        let s = Space::new(vec![p("a", 0.0, 1.0), p("b", -2.0, 2.0)], vec![1], None).unwrap();
        assert!(s.check_theta(&[0.0, 2.0]).is_ok());
        assert!(matches!(
            s.check_theta(&[0.0]),
            Err(SpecError::ThetaLength { got: 1, want: 2 })
        ));
        assert!(matches!(
            s.check_theta(&[0.5, 2.5]),
            Err(SpecError::ThetaOutside { index: 1, .. })
        ));
        assert!(s.check_theta(&[f64::NAN, 0.0]).is_err());
    }

    fn bad_param(param: Param) -> String {
        match Space::new(vec![param], vec![1], None) {
            Err(SpecError::BadParam { why, .. }) => why,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn checks_every_rule_of_the_parameter_types() {
        let ok = |param: Param| Space::new(vec![param], vec![1], None).is_ok();
        assert!(ok(Param::int("n", -3, 3)));
        assert!(ok(Param::int("n", 1, 1024).log()));
        assert!(ok(Param::float("lr", 1e-5, 1.0).log()));
        assert!(ok(Param::categorical("c", &["only"])));
        let many: Vec<String> = (0..MAX_CHOICES).map(|i| format!("c{i}")).collect();
        let names: Vec<&str> = many.iter().map(String::as_str).collect();
        assert!(ok(Param::categorical("c", &names)));

        assert!(bad_param(Param::float("lr", 0.0, 1.0).log()).contains("log scale"));
        assert!(bad_param(Param::float("lr", -1.0, 1.0).log()).contains("log scale"));
        assert!(bad_param(Param::float("lr", 1.0, 1.0 + 1e-12).log()).contains("log scale"));
        let half = Param {
            low: Some(0.5),
            ..Param::int("n", 0, 3)
        };
        assert!(bad_param(half).contains("integer bounds"));
        assert!(bad_param(Param::int("n", 0, 1 << 54)).contains("integer bounds"));
        assert!(bad_param(Param::categorical("c", &[])).contains("1 to 64"));
        let mut too_many = names.clone();
        too_many.push("extra");
        assert!(bad_param(Param::categorical("c", &too_many)).contains("1 to 64"));
        assert!(bad_param(Param::categorical("c", &["a", ""])).contains("characters"));
        let long = "x".repeat(MAX_CHOICE_LEN + 1);
        assert!(bad_param(Param::categorical("c", &["a", &long])).contains("characters"));
        assert!(bad_param(Param::categorical("c", &["a", "b", "a"])).contains("twice"));
        let with_bounds = Param {
            low: Some(0.0),
            ..Param::categorical("c", &["a"])
        };
        assert!(bad_param(with_bounds).contains("not low"));
        let with_choices = Param {
            choices: Some(vec!["a".into()]),
            ..Param::float("x", 0.0, 1.0)
        };
        assert!(bad_param(with_choices).contains("only a categorical"));
        let no_high = Param {
            high: None,
            ..Param::float("x", 0.0, 1.0)
        };
        assert!(bad_param(no_high).contains("needs low and high"));
        assert!(bad_param(Param {
            choices: None,
            ..Param::categorical("c", &["a"])
        })
        .contains("needs choices"));
    }

    #[test]
    fn a_parameter_without_type_reads_and_writes_as_before() {
        let old = r#"{"name":"a","low":0.0,"high":9.0}"#;
        let p: Param = serde_json::from_str(old).unwrap();
        assert_eq!(p, Param::float("a", 0.0, 9.0));
        assert_eq!(serde_json::to_string(&p).unwrap(), old);
        let typed: Param = serde_json::from_str(
            r#"{"name":"a","type":"float","low":0.0,"high":9.0,"scale":"linear"}"#,
        )
        .unwrap();
        assert_eq!(typed, p);
        let c: Param =
            serde_json::from_str(r#"{"name":"m","type":"categorical","choices":["Fe","Co"]}"#)
                .unwrap();
        assert_eq!(c, Param::categorical("m", &["Fe", "Co"]));
        assert!(serde_json::from_str::<Param>(r#"{"name":"m","type":"text"}"#).is_err());
        assert!(
            serde_json::from_str::<Param>(r#"{"name":"m","low":0,"high":1,"scale":"ln"}"#).is_err()
        );
    }

    #[test]
    fn discrete_coordinates_must_be_whole() {
        let s = Space::new(
            vec![Param::int("n", 0, 4), Param::categorical("c", &["a", "b"])],
            vec![1],
            None,
        )
        .unwrap();
        assert_eq!((s.lows(), s.highs()), (vec![0.0, 0.0], vec![4.0, 1.0]));
        assert!(s.check_theta(&[4.0, 1.0]).is_ok());
        assert!(matches!(
            s.check_theta(&[2.5, 1.0]),
            Err(SpecError::ThetaNotInteger { index: 0, .. })
        ));
        assert!(matches!(
            s.check_theta(&[2.0, 0.5]),
            Err(SpecError::ThetaNotInteger { index: 1, .. })
        ));
        assert!(matches!(
            s.check_theta(&[2.0, 2.0]),
            Err(SpecError::ThetaOutside { index: 1, .. })
        ));
    }
}
