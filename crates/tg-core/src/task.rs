//! Task affordance functions (thesis 4.3.2, Algorithms 2-4; 6.2, Table 6.2), the viable
//! grasp test (thesis 6.1, eq. 6.1) and tasks that users define in the configuration.
//!
//! **Built-in tasks** read a [`MetricVector`]; -inf means infeasible for the task.
//! - pick (Alg. 4): `-sum E_h`.
//! - cut (Alg. 3): `U_tau` where `eps >= tau_eps` and `U_g >= tau_U_g`, else -inf.
//! - beat (Alg. 2): `I / E_i` where `eps >= tau_eps`, `delta >= tau_delta` and (the
//!   poster's extra condition) `sum E_h` is finite, else -inf.
//!
//! The algorithms reject with `<` (`if eps < tau_eps ... return -inf`), so a metric equal
//! to its threshold passes. A NaN metric that a task reads makes it -inf (the literal
//! `eps < tau` would let NaN through), and so does a NaN result (`0 / 0`). Infeasible LP
//! metrics keep the values [`crate::lp`] gives them: `E_h = +inf` makes pick -inf;
//! `U_tau = 0` makes cut 0; `E_i = +inf` makes beat `I / inf = 0`, the lowest feasible
//! value, as Alg. 2 computes it (with force closure E_i is always finite).
//!
//! **Threshold modes** (Table 6.2), tau_eps / tau_U_g / tau_delta: `default` 0.3 / tau_U_g
//! / 0.95, `no_robustness` -inf / tau_U_g / 0.95, `extra_robustness` 0.5 / tau_U_g / 0.95.
//!
//! **Viable** (eq. 6.1): `eps > 0.15` and `sum E_h < 250`, both strict; NaN is not viable.
//!
//! **The U_g threshold in our units.** The thesis' tau_U_g = 10 was in the units of its
//! (unit-less) Princeton meshes and of its U_g, a quadric fitted to the one-ring of the
//! use triangle. That U_g reads the tessellation: at a sharp edge it scales like 1/h^2
//! with the mesh spacing h, and in the use triangle's own frame the far bevel of a wedge
//! folds back under the near one, so on the built-in knives a 20 degree cutting edge read
//! about 1e4 1/m^2, below the 2 mm spine (1e6), the fused heel's slivers (up to 1e11) and
//! the handles' rounded corners (1e4), and cut's argmax went to the handle, the spine or
//! the heel (measured with the `task_argmax` example's per-region report: edge uses lost
//! on 4 of the 5 blades). So our U_g is fitted to the surface within
//! [`crate::evaluate::DEFAULT_U_G_RADIUS_M`] = 2 mm of the use point, in the patch's
//! mean-normal frame ([`crate::curvature::patch_geometry`]): it measures the shape at the
//! scale of a cut, not the mesh (the thesis' one-ring stays available with radius 0,
//! with its own threshold, 50 1/m^2 on these meshes). 2 mm is about the width of a knife's
//! spine and a tenth of a handle: small enough that a use point must be on the edge to
//! see it, large enough to span any bevel triangle's width across the edge.
//!
//! The threshold was derived on the built-in kitchen_knife, meat_cleaver and paring_knife
//! with three populations (the test below recomputes them):
//! - *edge*: points of the triangles at the cutting edge
//!   ([`crate::objects::build_detailed`]'s `cutting_edges`) within 0.25 mm of it (a 13 x 13
//!   barycentric grid per triangle) and the edge's segment midpoints, 6974 points;
//! - *flat blade face*: the centroid and three off-centre points of every blade triangle
//!   whose normal is within 2.6 degrees of +-z and whose 2 mm patch meets only such
//!   triangles, 5628 points;
//! - *the rest*: the centroid of every other triangle more than 3 mm from the edge and
//!   20 mm from the tip (the spine, the heel, the handle, the bevel's upper part), 4655
//!   points. The last 2 cm before a tip are left out: there a blade narrows to a point
//!   and is as sharp as its edge.
//!
//! Measured (1/m^2): edge min 2.4e8 (the cleaver's front corner, where the edge meets the
//! square front), 5th percentiles 4.1e8 to 1.4e9, medians 5.3e8 to 1.7e9; flat faces max
//! 1.5; the rest: medians 1.5e3 to 5.2e3, 99th percentiles 1.1e6 to 8.4e6, max 8.1e7 (the
//! kitchen knife's spine 22 mm from its tip). [`U_G_CUT_THRESHOLD_PER_M2`] = 1e8 lies
//! between the rest's maximum and the edge's minimum: every edge point passes (by 2.4x at
//! the worst), every flat face point fails, and so does every spine, heel and handle
//! point (by 1.2x at the worst, by 12x at the rest's 99th percentile); a test asserts all
//! three. With it, cut's argmax over 5000 unbiased Barrett grasps per blade (the
//! `task_argmax` example, `no_robustness` mode) lies on the cutting edge of every
//! built-in blade: kitchen knife 0.03 mm from the edge line, paring knife 0.51 mm,
//! cleaver 0.97 mm, dagger 0.46 mm, sword 0.17 mm. The value holds for any mesh that
//! resolves the shape at 2 mm; a patch radius of another size needs its own threshold
//! ([`TaskConfig::u_g_threshold_per_m2`]), as U_g scales like 1/radius^2 at an edge.
//!
//! **User tasks** ([`TaskSpec`]) give a requirement and a score as expressions over the
//! metric names, compiled once ([`Expr`]) and evaluated without allocation:
//! - names: `eps`, `I`, `E_i`, `E_h` (= `E_h_sum`, the sum of the six), `E_h_sum`,
//!   `E_h0` .. `E_h5` or `E_h[0]` .. `E_h[5]` (gravity +x, -x, +y, -y, +z, -z), `delta`,
//!   `U_tau`, `U_g`, the thresholds of the mode being scored `tau_eps`, `tau_delta`,
//!   `tau_U_g`, and the constants `inf`, `pi`, `true`, `false`;
//! - numbers: `12`, `0.5`, `.5`, `1e-3`; operators by rising precedence: `||` (`or`),
//!   `&&` (`and`), comparisons `< <= > >= == !=` (not chained), `+ -`, `* /`, unary
//!   `- !` (`not`), `^` (power, right-associative, so `-2^2 = -4`); parentheses;
//! - functions: `min(a, b, ..)`, `max(a, b, ..)`, `abs`, `sqrt`, `ln`, `exp`.
//!
//! Nothing else exists: no assignment, no strings, no other function, so an expression
//! cannot run code or reach anything outside its metric vector. Types are checked at
//! compile time (the requirement is a condition, the score a number) and every error
//! names the offending token and its 1-based column (in characters). Arithmetic is IEEE
//! (`1 / 0 = inf`, `ln(0) = -inf`); NaN means "unknown": a comparison with a NaN side is
//! unknown, `&&` and `||` follow three-valued logic (`false && unknown = false`,
//! `true || unknown = true`), `min`/`max` propagate NaN. A task is -inf unless its
//! requirement is definitely true, and -inf where its score is NaN; with these rules
//! `require = "eps >= tau_eps && U_g >= tau_U_g"`, `score = "U_tau"` is exactly cut.

use std::fmt;

use crate::metrics::MetricVector;

/// The cut threshold on U_g in 1/m^2 for the default 2 mm patch (Table 6.2's tau_U_g = 10 re-derived; see the module doc).
pub const U_G_CUT_THRESHOLD_PER_M2: f64 = 1e8;

/// tau_eps of the viable-grasp test (thesis eq. 6.1).
pub const VIABLE_EPS: f64 = 0.15;

/// tau_E_h of the viable-grasp test (thesis eq. 6.1): the bound on sum E_h.
pub const VIABLE_E_H_SUM: f64 = 250.0;

/// The names of the built-in tasks, which user tasks may not take.
pub const RESERVED_NAMES: [&str; 4] = ["pick", "cut", "beat", "viable"];

/// Longest accepted expression, in characters.
const MAX_EXPR_CHARS: usize = 2000;

/// Deepest accepted nesting of parentheses, function calls and unary operators.
const MAX_NESTING: usize = 32;

/// Evaluation stack size: expressions needing more are rejected at compile time.
const MAX_STACK: usize = 64;

/// Most arguments of `min` / `max`.
const MAX_ARGS: usize = 16;

/// Longest accepted task name.
const MAX_NAME_CHARS: usize = 64;

/// A threshold mode of Table 6.2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThresholdMode {
    /// tau_eps = 0.3.
    Default,
    /// tau_eps = -inf: no robustness required.
    NoRobustness,
    /// tau_eps = 0.5: extra robustness required.
    ExtraRobustness,
}

impl ThresholdMode {
    /// The three modes in the order of Table 6.2.
    pub const ALL: [ThresholdMode; 3] = [Self::Default, Self::NoRobustness, Self::ExtraRobustness];

    /// The mode's configuration name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Default => "default",
            Self::NoRobustness => "no_robustness",
            Self::ExtraRobustness => "extra_robustness",
        }
    }

    /// The mode's thresholds (Table 6.2) with `u_g` as tau_U_g (1/m^2).
    pub fn thresholds(self, u_g: f64) -> Thresholds {
        let eps = match self {
            Self::Default => 0.3,
            Self::NoRobustness => f64::NEG_INFINITY,
            Self::ExtraRobustness => 0.5,
        };
        Thresholds {
            eps,
            u_g,
            delta: 0.95,
        }
    }
}

impl fmt::Display for ThresholdMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The thresholds the built-in tasks test against (Table 6.2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Thresholds {
    /// tau_eps: least epsilon of cut and beat.
    pub eps: f64,
    /// tau_U_g: least U_g of cut (1/m^2).
    pub u_g: f64,
    /// tau_delta: least delta of beat.
    pub delta: f64,
}

impl Thresholds {
    /// Table 6.2's thresholds of `mode` with the default tau_U_g.
    pub fn of(mode: ThresholdMode) -> Self {
        mode.thresholds(U_G_CUT_THRESHOLD_PER_M2)
    }
}

impl Default for Thresholds {
    fn default() -> Self {
        Self::of(ThresholdMode::Default)
    }
}

/// -inf for NaN: a task value that is not a number is infeasible.
fn feasible_or_neg_inf(x: f64) -> f64 {
    if x.is_nan() { f64::NEG_INFINITY } else { x }
}

/// Viable grasp (thesis eq. 6.1): `eps > 0.15` and `sum E_h < 250`.
pub fn viable(m: &MetricVector) -> bool {
    m.eps > VIABLE_EPS && m.e_h_sum() < VIABLE_E_H_SUM
}

/// pick (thesis Alg. 4): `-sum E_h`; -inf where any E_h is infeasible or NaN.
pub fn pick(m: &MetricVector) -> f64 {
    feasible_or_neg_inf(-m.e_h_sum())
}

/// cut (thesis Alg. 3): `U_tau` where `eps >= tau_eps` and `U_g >= tau_U_g`, else -inf.
pub fn cut(m: &MetricVector, th: &Thresholds) -> f64 {
    // Written as the positive condition so that a NaN metric fails it.
    if m.eps >= th.eps && m.u_g >= th.u_g {
        feasible_or_neg_inf(m.u_tau)
    } else {
        f64::NEG_INFINITY
    }
}

/// beat (thesis Alg. 2): `I / E_i` where `eps >= tau_eps`, `delta >= tau_delta` and
/// `sum E_h` is finite, else -inf.
pub fn beat(m: &MetricVector, th: &Thresholds) -> f64 {
    if m.eps >= th.eps && m.delta >= th.delta && m.e_h_sum() < f64::INFINITY {
        feasible_or_neg_inf(m.inertia / m.e_i)
    } else {
        f64::NEG_INFINITY
    }
}

/// A built-in task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BuiltinTask {
    /// Pick (Alg. 4).
    Pick,
    /// Cut (Alg. 3).
    Cut,
    /// Beat (Alg. 2).
    Beat,
}

impl BuiltinTask {
    /// The three built-in tasks.
    pub const ALL: [BuiltinTask; 3] = [Self::Pick, Self::Cut, Self::Beat];

    /// The task's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pick => "pick",
            Self::Cut => "cut",
            Self::Beat => "beat",
        }
    }

    /// The task's value on `m` under thresholds `th` (pick ignores them).
    pub fn score(self, m: &MetricVector, th: &Thresholds) -> f64 {
        match self {
            Self::Pick => pick(m),
            Self::Cut => cut(m, th),
            Self::Beat => beat(m, th),
        }
    }
}

// ---------------------------------------------------------------------------
// Expressions
// ---------------------------------------------------------------------------

/// An expression that does not compile: the offending token, its column and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("column {column}, at `{token}`: {message}")]
pub struct ExprError {
    /// 1-based column of the token, in characters.
    pub column: usize,
    /// The offending token as written (`end of expression` past the end).
    pub token: String,
    /// What is wrong.
    pub message: String,
}

/// The type of an expression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExprType {
    /// A real number.
    Number,
    /// A condition: true, false or (with NaN inputs) unknown.
    Condition,
}

impl ExprType {
    fn describe(self) -> &'static str {
        match self {
            Self::Number => "a number",
            Self::Condition => "a condition (true/false)",
        }
    }
}

/// Input slots of an expression, in the order [`inputs`] fills them.
const NAMES: [(&str, u8); 17] = [
    ("eps", 0),
    ("I", 1),
    ("E_i", 2),
    ("E_h0", 3),
    ("E_h1", 4),
    ("E_h2", 5),
    ("E_h3", 6),
    ("E_h4", 7),
    ("E_h5", 8),
    ("E_h_sum", 9),
    ("E_h", 9),
    ("delta", 10),
    ("U_tau", 11),
    ("U_g", 12),
    ("tau_eps", 13),
    ("tau_delta", 14),
    ("tau_U_g", 15),
];

/// Number of input slots.
const SLOTS: usize = 16;

/// Slot of `E_h0`; `E_h[k]` is slot `E_H0_SLOT + k`.
const E_H0_SLOT: u8 = 3;

/// The names an expression may read, for messages.
const KNOWN: &str = "eps, I, E_i, E_h, E_h_sum, E_h0..E_h5, E_h[0]..E_h[5], delta, U_tau, U_g, \
                     tau_eps, tau_delta, tau_U_g, inf, pi, true, false";

/// The expression inputs of one metric vector under thresholds `th`.
fn inputs(m: &MetricVector, th: &Thresholds) -> [f64; SLOTS] {
    let [e0, e1, e2, e3, e4, e5] = m.e_h;
    [
        m.eps,
        m.inertia,
        m.e_i,
        e0,
        e1,
        e2,
        e3,
        e4,
        e5,
        m.e_h_sum(),
        m.delta,
        m.u_tau,
        m.u_g,
        th.eps,
        th.delta,
        th.u_g,
    ]
}

/// One instruction of a compiled expression (postfix).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    Const(f64),
    Load(u8),
    Neg,
    Not,
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
    Min(u8),
    Max(u8),
    Abs,
    Sqrt,
    Ln,
    Exp,
}

impl Op {
    /// Net change of the stack depth.
    fn stack_effect(self) -> isize {
        match self {
            Op::Const(_) | Op::Load(_) => 1,
            Op::Neg | Op::Not | Op::Abs | Op::Sqrt | Op::Ln | Op::Exp => 0,
            Op::Min(n) | Op::Max(n) => 1 - n as isize,
            _ => -1,
        }
    }
}

const TRUE: f64 = 1.0;
const FALSE: f64 = 0.0;

fn truth(b: bool) -> f64 {
    if b { TRUE } else { FALSE }
}

/// A comparison: unknown (NaN) when either side is NaN.
fn compare(a: f64, b: f64, f: fn(f64, f64) -> bool) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        truth(f(a, b))
    }
}

/// A compiled expression over the metric names (see the module doc for the language).
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    ops: Vec<Op>,
    ty: ExprType,
}

impl Expr {
    /// Compiles `source` (of either type).
    pub fn parse(source: &str) -> Result<Self, ExprError> {
        let tokens = lex(source)?;
        let mut p = Parser {
            tokens,
            pos: 0,
            ops: Vec::new(),
            nesting: 0,
        };
        let (ty, _) = p.or()?;
        let end = p.peek();
        if end.kind != Tok::End {
            return Err(p.error_at(
                &end,
                "unexpected here: an operator or the end of the expression was expected",
            ));
        }
        let mut depth = 0isize;
        let mut max = 0isize;
        for op in &p.ops {
            depth += op.stack_effect();
            max = max.max(depth);
        }
        if max > MAX_STACK as isize {
            return Err(ExprError {
                column: 1,
                token: first_token(source),
                message: format!("too complex: needs more than {MAX_STACK} values at once"),
            });
        }
        Ok(Self { ops: p.ops, ty })
    }

    /// Compiles `source` and checks that it is of type `ty`.
    pub fn parse_as(source: &str, ty: ExprType) -> Result<Self, ExprError> {
        let e = Self::parse(source)?;
        if e.ty != ty {
            return Err(ExprError {
                column: 1,
                token: first_token(source),
                message: format!(
                    "must be {}, but this expression is {}",
                    ty.describe(),
                    e.ty.describe()
                ),
            });
        }
        Ok(e)
    }

    /// The expression's type.
    pub fn ty(&self) -> ExprType {
        self.ty
    }

    /// The value on `m` under thresholds `th`: a number, or for a condition 1 (true), 0
    /// (false) or NaN (unknown).
    pub fn eval(&self, m: &MetricVector, th: &Thresholds) -> f64 {
        self.run(&inputs(m, th))
    }

    fn run(&self, x: &[f64; SLOTS]) -> f64 {
        let mut stack = Stack::default();
        for op in &self.ops {
            match *op {
                Op::Const(c) => stack.push(c),
                Op::Load(slot) => stack.push(x.get(usize::from(slot)).copied().unwrap_or(f64::NAN)),
                Op::Neg => stack.unary(|a| -a),
                Op::Not => stack.unary(|a| if a.is_nan() { a } else { TRUE - a }),
                Op::Abs => stack.unary(f64::abs),
                Op::Sqrt => stack.unary(f64::sqrt),
                Op::Ln => stack.unary(f64::ln),
                Op::Exp => stack.unary(f64::exp),
                Op::Add => stack.binary(|a, b| a + b),
                Op::Sub => stack.binary(|a, b| a - b),
                Op::Mul => stack.binary(|a, b| a * b),
                Op::Div => stack.binary(|a, b| a / b),
                Op::Pow => stack.binary(f64::powf),
                Op::Lt => stack.binary(|a, b| compare(a, b, |a, b| a < b)),
                Op::Le => stack.binary(|a, b| compare(a, b, |a, b| a <= b)),
                Op::Gt => stack.binary(|a, b| compare(a, b, |a, b| a > b)),
                Op::Ge => stack.binary(|a, b| compare(a, b, |a, b| a >= b)),
                Op::Eq => stack.binary(|a, b| compare(a, b, |a, b| a == b)),
                Op::Ne => stack.binary(|a, b| compare(a, b, |a, b| a != b)),
                // Three-valued logic: a definite side decides, else unknown stays unknown.
                Op::And => stack.binary(|a, b| {
                    if a == FALSE || b == FALSE {
                        FALSE
                    } else if a.is_nan() || b.is_nan() {
                        f64::NAN
                    } else {
                        TRUE
                    }
                }),
                Op::Or => stack.binary(|a, b| {
                    if a == TRUE || b == TRUE {
                        TRUE
                    } else if a.is_nan() || b.is_nan() {
                        f64::NAN
                    } else {
                        FALSE
                    }
                }),
                Op::Min(n) => stack.fold(n, f64::min),
                Op::Max(n) => stack.fold(n, f64::max),
            }
        }
        stack.pop()
    }
}

/// The fixed evaluation stack; compile-time checks keep it within bounds, and an
/// out-of-bounds access reads NaN instead of panicking.
struct Stack {
    values: [f64; MAX_STACK],
    len: usize,
}

impl Default for Stack {
    fn default() -> Self {
        Self {
            values: [0.0; MAX_STACK],
            len: 0,
        }
    }
}

impl Stack {
    fn push(&mut self, v: f64) {
        if let Some(slot) = self.values.get_mut(self.len) {
            *slot = v;
        }
        self.len += 1;
    }

    fn pop(&mut self) -> f64 {
        self.len = self.len.saturating_sub(1);
        self.values.get(self.len).copied().unwrap_or(f64::NAN)
    }

    fn unary(&mut self, f: impl Fn(f64) -> f64) {
        let a = self.pop();
        self.push(f(a));
    }

    fn binary(&mut self, f: impl Fn(f64, f64) -> f64) {
        let b = self.pop();
        let a = self.pop();
        self.push(f(a, b));
    }

    /// Folds the top `n` values, NaN if any is NaN (`f64::min` alone would skip it).
    fn fold(&mut self, n: u8, f: fn(f64, f64) -> f64) {
        let mut acc = self.pop();
        for _ in 1..n {
            let v = self.pop();
            acc = if acc.is_nan() || v.is_nan() {
                f64::NAN
            } else {
                f(acc, v)
            };
        }
        self.push(acc);
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok {
    Num(f64),
    Ident,
    LParen,
    RParen,
    LBracket,
    RBracket,
    Comma,
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    Lt,
    Le,
    Gt,
    Ge,
    EqEq,
    Ne,
    AndAnd,
    OrOr,
    Bang,
    End,
}

#[derive(Debug, Clone)]
struct Token<'a> {
    kind: Tok,
    text: &'a str,
    /// 1-based column in characters.
    column: usize,
}

/// The first token of `source` as written, for errors about the whole expression.
fn first_token(source: &str) -> String {
    match lex(source) {
        Ok(t) => t
            .first()
            .filter(|t| t.kind != Tok::End)
            .map_or_else(|| "end of expression".to_string(), |t| t.text.to_string()),
        Err(e) => e.token,
    }
}

fn lex(source: &str) -> Result<Vec<Token<'_>>, ExprError> {
    let chars: Vec<(usize, char)> = source.char_indices().collect();
    if chars.len() > MAX_EXPR_CHARS {
        let (at, c) = chars.get(MAX_EXPR_CHARS).copied().unwrap_or((0, ' '));
        return Err(ExprError {
            column: MAX_EXPR_CHARS + 1,
            token: source.get(at..at + c.len_utf8()).unwrap_or("").to_string(),
            message: format!("the expression is longer than {MAX_EXPR_CHARS} characters"),
        });
    }
    let byte_at = |i: usize| chars.get(i).map_or(source.len(), |&(b, _)| b);
    let mut tokens = Vec::new();
    let mut i = 0;
    while let Some(&(start, c)) = chars.get(i) {
        let column = i + 1;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        let next = chars.get(i + 1).map(|&(_, c)| c);
        let (kind, len) =
            if c.is_ascii_digit() || (c == '.' && next.is_some_and(|n| n.is_ascii_digit())) {
                let mut j = i;
                let digits = |j: &mut usize| {
                    while chars.get(*j).is_some_and(|&(_, c)| c.is_ascii_digit()) {
                        *j += 1;
                    }
                };
                digits(&mut j);
                if chars.get(j).is_some_and(|&(_, c)| c == '.') {
                    j += 1;
                    digits(&mut j);
                }
                if chars.get(j).is_some_and(|&(_, c)| c == 'e' || c == 'E') {
                    j += 1;
                    if chars.get(j).is_some_and(|&(_, c)| c == '+' || c == '-') {
                        j += 1;
                    }
                    digits(&mut j);
                }
                // A number runs into letters or digits only by mistake (`2x`, `1e`).
                while chars
                    .get(j)
                    .is_some_and(|&(_, c)| c.is_alphanumeric() || c == '_' || c == '.')
                {
                    j += 1;
                }
                let text = source.get(start..byte_at(j)).unwrap_or("");
                match text.parse::<f64>() {
                    Ok(v)
                        if text
                            .bytes()
                            .all(|b| b.is_ascii_digit() || b"+-.eE".contains(&b)) =>
                    {
                        (Tok::Num(v), j - i)
                    }
                    _ => {
                        return Err(ExprError {
                            column,
                            token: text.to_string(),
                            message: "not a number (numbers are written like 12, 0.5, .5 or 1e-3)"
                                .to_string(),
                        });
                    }
                }
            } else if c.is_alphabetic() || c == '_' {
                let mut j = i;
                while chars
                    .get(j)
                    .is_some_and(|&(_, c)| c.is_alphanumeric() || c == '_')
                {
                    j += 1;
                }
                (Tok::Ident, j - i)
            } else {
                let two = |k| (k, 2);
                let one = |k| (k, 1);
                match (c, next) {
                    ('<', Some('=')) => two(Tok::Le),
                    ('>', Some('=')) => two(Tok::Ge),
                    ('=', Some('=')) => two(Tok::EqEq),
                    ('!', Some('=')) => two(Tok::Ne),
                    ('&', Some('&')) => two(Tok::AndAnd),
                    ('|', Some('|')) => two(Tok::OrOr),
                    ('<', _) => one(Tok::Lt),
                    ('>', _) => one(Tok::Gt),
                    ('!', _) => one(Tok::Bang),
                    ('(', _) => one(Tok::LParen),
                    (')', _) => one(Tok::RParen),
                    ('[', _) => one(Tok::LBracket),
                    (']', _) => one(Tok::RBracket),
                    (',', _) => one(Tok::Comma),
                    ('+', _) => one(Tok::Plus),
                    ('-', _) => one(Tok::Minus),
                    ('*', _) => one(Tok::Star),
                    ('/', _) => one(Tok::Slash),
                    ('^', _) => one(Tok::Caret),
                    _ => {
                        let message = match c {
                            '=' => "there is no assignment: compare with `==`",
                            '&' => "logical and is `&&` (or `and`)",
                            '|' => "logical or is `||` (or `or`)",
                            ';' => "an expression is a single formula: no `;`",
                            '"' | '\'' => "there are no strings",
                            _ => "not part of the expression language",
                        };
                        return Err(ExprError {
                            column,
                            token: c.to_string(),
                            message: message.to_string(),
                        });
                    }
                }
            };
        tokens.push(Token {
            kind,
            text: source.get(start..byte_at(i + len)).unwrap_or(""),
            column,
        });
        i += len;
    }
    tokens.push(Token {
        kind: Tok::End,
        text: "end of expression",
        column: chars.len() + 1,
    });
    Ok(tokens)
}

struct Parser<'a> {
    tokens: Vec<Token<'a>>,
    pos: usize,
    ops: Vec<Op>,
    nesting: usize,
}

/// A parsed operand: its type and its first token (for messages).
type Parsed<'a> = (ExprType, Token<'a>);

impl<'a> Parser<'a> {
    fn peek(&self) -> Token<'a> {
        self.tokens
            .get(self.pos)
            .or(self.tokens.last())
            .cloned()
            .unwrap_or(Token {
                kind: Tok::End,
                text: "end of expression",
                column: 1,
            })
    }

    fn bump(&mut self) -> Token<'a> {
        let t = self.peek();
        if self.pos < self.tokens.len() {
            self.pos += 1;
        }
        t
    }

    fn error_at(&self, t: &Token<'_>, message: &str) -> ExprError {
        ExprError {
            column: t.column,
            token: t.text.to_string(),
            message: message.to_string(),
        }
    }

    fn is_word(t: &Token<'_>, word: &str) -> bool {
        t.kind == Tok::Ident && t.text == word
    }

    /// Checks both operands of a binary operator `op` are of type `want`.
    fn operands(
        &self,
        op: &Token<'_>,
        left: ExprType,
        right: ExprType,
        want: ExprType,
    ) -> Result<(), ExprError> {
        for (side, ty) in [("left", left), ("right", right)] {
            if ty != want {
                return Err(self.error_at(
                    op,
                    &format!(
                        "`{}` needs {} on both sides, its {side} side is {}",
                        op.text,
                        want.describe(),
                        ty.describe()
                    ),
                ));
            }
        }
        Ok(())
    }

    fn enter(&mut self, t: &Token<'_>) -> Result<(), ExprError> {
        self.nesting += 1;
        if self.nesting > MAX_NESTING {
            return Err(self.error_at(t, &format!("nested more than {MAX_NESTING} levels deep")));
        }
        Ok(())
    }

    fn or(&mut self) -> Result<Parsed<'a>, ExprError> {
        let (mut ty, first) = self.and()?;
        loop {
            let t = self.peek();
            if t.kind != Tok::OrOr && !Self::is_word(&t, "or") {
                return Ok((ty, first));
            }
            self.bump();
            let (right, _) = self.and()?;
            self.operands(&t, ty, right, ExprType::Condition)?;
            self.ops.push(Op::Or);
            ty = ExprType::Condition;
        }
    }

    fn and(&mut self) -> Result<Parsed<'a>, ExprError> {
        let (mut ty, first) = self.comparison()?;
        loop {
            let t = self.peek();
            if t.kind != Tok::AndAnd && !Self::is_word(&t, "and") {
                return Ok((ty, first));
            }
            self.bump();
            let (right, _) = self.comparison()?;
            self.operands(&t, ty, right, ExprType::Condition)?;
            self.ops.push(Op::And);
            ty = ExprType::Condition;
        }
    }

    fn comparison_op(kind: Tok) -> Option<Op> {
        Some(match kind {
            Tok::Lt => Op::Lt,
            Tok::Le => Op::Le,
            Tok::Gt => Op::Gt,
            Tok::Ge => Op::Ge,
            Tok::EqEq => Op::Eq,
            Tok::Ne => Op::Ne,
            _ => return None,
        })
    }

    fn comparison(&mut self) -> Result<Parsed<'a>, ExprError> {
        let (left, first) = self.sum()?;
        let t = self.peek();
        let Some(op) = Self::comparison_op(t.kind) else {
            return Ok((left, first));
        };
        self.bump();
        let (right, _) = self.sum()?;
        if matches!(op, Op::Eq | Op::Ne) {
            if left != right {
                return Err(self.error_at(
                    &t,
                    &format!(
                        "`{}` compares two numbers or two conditions, not {} with {}",
                        t.text,
                        left.describe(),
                        right.describe()
                    ),
                ));
            }
        } else {
            self.operands(&t, left, right, ExprType::Number)?;
        }
        let chained = self.peek();
        if Self::comparison_op(chained.kind).is_some() {
            return Err(self.error_at(&chained, "comparisons do not chain: write `a < b && b < c`"));
        }
        self.ops.push(op);
        Ok((ExprType::Condition, first))
    }

    fn sum(&mut self) -> Result<Parsed<'a>, ExprError> {
        let (mut ty, first) = self.product()?;
        loop {
            let t = self.peek();
            let op = match t.kind {
                Tok::Plus => Op::Add,
                Tok::Minus => Op::Sub,
                _ => return Ok((ty, first)),
            };
            self.bump();
            let (right, _) = self.product()?;
            self.operands(&t, ty, right, ExprType::Number)?;
            self.ops.push(op);
            ty = ExprType::Number;
        }
    }

    fn product(&mut self) -> Result<Parsed<'a>, ExprError> {
        let (mut ty, first) = self.unary()?;
        loop {
            let t = self.peek();
            let op = match t.kind {
                Tok::Star => Op::Mul,
                Tok::Slash => Op::Div,
                _ => return Ok((ty, first)),
            };
            self.bump();
            let (right, _) = self.unary()?;
            self.operands(&t, ty, right, ExprType::Number)?;
            self.ops.push(op);
            ty = ExprType::Number;
        }
    }

    fn unary(&mut self) -> Result<Parsed<'a>, ExprError> {
        let t = self.peek();
        let (op, want) = if t.kind == Tok::Minus {
            (Op::Neg, ExprType::Number)
        } else if t.kind == Tok::Bang || Self::is_word(&t, "not") {
            (Op::Not, ExprType::Condition)
        } else {
            return self.power();
        };
        self.bump();
        self.enter(&t)?;
        let (ty, _) = self.unary()?;
        self.nesting -= 1;
        if ty != want {
            return Err(self.error_at(
                &t,
                &format!(
                    "`{}` needs {}, not {}",
                    t.text,
                    want.describe(),
                    ty.describe()
                ),
            ));
        }
        self.ops.push(op);
        Ok((ty, t))
    }

    fn power(&mut self) -> Result<Parsed<'a>, ExprError> {
        let (base, first) = self.atom()?;
        let t = self.peek();
        if t.kind != Tok::Caret {
            return Ok((base, first));
        }
        self.bump();
        self.enter(&t)?;
        // Right-associative, and the exponent may carry a sign: 2^-1, 2^3^2 = 2^9.
        let (exponent, _) = self.unary()?;
        self.nesting -= 1;
        self.operands(&t, base, exponent, ExprType::Number)?;
        self.ops.push(Op::Pow);
        Ok((ExprType::Number, first))
    }

    fn atom(&mut self) -> Result<Parsed<'a>, ExprError> {
        let t = self.bump();
        match t.kind {
            Tok::Num(v) => {
                self.ops.push(Op::Const(v));
                Ok((ExprType::Number, t))
            }
            Tok::LParen => {
                self.enter(&t)?;
                let (ty, _) = self.or()?;
                self.nesting -= 1;
                let close = self.bump();
                if close.kind != Tok::RParen {
                    return Err(self.error_at(&close, "expected `)` to close the `(` before"));
                }
                Ok((ty, t))
            }
            Tok::Ident => self.name(t),
            Tok::End => Err(self.error_at(&t, "the expression ends too early: a value is missing")),
            _ => Err(self.error_at(&t, "expected a number, a name, a function or `(`")),
        }
    }

    fn name(&mut self, t: Token<'a>) -> Result<Parsed<'a>, ExprError> {
        if self.peek().kind == Tok::LParen {
            return self.call(t);
        }
        let constant = match t.text {
            "inf" => Some((f64::INFINITY, ExprType::Number)),
            "pi" => Some((std::f64::consts::PI, ExprType::Number)),
            "true" => Some((TRUE, ExprType::Condition)),
            "false" => Some((FALSE, ExprType::Condition)),
            _ => None,
        };
        if let Some((v, ty)) = constant {
            self.ops.push(Op::Const(v));
            return Ok((ty, t));
        }
        if matches!(t.text, "and" | "or" | "not") {
            return Err(self.error_at(&t, "expected a value, found an operator"));
        }
        let Some(&(_, slot)) = NAMES.iter().find(|(n, _)| *n == t.text) else {
            return Err(self.error_at(&t, &format!("unknown name (known: {KNOWN})")));
        };
        if self.peek().kind == Tok::LBracket {
            let open = self.bump();
            if t.text != "E_h" {
                return Err(self.error_at(&open, "only `E_h` has components to index"));
            }
            let index = self.bump();
            let k = match index.kind {
                Tok::Num(v) if v.fract() == 0.0 && (0.0..6.0).contains(&v) => v as u8,
                _ => {
                    return Err(self.error_at(&index, "`E_h[k]` takes k = 0, 1, 2, 3, 4 or 5"));
                }
            };
            let close = self.bump();
            if close.kind != Tok::RBracket {
                return Err(self.error_at(&close, "expected `]`"));
            }
            self.ops.push(Op::Load(E_H0_SLOT + k));
        } else {
            self.ops.push(Op::Load(slot));
        }
        Ok((ExprType::Number, t))
    }

    fn call(&mut self, t: Token<'a>) -> Result<Parsed<'a>, ExprError> {
        let (unary, variadic) = match t.text {
            "abs" => (Some(Op::Abs), false),
            "sqrt" => (Some(Op::Sqrt), false),
            "ln" => (Some(Op::Ln), false),
            "exp" => (Some(Op::Exp), false),
            "min" | "max" => (None, true),
            _ => {
                return Err(
                    self.error_at(&t, "unknown function (known: min, max, abs, sqrt, ln, exp)")
                );
            }
        };
        let open = self.bump();
        self.enter(&open)?;
        let mut args = 0usize;
        if self.peek().kind == Tok::RParen {
            return Err(self.error_at(&self.peek(), &format!("`{}` needs an argument", t.text)));
        }
        loop {
            let at = self.peek();
            let (ty, _) = self.or()?;
            if ty != ExprType::Number {
                return Err(self.error_at(
                    &at,
                    &format!(
                        "`{}` takes numbers, this argument is {}",
                        t.text,
                        ty.describe()
                    ),
                ));
            }
            args += 1;
            let sep = self.bump();
            match sep.kind {
                Tok::Comma if variadic && args < MAX_ARGS => {}
                Tok::Comma if variadic => {
                    return Err(self.error_at(
                        &sep,
                        &format!("`{}` takes at most {MAX_ARGS} arguments", t.text),
                    ));
                }
                Tok::Comma => {
                    return Err(self.error_at(&sep, &format!("`{}` takes one argument", t.text)));
                }
                Tok::RParen => break,
                _ => return Err(self.error_at(&sep, "expected `,` or `)`")),
            }
        }
        self.nesting -= 1;
        let n = u8::try_from(args).unwrap_or(u8::MAX);
        self.ops.push(match (unary, t.text) {
            (Some(op), _) => op,
            (None, "min") => Op::Min(n),
            (None, _) => Op::Max(n),
        });
        Ok((ExprType::Number, t))
    }
}

// ---------------------------------------------------------------------------
// Tasks and their configuration
// ---------------------------------------------------------------------------

fn default_require() -> String {
    "true".to_string()
}

/// A user-defined task as written in the configuration.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// The task's name (letters, digits, `_`, `-`; starting with a letter; not a built-in's).
    pub name: String,
    /// The condition a (grasp, use) must meet, else the task is -inf (default `true`).
    #[serde(default = "default_require")]
    pub require: String,
    /// The value to maximise where the requirement holds.
    pub score: String,
}

fn default_modes() -> Vec<ThresholdMode> {
    ThresholdMode::ALL.to_vec()
}

fn default_u_g() -> f64 {
    U_G_CUT_THRESHOLD_PER_M2
}

/// The task section of the configuration.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// The threshold modes every task is scored in (default: all three of Table 6.2).
    #[serde(default = "default_modes")]
    pub modes: Vec<ThresholdMode>,
    /// tau_U_g of every mode, 1/m^2 (default [`U_G_CUT_THRESHOLD_PER_M2`]).
    #[serde(default = "default_u_g")]
    pub u_g_threshold_per_m2: f64,
    /// User-defined tasks, scored after the built-in pick, cut and beat.
    #[serde(default)]
    pub user: Vec<TaskSpec>,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            modes: default_modes(),
            u_g_threshold_per_m2: default_u_g(),
            user: Vec::new(),
        }
    }
}

/// Why a task configuration was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskError {
    /// An expression of a user task does not compile.
    #[error("task `{task}`, {field}: {source}")]
    Expression {
        /// The task's name.
        task: String,
        /// `require` or `score`.
        field: &'static str,
        /// What is wrong, where.
        source: ExprError,
    },
    /// A task name that is empty, too long, or not letters, digits, `_` and `-`.
    #[error(
        "task name `{0}`: use 1 to {MAX_NAME_CHARS} letters, digits, `_` or `-`, starting with a letter"
    )]
    BadName(String),
    /// A user task named like a built-in.
    #[error("task name `{0}` is reserved for a built-in")]
    ReservedName(String),
    /// Two tasks with one name.
    #[error("task name `{0}` is used twice")]
    DuplicateName(String),
    /// No threshold mode, or one twice.
    #[error("threshold modes: {0}")]
    BadModes(String),
    /// tau_U_g is not a finite non-negative number.
    #[error("u_g_threshold_per_m2 = {0}: must be finite and >= 0")]
    BadThreshold(f64),
}

/// A compiled user task.
#[derive(Debug, Clone, PartialEq)]
pub struct UserTask {
    /// The requirement, a condition.
    pub require: Expr,
    /// The score, a number.
    pub score: Expr,
}

impl UserTask {
    /// Compiles `spec`'s expressions (the name is not checked here).
    pub fn compile(spec: &TaskSpec) -> Result<Self, TaskError> {
        let wrap = |field| {
            move |source| TaskError::Expression {
                task: spec.name.clone(),
                field,
                source,
            }
        };
        Ok(Self {
            require: Expr::parse_as(&spec.require, ExprType::Condition).map_err(wrap("require"))?,
            score: Expr::parse_as(&spec.score, ExprType::Number).map_err(wrap("score"))?,
        })
    }

    /// The task's value: the score where the requirement is definitely true, else -inf;
    /// -inf where the score is NaN.
    pub fn value(&self, m: &MetricVector, th: &Thresholds) -> f64 {
        let x = inputs(m, th);
        if self.require.run(&x) != TRUE {
            return f64::NEG_INFINITY;
        }
        feasible_or_neg_inf(self.score.run(&x))
    }
}

/// What a task computes.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskKind {
    /// A built-in affordance function.
    Builtin(BuiltinTask),
    /// A user-defined task.
    User(UserTask),
}

/// A named task, ready to score metric vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The task's name.
    pub name: String,
    /// What it computes.
    pub kind: TaskKind,
}

impl Task {
    /// A built-in task.
    pub fn builtin(task: BuiltinTask) -> Self {
        Self {
            name: task.name().to_string(),
            kind: TaskKind::Builtin(task),
        }
    }

    /// A user task from its specification (name checked, expressions compiled).
    pub fn user(spec: &TaskSpec) -> Result<Self, TaskError> {
        check_name(&spec.name)?;
        Ok(Self {
            name: spec.name.clone(),
            kind: TaskKind::User(UserTask::compile(spec)?),
        })
    }

    /// The task's value on `m` under thresholds `th`; -inf where infeasible.
    pub fn value(&self, m: &MetricVector, th: &Thresholds) -> f64 {
        match &self.kind {
            TaskKind::Builtin(b) => b.score(m, th),
            TaskKind::User(u) => u.value(m, th),
        }
    }
}

fn check_name(name: &str) -> Result<(), TaskError> {
    let ok = name.chars().count() <= MAX_NAME_CHARS
        && name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !ok {
        return Err(TaskError::BadName(name.to_string()));
    }
    if RESERVED_NAMES.contains(&name) {
        return Err(TaskError::ReservedName(name.to_string()));
    }
    Ok(())
}

/// One task value of [`TaskSet::scores`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskScore<'a> {
    /// The task's name.
    pub task: &'a str,
    /// The threshold mode.
    pub mode: ThresholdMode,
    /// The value; -inf where infeasible.
    pub value: f64,
}

/// The built-in tasks and the user's, each scored in every configured mode.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSet {
    tasks: Vec<Task>,
    modes: Vec<(ThresholdMode, Thresholds)>,
}

impl Default for TaskSet {
    fn default() -> Self {
        Self {
            tasks: BuiltinTask::ALL.map(Task::builtin).to_vec(),
            modes: ThresholdMode::ALL
                .iter()
                .map(|&m| (m, Thresholds::of(m)))
                .collect(),
        }
    }
}

impl TaskSet {
    /// pick, cut, beat and the configured user tasks, in the configured modes.
    pub fn new(config: &TaskConfig) -> Result<Self, TaskError> {
        let u_g = config.u_g_threshold_per_m2;
        if !(u_g.is_finite() && u_g >= 0.0) {
            return Err(TaskError::BadThreshold(u_g));
        }
        if config.modes.is_empty() {
            return Err(TaskError::BadModes("at least one is needed".to_string()));
        }
        let mut modes: Vec<(ThresholdMode, Thresholds)> = Vec::new();
        for &m in &config.modes {
            if modes.iter().any(|(seen, _)| *seen == m) {
                return Err(TaskError::BadModes(format!("`{m}` is listed twice")));
            }
            modes.push((m, m.thresholds(u_g)));
        }
        let mut tasks: Vec<Task> = BuiltinTask::ALL.map(Task::builtin).to_vec();
        for spec in &config.user {
            let task = Task::user(spec)?;
            if tasks.iter().any(|t| t.name == task.name) {
                return Err(TaskError::DuplicateName(task.name));
            }
            tasks.push(task);
        }
        Ok(Self { tasks, modes })
    }

    /// The tasks, built-ins first.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// The modes with their thresholds.
    pub fn modes(&self) -> &[(ThresholdMode, Thresholds)] {
        &self.modes
    }

    /// Every task's value on `m` in every mode, task-major, without allocating.
    pub fn scores<'a>(&'a self, m: &'a MetricVector) -> impl Iterator<Item = TaskScore<'a>> + 'a {
        self.tasks.iter().flat_map(move |t| {
            self.modes.iter().map(move |(mode, th)| TaskScore {
                task: &t.name,
                mode: *mode,
                value: t.value(m, th),
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const NEG_INF: f64 = f64::NEG_INFINITY;
    const INF: f64 = f64::INFINITY;

    /// A grasp that passes every default threshold: sum E_h = 21.
    fn good() -> MetricVector {
        MetricVector {
            eps: 0.4,
            inertia: 2e-3,
            e_i: 40.0,
            e_h: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            delta: 0.97,
            u_tau: 12.0,
            u_g: 5e8,
        }
    }

    fn th(mode: ThresholdMode) -> Thresholds {
        Thresholds::of(mode)
    }

    use ThresholdMode::{Default as D, ExtraRobustness as X, NoRobustness as N};

    #[test]
    fn table_6_2_thresholds() {
        let u = U_G_CUT_THRESHOLD_PER_M2;
        assert_eq!(
            th(D),
            Thresholds {
                eps: 0.3,
                u_g: u,
                delta: 0.95
            }
        );
        assert_eq!(
            th(N),
            Thresholds {
                eps: NEG_INF,
                u_g: u,
                delta: 0.95
            }
        );
        assert_eq!(
            th(X),
            Thresholds {
                eps: 0.5,
                u_g: u,
                delta: 0.95
            }
        );
        assert_eq!(Thresholds::default(), th(D));
        assert_eq!(X.thresholds(7.0).u_g, 7.0);
        let names: Vec<_> = ThresholdMode::ALL.iter().map(|m| m.name()).collect();
        assert_eq!(names, ["default", "no_robustness", "extra_robustness"]);
    }

    #[test]
    fn pick_is_minus_the_hold_effort() {
        let m = good();
        for mode in ThresholdMode::ALL {
            assert_eq!(BuiltinTask::Pick.score(&m, &th(mode)), -21.0);
        }
        // Not force closure does not matter to pick (Alg. 4 checks no epsilon).
        assert_eq!(pick(&MetricVector { eps: -1.0, ..m }), -21.0);
        let mut e_h = m.e_h;
        e_h[3] = INF;
        assert_eq!(pick(&MetricVector { e_h, ..m }), NEG_INF);
        e_h[3] = f64::NAN;
        assert_eq!(pick(&MetricVector { e_h, ..m }), NEG_INF);
    }

    #[test]
    fn cut_every_branch_in_every_mode() {
        let m = good();
        let cut_in = |m: &MetricVector, mode| cut(m, &th(mode));
        // Robust enough for default and no_robustness, not for extra_robustness.
        assert_eq!(cut_in(&m, D), 12.0);
        assert_eq!(cut_in(&m, N), 12.0);
        assert_eq!(cut_in(&m, X), NEG_INF);
        // Not force closure: only no_robustness accepts it.
        let weak = MetricVector { eps: -1.0, ..m };
        assert_eq!(cut_in(&weak, D), NEG_INF);
        assert_eq!(cut_in(&weak, N), 12.0);
        assert_eq!(cut_in(&weak, X), NEG_INF);
        // A metric equal to its threshold passes (Alg. 3 rejects with `<`).
        assert_eq!(cut_in(&MetricVector { eps: 0.3, ..m }, D), 12.0);
        assert_eq!(cut_in(&MetricVector { eps: 0.5, ..m }, X), 12.0);
        let at_edge = MetricVector {
            u_g: U_G_CUT_THRESHOLD_PER_M2,
            ..m
        };
        assert_eq!(cut_in(&at_edge, D), 12.0);
        // Not an edge: infeasible in every mode.
        let flat = MetricVector {
            u_g: 0.9 * U_G_CUT_THRESHOLD_PER_M2,
            ..m
        };
        for mode in ThresholdMode::ALL {
            assert_eq!(cut_in(&flat, mode), NEG_INF);
        }
        // An infeasible U_tau LP is 0 (lp.rs): the lowest feasible cut.
        assert_eq!(cut_in(&MetricVector { u_tau: 0.0, ..m }, D), 0.0);
        // NaN fails the test it is in, even against -inf.
        assert_eq!(cut_in(&MetricVector { eps: f64::NAN, ..m }, N), NEG_INF);
        assert_eq!(cut_in(&MetricVector { u_g: f64::NAN, ..m }, D), NEG_INF);
        assert_eq!(
            cut_in(
                &MetricVector {
                    u_tau: f64::NAN,
                    ..m
                },
                D
            ),
            NEG_INF
        );
    }

    #[test]
    fn beat_every_branch_in_every_mode() {
        let m = good();
        let beat_in = |m: &MetricVector, mode| beat(m, &th(mode));
        let value = 2e-3 / 40.0;
        assert_eq!(beat_in(&m, D), value);
        assert_eq!(beat_in(&m, N), value);
        assert_eq!(beat_in(&m, X), NEG_INF);
        let weak = MetricVector { eps: 0.1, ..m };
        assert_eq!(beat_in(&weak, D), NEG_INF);
        assert_eq!(beat_in(&weak, N), value);
        // delta below 0.95 in every mode; at 0.95 it passes.
        let misaligned = MetricVector { delta: 0.9, ..m };
        for mode in ThresholdMode::ALL {
            assert_eq!(beat_in(&misaligned, mode), NEG_INF);
        }
        assert_eq!(beat_in(&MetricVector { delta: 0.95, ..m }, D), value);
        // The poster's condition: a direction of gravity the grasp cannot hold.
        let mut e_h = m.e_h;
        e_h[0] = INF;
        let unheld = MetricVector { e_h, ..m };
        for mode in ThresholdMode::ALL {
            assert_eq!(beat_in(&unheld, mode), NEG_INF);
        }
        // Alg. 2 as written: an infeasible impact LP gives I / inf = 0.
        assert_eq!(beat_in(&MetricVector { e_i: INF, ..m }, D), 0.0);
        assert_eq!(beat_in(&MetricVector { e_i: 0.0, ..m }, D), INF);
        let undefined = MetricVector {
            e_i: 0.0,
            inertia: 0.0,
            ..m
        };
        assert_eq!(beat_in(&undefined, D), NEG_INF);
        assert_eq!(
            beat_in(
                &MetricVector {
                    delta: f64::NAN,
                    ..m
                },
                N
            ),
            NEG_INF
        );
        assert_eq!(beat_in(&MetricVector { eps: f64::NAN, ..m }, N), NEG_INF);
        assert_eq!(
            beat_in(
                &MetricVector {
                    inertia: f64::NAN,
                    ..m
                },
                D
            ),
            NEG_INF
        );
    }

    #[test]
    fn viable_is_strict_on_both_bounds() {
        let m = good();
        assert!(viable(&m));
        assert!(!viable(&MetricVector {
            eps: VIABLE_EPS,
            ..m
        }));
        assert!(viable(&MetricVector { eps: 0.1501, ..m }));
        assert!(!viable(&MetricVector { eps: f64::NAN, ..m }));
        let with_sum = |s: f64| MetricVector {
            e_h: [s, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..m
        };
        assert!(viable(&with_sum(249.9)));
        assert!(!viable(&with_sum(VIABLE_E_H_SUM)));
        assert!(!viable(&with_sum(INF)));
        assert!(!viable(&with_sum(f64::NAN)));
    }

    fn eval(src: &str) -> f64 {
        Expr::parse(src)
            .unwrap_or_else(|e| panic!("{src}: {e}"))
            .eval(&good(), &Thresholds::default())
    }

    #[test]
    fn expression_values_and_precedence() {
        let cases: &[(&str, f64)] = &[
            ("1 + 2 * 3", 7.0),
            ("(1 + 2) * 3", 9.0),
            ("2 ^ 3 ^ 2", 512.0),
            ("-2^2", -4.0),
            ("2^-1", 0.5),
            ("10 - 4 - 3", 3.0),
            ("12 / 3 / 2", 2.0),
            (".5 + 1e-1 + 2E1", 20.6),
            ("eps", 0.4),
            ("I / E_i", 2e-3 / 40.0),
            ("E_h", 21.0),
            ("E_h_sum", 21.0),
            ("E_h3 + E_h[5]", 10.0),
            ("delta * U_tau", 0.97 * 12.0),
            ("U_g", 5e8),
            ("tau_eps + tau_delta", 0.3 + 0.95),
            ("tau_U_g", U_G_CUT_THRESHOLD_PER_M2),
            ("min(3, eps, 7)", 0.4),
            ("max(E_h0, E_h1, E_h2)", 3.0),
            ("abs(-3) + sqrt(16) + ln(exp(2))", 9.0),
            ("1 / 0", INF),
            ("ln(0)", NEG_INF),
            ("-inf", NEG_INF),
            ("pi", std::f64::consts::PI),
            ("1 < 2", TRUE),
            ("1 + 1 == 2", TRUE),
            ("2 <= 1", FALSE),
            ("eps >= 0.4 && delta > 0.96", TRUE),
            ("eps > 1 || not (U_tau != 12)", TRUE),
            ("!true or false", FALSE),
            ("true and 1 > 2 or 3 > 2", TRUE),
            ("(1 < 2) == (3 < 4)", TRUE),
            ("E_h_sum < inf", TRUE),
        ];
        for &(src, want) in cases {
            let got = eval(src);
            assert!(
                got == want || (got - want).abs() < 1e-12 * want.abs(),
                "{src}: {got} != {want}"
            );
        }
        assert!(eval("sqrt(-1)").is_nan());
        assert!(eval("inf - inf").is_nan());
        assert_eq!(Expr::parse("eps > 1").unwrap().ty(), ExprType::Condition);
        assert_eq!(Expr::parse("eps + 1").unwrap().ty(), ExprType::Number);
    }

    #[test]
    fn nan_is_unknown_in_three_valued_logic() {
        let m = MetricVector {
            eps: f64::NAN,
            ..good()
        };
        let th = Thresholds::default();
        let v = |src: &str| Expr::parse(src).unwrap().eval(&m, &th);
        assert!(v("eps > 0").is_nan());
        assert!(v("!(eps > 0)").is_nan());
        assert!(v("eps == eps").is_nan());
        assert_eq!(v("eps > 0 || true"), TRUE);
        assert_eq!(v("false && eps > 0"), FALSE);
        assert!(v("eps > 0 && true").is_nan());
        assert!(v("eps > 0 || false").is_nan());
        assert!(v("min(1, eps)").is_nan());
        assert!(v("max(eps, 1)").is_nan());
        // A task is -inf unless its requirement is definitely true.
        let spec = |require: &str| TaskSpec {
            name: "t".into(),
            require: require.into(),
            score: "1".into(),
        };
        let value = |require: &str| UserTask::compile(&spec(require)).unwrap().value(&m, &th);
        assert_eq!(value("eps > 0"), NEG_INF);
        assert_eq!(value("!(eps > 0)"), NEG_INF);
        assert_eq!(value("eps > 0 || U_g > 1"), 1.0);
        // A NaN score is -inf.
        let nan_score = TaskSpec {
            score: "0 / 0".into(),
            ..spec("true")
        };
        assert_eq!(
            UserTask::compile(&nan_score).unwrap().value(&good(), &th),
            NEG_INF
        );
    }

    #[test]
    fn errors_name_the_token_and_its_column() {
        // (source, column, token, a word of the message)
        let cases: &[(&str, usize, &str, &str)] = &[
            ("eps > foo", 7, "foo", "unknown name"),
            ("system(1)", 1, "system", "unknown function"),
            ("eps = 1", 5, "=", "no assignment"),
            ("eps > 0; 1", 8, ";", "single formula"),
            ("U_g > \"x\"", 7, "\"", "no strings"),
            ("eps & delta", 5, "&", "&&"),
            ("eps | delta", 5, "|", "||"),
            ("eps @ 1", 5, "@", "not part"),
            ("(eps + 1", 9, "end of expression", "`)`"),
            ("eps + 1)", 8, ")", "unexpected"),
            ("eps +", 6, "end of expression", "ends too early"),
            ("", 1, "end of expression", "ends too early"),
            ("eps 1", 5, "1", "unexpected"),
            ("* eps", 1, "*", "expected a number"),
            ("2x + 1", 1, "2x", "not a number"),
            ("1e + 1", 1, "1e", "not a number"),
            ("1.2.3", 1, "1.2.3", "not a number"),
            ("E_h[6]", 5, "6", "k = 0"),
            ("E_h[1.5]", 5, "1.5", "k = 0"),
            ("E_h[eps]", 5, "eps", "k = 0"),
            ("E_h[1", 6, "end of expression", "`]`"),
            ("eps[0]", 4, "[", "only `E_h`"),
            ("eps + (delta > 1)", 5, "+", "right side is a condition"),
            ("(eps > 1) * 2", 11, "*", "left side is a condition"),
            ("eps && delta", 5, "&&", "left side is a number"),
            ("1 < 2 < 3", 7, "<", "do not chain"),
            (
                "eps == (1 < 2)",
                5,
                "==",
                "compares two numbers or two conditions",
            ),
            ("-(1 < 2)", 1, "-", "needs a number"),
            ("!eps", 1, "!", "needs a condition"),
            ("sqrt(1, 2)", 7, ",", "one argument"),
            ("min()", 5, ")", "needs an argument"),
            ("max(1 > 0, 2)", 5, "1", "takes numbers"),
            ("abs(1 2)", 7, "2", "expected `,` or `)`"),
            ("eps > and", 7, "and", "operator"),
            ("µ > 1", 1, "µ", "unknown name"),
            ("é + @", 5, "@", "not part"),
        ];
        for &(src, column, token, word) in cases {
            let e = Expr::parse(src).expect_err(src);
            assert_eq!((e.column, e.token.as_str()), (column, token), "{src}: {e}");
            assert!(e.message.contains(word), "{src}: {e}");
            assert!(e.to_string().contains(&format!("column {column}")), "{e}");
        }
        // Nesting, size and stack limits.
        let deep = format!("{}1{}", "(".repeat(40), ")".repeat(40));
        let e = Expr::parse(&deep).unwrap_err();
        assert_eq!((e.column, e.token.as_str()), (MAX_NESTING + 1, "("));
        let negated = format!("{}1", "-".repeat(40));
        assert!(
            Expr::parse(&negated)
                .unwrap_err()
                .message
                .contains("nested")
        );
        let long = format!("1{}", " + 1".repeat(MAX_EXPR_CHARS));
        assert_eq!(Expr::parse(&long).unwrap_err().column, MAX_EXPR_CHARS + 1);
        let wide = (0..6).fold("1".to_string(), |acc, _| {
            format!("max({acc}, {})", ["1"; 15].join(", "))
        });
        assert!(Expr::parse(&wide).is_ok());
        let many = format!("max({})", ["1"; MAX_ARGS + 1].join(", "));
        assert!(Expr::parse(&many).unwrap_err().message.contains("at most"));
        let tall = (0..8).fold("1".to_string(), |acc, _| {
            format!("max({}, {acc})", ["1"; 15].join(", "))
        });
        assert!(
            Expr::parse(&tall)
                .unwrap_err()
                .message
                .contains("too complex")
        );
        // Types of the two task fields.
        let e = Expr::parse_as("eps + 1", ExprType::Condition).unwrap_err();
        assert_eq!((e.column, e.token.as_str()), (1, "eps"));
        assert!(e.message.contains("must be a condition"));
        let e = Expr::parse_as("  eps > 1", ExprType::Number).unwrap_err();
        assert_eq!((e.column, e.token.as_str()), (1, "eps"));
    }

    #[test]
    fn config_from_toml() {
        let text = r#"
            modes = ["default", "extra_robustness"]
            u_g_threshold_per_m2 = 80.0

            [[user]]
            name = "light_pick"
            require = "eps > 0.2 && E_h_sum < 100"
            score = "-max(E_h[0], E_h[1], E_h[2], E_h[3], E_h[4], E_h[5])"

            [[user]]
            name = "press"
            score = "U_tau / (1 + E_i)"
        "#;
        let config: TaskConfig = toml::from_str(text).unwrap();
        assert_eq!(config.user[1].require, "true");
        let set = TaskSet::new(&config).unwrap();
        let names: Vec<_> = set.tasks().iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["pick", "cut", "beat", "light_pick", "press"]);
        assert_eq!(set.modes().len(), 2);
        assert_eq!(set.modes()[1].1, X.thresholds(80.0));
        let m = good();
        let scores: Vec<_> = set.scores(&m).collect();
        assert_eq!(scores.len(), 10);
        let get = |task: &str, mode| {
            scores
                .iter()
                .find(|s| s.task == task && s.mode == mode)
                .map(|s| s.value)
                .unwrap()
        };
        assert_eq!(get("pick", X), -21.0);
        assert_eq!(get("cut", D), 12.0);
        assert_eq!(get("cut", X), NEG_INF);
        assert_eq!(get("light_pick", D), -6.0);
        assert_eq!(get("press", X), 12.0 / 41.0);
        // The threshold of the config reaches cut.
        let blunt = MetricVector { u_g: 60.0, ..m };
        assert_eq!(set.scores(&blunt).nth(2).map(|s| s.value), Some(NEG_INF));
        assert_eq!(
            TaskSet::default(),
            TaskSet::new(&TaskConfig::default()).unwrap()
        );
        assert_eq!(TaskSet::default().scores(&m).count(), 9);

        // Unknown fields are errors, at both levels.
        let typo = "[[user]]\nname = \"a\"\nscroe = \"1\"\n";
        assert!(
            toml::from_str::<TaskConfig>(typo)
                .unwrap_err()
                .to_string()
                .contains("scroe")
        );
        assert!(toml::from_str::<TaskConfig>("mode = [\"default\"]").is_err());
        assert!(toml::from_str::<TaskConfig>("modes = [\"paranoid\"]").is_err());
    }

    #[test]
    fn config_errors() {
        let with = |user: Vec<TaskSpec>| TaskConfig {
            user,
            ..TaskConfig::default()
        };
        let spec = |name: &str, require: &str, score: &str| TaskSpec {
            name: name.into(),
            require: require.into(),
            score: score.into(),
        };
        let e = TaskSet::new(&with(vec![spec("mine", "eps > 0.1", "U_tau +* 2")])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "task `mine`, score: column 8, at `*`: expected a number, a name, a function or `(`"
        );
        let e = TaskSet::new(&with(vec![spec("mine", "eps", "1")])).unwrap_err();
        assert!(
            matches!(
                e,
                TaskError::Expression {
                    field: "require",
                    ..
                }
            ),
            "{e}"
        );
        let e = TaskSet::new(&with(vec![spec("cut", "true", "1")])).unwrap_err();
        assert_eq!(e, TaskError::ReservedName("cut".into()));
        let e = TaskSet::new(&with(vec![spec("a", "true", "1"), spec("a", "true", "2")]));
        assert_eq!(e.unwrap_err(), TaskError::DuplicateName("a".into()));
        for bad in ["", "1st", "has space", "dot.ted", &"x".repeat(65)] {
            let e = TaskSet::new(&with(vec![spec(bad, "true", "1")])).unwrap_err();
            assert_eq!(e, TaskError::BadName(bad.into()));
        }
        for u_g in [f64::NAN, -1.0, INF] {
            let c = TaskConfig {
                u_g_threshold_per_m2: u_g,
                ..TaskConfig::default()
            };
            assert!(matches!(TaskSet::new(&c), Err(TaskError::BadThreshold(_))));
        }
        for modes in [vec![], vec![D, N, D]] {
            let c = TaskConfig {
                modes,
                ..TaskConfig::default()
            };
            assert!(matches!(TaskSet::new(&c), Err(TaskError::BadModes(_))));
        }
    }

    /// Metric values that probe every branch: ordinary values, the thresholds
    /// themselves, the LPs' infeasible values and NaN.
    fn metric_value() -> impl Strategy<Value = f64> {
        prop_oneof![
            6 => -1.0f64..300.0,
            1 => Just(0.0),
            1 => Just(-1.0),
            1 => Just(INF),
            1 => Just(f64::NAN),
            1 => prop::sample::select(vec![0.3, 0.5, 0.95, U_G_CUT_THRESHOLD_PER_M2, 0.15]),
        ]
    }

    fn metric_vector() -> impl Strategy<Value = MetricVector> {
        (
            prop::array::uniform6(metric_value()),
            prop::array::uniform6(metric_value()),
        )
            .prop_map(|(a, e_h)| MetricVector {
                eps: a[0],
                inertia: a[1],
                e_i: a[2],
                e_h,
                delta: if a[3].is_finite() {
                    a[3].clamp(0.0, 1.0)
                } else {
                    a[3]
                },
                u_tau: a[4],
                u_g: a[5] * 10.0,
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn user_written_tasks_agree_with_the_built_ins(m in metric_vector()) {
            let spec = |name: &str, require: &str, score: &str| TaskSpec {
                name: name.into(),
                require: require.into(),
                score: score.into(),
            };
            let user = [
                (BuiltinTask::Pick, spec("pick1", "true", "-E_h_sum")),
                (BuiltinTask::Pick, spec("pick2", "true", "-(E_h0 + E_h1 + E_h2 + E_h3 + E_h4 + E_h5)")),
                (BuiltinTask::Pick, spec("pick3", "1 == 1", "0 - (E_h[0] + E_h[1] + E_h[2] + E_h[3] + E_h[4] + E_h[5])")),
                (BuiltinTask::Cut, spec("cut1", "eps >= tau_eps && U_g >= tau_U_g", "U_tau")),
                (BuiltinTask::Cut, spec("cut2", "not (eps < tau_eps or U_g < tau_U_g)", "U_tau")),
                (BuiltinTask::Beat, spec("beat1", "eps >= tau_eps and delta >= tau_delta and E_h < inf", "I / E_i")),
            ];
            for (builtin, spec) in &user {
                let task = Task::user(spec).unwrap();
                for mode in ThresholdMode::ALL {
                    let t = th(mode);
                    let (ours, theirs) = (task.value(&m, &t), builtin.score(&m, &t));
                    prop_assert!(!ours.is_nan() && !theirs.is_nan());
                    prop_assert!(ours == theirs, "{} {mode}: {ours} vs {theirs} on {m:?}", spec.name);
                }
            }
        }

        #[test]
        fn any_text_compiles_or_fails_cleanly(
            src in "[ -~µé\\t]{0,40}",
            tokens in prop::collection::vec(
                prop::sample::select(vec![
                    "eps", "I", "E_h", "E_h[", "]", "2", "1e-3", ".5", "(", ")", ",", "+", "-",
                    "*", "/", "^", "<", "<=", "==", "!=", "&&", "||", "!", "not", "min(", "max(",
                    "sqrt(", "inf", "true", "=", "x",
                ]),
                0..20,
            ),
            m in metric_vector(),
        ) {
            for text in [src, tokens.join(" ")] {
                match Expr::parse(&text) {
                    Ok(e) => {
                        let v = e.eval(&m, &Thresholds::default());
                        if e.ty() == ExprType::Condition {
                            prop_assert!(v == TRUE || v == FALSE || v.is_nan());
                        }
                    }
                    Err(err) => {
                        prop_assert!(err.column >= 1 && err.column <= text.chars().count() + 1);
                        prop_assert!(!err.token.is_empty());
                    }
                }
            }
        }
    }

    /// The U_g populations of a blade with the default patch radius: `edge`, points of the
    /// triangles at the cutting edge within [`EDGE_BAND_M`] of it (up to 24 per triangle)
    /// and the edge's segment midpoints; `face`, the centroid and three off-centre points
    /// of every flat blade-face triangle whose patch stays on its face; `rest`, the
    /// centroid of every other triangle farther than 1.5 patch radii from the edge and
    /// [`TIP_BAND_M`] from the tip (spine, heel, handle, the rest of the bevel), with its
    /// centroid.
    #[allow(clippy::type_complexity)]
    fn blade_populations(name: &str) -> (Vec<f64>, Vec<f64>, Vec<(f64, nalgebra::Point3<f64>)>) {
        use crate::curvature::{VertexTriangles, patch_geometry};
        use crate::evaluate::DEFAULT_U_G_RADIUS_M as R;
        use nalgebra::Point3;
        let built = crate::objects::build_detailed(name).unwrap();
        let mesh = &built.mesh;
        let adj = VertexTriangles::new(mesh);
        let mut segments = Vec::new();
        for chain in &built.cutting_edges {
            for w in chain.windows(2) {
                segments.push((w[0].min(w[1]), w[0].max(w[1])));
            }
        }
        assert!(!segments.is_empty(), "{name} has no cutting edge");
        let vx = |v: u32| mesh.vertices[v as usize];
        let heel_x = segments
            .iter()
            .map(|s| vx(s.0).x.min(vx(s.1).x))
            .fold(INF, f64::min);
        let tip_x = segments
            .iter()
            .map(|s| vx(s.0).x.max(vx(s.1).x))
            .fold(-INF, f64::max);
        let edge_distance = |p: &Point3<f64>| {
            segments
                .iter()
                .map(|&(a, b)| {
                    let (a, b) = (vx(a), vx(b));
                    let ab = b - a;
                    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    (p - (a + ab * t)).norm()
                })
                .fold(INF, f64::min)
        };
        let n = mesh.triangles.len();
        let normals: Vec<_> = (0..n).map(|t| mesh.area_normal(t)).collect();
        let u_g = |t: usize, p: &Point3<f64>| {
            patch_geometry(mesh, &adj, t, p, &normals[t], R)
                .unwrap()
                .u_g
        };
        let centroid = |t: usize| {
            let c = mesh.corners(t);
            Point3::from((c[0].coords + c[1].coords + c[2].coords) / 3.0)
        };
        let reach: Vec<f64> = (0..n)
            .map(|t| {
                let m = centroid(t);
                mesh.corners(t)
                    .iter()
                    .map(|q| (q - m).norm())
                    .fold(0.0, f64::max)
            })
            .collect();
        let flat: Vec<bool> = (0..n)
            .map(|t| centroid(t).x > heel_x && normals[t].normalize().z.abs() > 0.999)
            .collect();
        let (mut edge, mut face, mut rest) = (Vec::new(), Vec::new(), Vec::new());
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let on_edge = (0..3).any(|k| {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                segments.contains(&(a.min(b), a.max(b)))
            });
            let c = mesh.corners(t);
            let at = |w: [f64; 3]| {
                Point3::from(c[0].coords * w[0] + c[1].coords * w[1] + c[2].coords * w[2])
            };
            if on_edge {
                // A barycentric grid of the triangle; the points near the edge line.
                for i in 0..=12 {
                    for j in 0..=(12 - i) {
                        let (a, b) = (i as f64 / 12.0, j as f64 / 12.0);
                        let p = at([a, b, 1.0 - a - b]);
                        if edge_distance(&p) <= EDGE_BAND_M {
                            edge.push(u_g(t, &p));
                        }
                    }
                }
                continue;
            }
            // Flat face triangles whose whole patch lies on flat triangles of the same side.
            let mid = centroid(t);
            let patch_flat = flat[t]
                && (0..n).all(|u| {
                    let near = (centroid(u) - mid).norm() < R + reach[t] + reach[u];
                    // The opposite flat face is near through the blade but not connected.
                    !near || flat[u]
                });
            if patch_flat {
                for w in [
                    [1.0 / 3.0; 3],
                    [0.8, 0.1, 0.1],
                    [0.1, 0.8, 0.1],
                    [0.1, 0.1, 0.8],
                ] {
                    face.push(u_g(t, &at(w)));
                }
            } else if edge_distance(&mid) > 1.5 * R && mid.x < tip_x - TIP_BAND_M {
                rest.push((u_g(t, &mid), mid));
            }
        }
        for &(a, b) in &segments {
            let p = Point3::from((vx(a).coords + vx(b).coords) / 2.0);
            let t = (0..n)
                .find(|&t| {
                    let tri = mesh.triangles[t];
                    tri.contains(&a) && tri.contains(&b)
                })
                .unwrap();
            edge.push(u_g(t, &p));
        }
        (edge, face, rest)
    }

    /// Use points this close to the cutting edge line count as on the edge (m).
    const EDGE_BAND_M: f64 = 0.25e-3;

    /// Triangles this close to the tip along x are left out of `rest`: a blade's tip is
    /// as sharp as its edge (m).
    const TIP_BAND_M: f64 = 0.02;

    #[test]
    fn the_u_g_threshold_passes_every_blade_edge_and_fails_faces_spines_heels_and_handles() {
        let t = U_G_CUT_THRESHOLD_PER_M2;
        let cut_at = |u_g| cut(&MetricVector { u_g, ..good() }, &Thresholds::default());
        for name in ["kitchen_knife", "meat_cleaver", "paring_knife"] {
            let (edge, face, rest) = blade_populations(name);
            assert!(
                edge.len() >= 1000 && face.len() >= 200 && rest.len() >= 1000,
                "{name}: {} {} {}",
                edge.len(),
                face.len(),
                rest.len()
            );
            for &u in &edge {
                assert!(
                    u >= t && cut_at(u) == 12.0,
                    "{name}: an edge point has U_g {u}"
                );
            }
            for &u in &face {
                assert!(
                    u < t && cut_at(u) == NEG_INF,
                    "{name}: a flat face point has U_g {u}"
                );
            }
            for &(u, p) in &rest {
                assert!(
                    u < t && cut_at(u) == NEG_INF,
                    "{name}: U_g {u} at {p:?}, away from the edge and the tip"
                );
            }
        }
    }
}
