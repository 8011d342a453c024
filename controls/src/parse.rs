//! A parser for rational expressions in `s`, e.g.
//! `"(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))"` or `"6(1-s)/((s+2)(s+3))"`.
//!
//! Grammar (usual precedence; `^` binds tighter than unary minus, so `-s^2 = -(s^2)`):
//! ```text
//! expr  := term (("+" | "-") term)*
//! term  := unary (("*" | "/") unary | unary)*     -- juxtaposition multiplies: 2s, (s+1)(s+2)
//! unary := ("-" | "+") unary | power
//! power := atom ("^" ["-"] integer)?
//! atom  := number | "s" | "(" expr ")"
//! ```
//! The result is not simplified: common factors of numerator and denominator are
//! kept (so `(s+1)/(s+1)` has a pole and a zero at -1).

use crate::Error;
use crate::lti::TransferFunction;
use crate::poly::{poly_add, poly_mul};

/// Largest accepted exponent, to keep polynomials small.
const MAX_EXPONENT: u32 = 64;
/// Largest degree of any intermediate numerator or denominator: `((s^64)^64)^64`
/// would otherwise build a degree-262144 polynomial by quadratic products.
pub const MAX_DEGREE: usize = 200;
/// Deepest accepted nesting of parentheses and unary signs (the parser recurses:
/// without a limit, a long run of `(` would overflow the stack).
pub const MAX_NESTING: usize = 200;

/// Parses a rational function of `s` into a transfer function (denominator made monic).
///
/// # Errors
/// [`Error::Parse`] naming the position of the problem (unknown character,
/// unbalanced parenthesis, missing operand, division by the zero polynomial, a
/// degree above [`MAX_DEGREE`], nesting deeper than [`MAX_NESTING`], a
/// coefficient that overflows, ...).
///
/// # Example
/// ```
/// use orchard_controls::parse::parse_tf;
/// let g = parse_tf("6(1-s)/((s+2)(s+3))")?;
/// assert_eq!(g.num, vec![-6.0, 6.0]);
/// assert_eq!(g.den, vec![1.0, 5.0, 6.0]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn parse_tf(expr: &str) -> Result<TransferFunction, Error> {
    let mut p = Parser {
        chars: expr.chars().collect(),
        pos: 0,
        depth: 0,
        expr,
    };
    p.skip_ws();
    if p.peek().is_none() {
        return Err(p.error("empty expression"));
    }
    let r = p.expr()?;
    p.skip_ws();
    if let Some(c) = p.peek() {
        return Err(p.error(&format!("unexpected {c:?}")));
    }
    let lead = crate::poly::strip_leading_zeros(&r.den);
    let Some(&l) = lead.first() else {
        return Err(p.error("the denominator is zero"));
    };
    let num: Vec<f64> = r.num.iter().map(|v| v / l).collect();
    let den: Vec<f64> = lead.iter().map(|v| v / l).collect();
    TransferFunction::new(num, den).map_err(|e| p.error(&e.to_string()))
}

#[derive(Clone)]
struct Rational {
    num: Vec<f64>,
    den: Vec<f64>,
}

impl Rational {
    fn constant(v: f64) -> Self {
        Self {
            num: vec![v],
            den: vec![1.0],
        }
    }
    fn mul(&self, o: &Self) -> Self {
        Self {
            num: poly_mul(&self.num, &o.num),
            den: poly_mul(&self.den, &o.den),
        }
    }
    fn add(&self, o: &Self, sign: f64) -> Self {
        let other: Vec<f64> = poly_mul(&o.num, &self.den)
            .iter()
            .map(|v| sign * v)
            .collect();
        Self {
            num: poly_add(&poly_mul(&self.num, &o.den), &other),
            den: poly_mul(&self.den, &o.den),
        }
    }
    fn is_zero(&self) -> bool {
        self.num.iter().all(|&v| v == 0.0)
    }
    fn recip(&self) -> Self {
        Self {
            num: self.den.clone(),
            den: self.num.clone(),
        }
    }
}

struct Parser<'a> {
    chars: Vec<char>,
    pos: usize,
    /// Current recursion depth (parentheses and unary signs).
    depth: usize,
    expr: &'a str,
}

impl Parser<'_> {
    fn error(&self, message: &str) -> Error {
        Error::Parse {
            expr: self.expr.to_string(),
            position: self.pos,
            message: message.into(),
        }
    }
    /// `r`, or an error when its degree exceeds [`MAX_DEGREE`].
    fn bounded(&self, r: Rational) -> Result<Rational, Error> {
        let degree = r.num.len().max(r.den.len()).saturating_sub(1);
        if degree > MAX_DEGREE {
            return Err(self.error(&format!(
                "the expression reaches degree {degree}, more than {MAX_DEGREE}"
            )));
        }
        Ok(r)
    }
    /// Enters one level of recursion, or errors past [`MAX_NESTING`].
    fn enter(&mut self) -> Result<(), Error> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return Err(self.error(&format!("nesting deeper than {MAX_NESTING}")));
        }
        Ok(())
    }
    fn peek(&self) -> Option<char> {
        self.chars.get(self.pos).copied()
    }
    fn skip_ws(&mut self) {
        while self.peek().is_some_and(char::is_whitespace) {
            self.pos += 1;
        }
    }
    fn expr(&mut self) -> Result<Rational, Error> {
        let mut acc = self.term()?;
        loop {
            self.skip_ws();
            match self.peek() {
                Some('+') => {
                    self.pos += 1;
                    let t = self.term()?;
                    acc = self.bounded(acc.add(&t, 1.0))?;
                }
                Some('-') => {
                    self.pos += 1;
                    let t = self.term()?;
                    acc = self.bounded(acc.add(&t, -1.0))?;
                }
                _ => return Ok(acc),
            }
        }
    }
    fn term(&mut self) -> Result<Rational, Error> {
        let mut acc = self.unary()?;
        loop {
            self.skip_ws();
            match self.peek() {
                Some('*') => {
                    self.pos += 1;
                    let u = self.unary()?;
                    acc = self.bounded(acc.mul(&u))?;
                }
                Some('/') => {
                    self.pos += 1;
                    let at = self.pos;
                    let d = self.unary()?;
                    if d.is_zero() {
                        self.pos = at;
                        return Err(self.error("division by zero"));
                    }
                    acc = self.bounded(acc.mul(&d.recip()))?;
                }
                Some(c) if c == 's' || c == '(' || c.is_ascii_digit() || c == '.' => {
                    let p = self.power()?;
                    acc = self.bounded(acc.mul(&p))?;
                }
                _ => return Ok(acc),
            }
        }
    }
    fn unary(&mut self) -> Result<Rational, Error> {
        self.skip_ws();
        self.enter()?;
        let r = match self.peek() {
            Some('-') => {
                self.pos += 1;
                Ok(self.unary()?.mul(&Rational::constant(-1.0)))
            }
            Some('+') => {
                self.pos += 1;
                self.unary()
            }
            _ => self.power(),
        };
        self.depth -= 1;
        r
    }
    fn power(&mut self) -> Result<Rational, Error> {
        let base = self.atom()?;
        self.skip_ws();
        if self.peek() != Some('^') {
            return Ok(base);
        }
        self.pos += 1;
        self.skip_ws();
        let negative = self.peek() == Some('-');
        if negative {
            self.pos += 1;
        }
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.pos += 1;
        }
        let digits: String = self.chars[start..self.pos].iter().collect();
        let exp: u32 = digits.parse().map_err(|_| {
            self.pos = start;
            self.error("expected a non-negative integer exponent after '^'")
        })?;
        if exp > MAX_EXPONENT {
            self.pos = start;
            return Err(self.error(&format!("exponent {exp} exceeds {MAX_EXPONENT}")));
        }
        if negative && base.is_zero() {
            return Err(self.error("division by zero"));
        }
        let mut out = Rational::constant(1.0);
        for _ in 0..exp {
            out = self.bounded(out.mul(&base))?;
        }
        Ok(if negative { out.recip() } else { out })
    }
    fn atom(&mut self) -> Result<Rational, Error> {
        self.skip_ws();
        match self.peek() {
            Some('s') => {
                self.pos += 1;
                Ok(Rational {
                    num: vec![1.0, 0.0],
                    den: vec![1.0],
                })
            }
            Some('(') => {
                self.pos += 1;
                self.enter()?;
                let inner = self.expr()?;
                self.depth -= 1;
                self.skip_ws();
                if self.peek() != Some(')') {
                    return Err(self.error("expected ')'"));
                }
                self.pos += 1;
                Ok(inner)
            }
            Some(c) if c.is_ascii_digit() || c == '.' => self.number(),
            Some(c) => {
                Err(self.error(&format!("unexpected {c:?} (expected a number, 's' or '(')")))
            }
            None => Err(self.error("unexpected end of expression")),
        }
    }
    fn number(&mut self) -> Result<Rational, Error> {
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_ascii_digit() || c == '.') {
            self.pos += 1;
        }
        // Optional exponent: e / E followed by an optionally signed integer.
        if matches!(self.peek(), Some('e' | 'E')) {
            let save = self.pos;
            self.pos += 1;
            if matches!(self.peek(), Some('+' | '-')) {
                self.pos += 1;
            }
            if self.peek().is_some_and(|c| c.is_ascii_digit()) {
                while self.peek().is_some_and(|c| c.is_ascii_digit()) {
                    self.pos += 1;
                }
            } else {
                self.pos = save;
            }
        }
        let text: String = self.chars[start..self.pos].iter().collect();
        let v: f64 = text.parse().map_err(|_| {
            self.pos = start;
            self.error(&format!("bad number {text:?}"))
        })?;
        if !v.is_finite() {
            self.pos = start;
            return Err(self.error("number is not finite"));
        }
        Ok(Rational::constant(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_1() -> Result<(), Error> {
        let g = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?;
        assert_eq!(g.num, vec![1.0, -5.0, 1.0, -5.0]);
        // (s^2+3s+2)(s^2+2s+5) = s^4 + 5s^3 + 13s^2 + 19s + 10
        assert_eq!(g.den, vec![1.0, 5.0, 13.0, 19.0, 10.0]);
        Ok(())
    }

    #[test]
    fn precedence_and_implicit_products() -> Result<(), Error> {
        assert_eq!(parse_tf("-s^2 + 2s")?.num, vec![-1.0, 2.0, 0.0]);
        assert_eq!(parse_tf("1/(s+1)^2")?.den, vec![1.0, 2.0, 1.0]);
        assert_eq!(parse_tf("(s+1)^-1")?.den, vec![1.0, 1.0]);
        assert_eq!(parse_tf("2.5e-1")?.num, vec![0.25]);
        let g = parse_tf("1/s + 1/(s+1)")?; // (2s + 1) / (s^2 + s)
        assert_eq!(g.num, vec![2.0, 1.0]);
        assert_eq!(g.den, vec![1.0, 1.0, 0.0]);
        Ok(())
    }

    #[test]
    fn bad_expressions_name_the_problem() {
        for (expr, pos) in [
            ("(s+1", 4),
            ("s+", 2),
            ("s/0", 2),
            ("s^x", 2),
            ("x+1", 0),
            ("", 0),
        ] {
            match parse_tf(expr) {
                Err(Error::Parse { position, .. }) => assert_eq!(position, pos, "{expr}"),
                other => panic!("{expr}: expected a parse error, got {other:?}"),
            }
        }
    }

    // Regressions found while fuzzing (issue 16): each used to overflow the stack,
    // build an enormous polynomial, or carry an overflow into the result.
    #[test]
    fn regression_deep_nesting_is_an_error_not_a_stack_overflow() {
        let deep = format!("{}s{}", "(".repeat(100_000), ")".repeat(100_000));
        assert!(matches!(parse_tf(&deep), Err(Error::Parse { .. })));
        let signs = format!("{}s", "-".repeat(100_000));
        assert!(matches!(parse_tf(&signs), Err(Error::Parse { .. })));
        // Nesting within the limit still parses.
        let ok = format!("1/{}s+1{}", "(".repeat(20), ")".repeat(20));
        assert!(parse_tf(&ok).is_ok());
    }

    #[test]
    fn regression_repeated_powers_are_bounded_in_degree() -> Result<(), Error> {
        match parse_tf("((s+1)^64)^64") {
            Err(Error::Parse { message, .. }) => assert!(message.contains("degree"), "{message}"),
            other => panic!("expected a degree error, got {other:?}"),
        }
        assert_eq!(parse_tf("(s+1)^64")?.num.len(), 65);
        Ok(())
    }

    #[test]
    fn regression_overflowing_coefficients_are_a_parse_error() {
        for expr in [
            "1e308*1e308",
            "1/(1e308*s*1e308)",
            "(1e200*s+1)^2*(1e200*s+1)^2",
        ] {
            assert!(
                matches!(parse_tf(expr), Err(Error::Parse { .. })),
                "{expr}: {:?}",
                parse_tf(expr)
            );
        }
    }
}

/// Fuzzing with random and grammar-shaped input (bounded: a few thousand cases,
/// about a second): the parser returns a transfer function with finite
/// coefficients or a [`Error::Parse`], and never panics or loops.
#[cfg(test)]
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    fn check(expr: &str) -> Result<(), TestCaseError> {
        match parse_tf(expr) {
            Ok(tf) => {
                prop_assert!(!tf.den.is_empty());
                prop_assert!(tf.num.iter().chain(&tf.den).all(|v| v.is_finite()));
                prop_assert!(tf.num.len() <= MAX_DEGREE + 1 && tf.den.len() <= MAX_DEGREE + 1);
                // Realising it never panics either (improper is a typed error).
                let _ = tf.to_ss();
            }
            Err(Error::Parse { position, .. }) => {
                prop_assert!(position <= expr.chars().count());
            }
            Err(other) => prop_assert!(false, "{expr:?}: untyped error {other:?}"),
        }
        Ok(())
    }

    /// Expressions built from the grammar, so most reach deep into the parser.
    fn grammar() -> impl Strategy<Value = String> {
        let leaf = prop_oneof![
            Just("s".to_string()),
            (0.0f64..1e3).prop_map(|v| format!("{v}")),
            "[0-9]{1,3}(\\.[0-9]{0,3})?(e[-+]?[0-9]{1,3})?",
        ];
        leaf.prop_recursive(6, 64, 4, |inner| {
            prop_oneof![
                (inner.clone(), "[-+*/ ]", inner.clone())
                    .prop_map(|(a, op, b)| format!("{a}{op}{b}")),
                inner.clone().prop_map(|a| format!("({a})")),
                (inner.clone(), 0u32..80).prop_map(|(a, k)| format!("({a})^{k}")),
                (inner.clone(), 0u32..5).prop_map(|(a, k)| format!("({a})^-{k}")),
                inner.prop_map(|a| format!("-{a}")),
            ]
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 4000, ..ProptestConfig::default() })]

        #[test]
        fn random_text_never_panics(expr in "[-+*/^()sSe0-9. \\t]{0,48}") {
            check(&expr)?;
        }

        #[test]
        fn arbitrary_unicode_never_panics(expr in any::<String>()) {
            check(&expr)?;
        }

        #[test]
        fn grammar_shaped_input_never_panics(expr in grammar()) {
            check(&expr)?;
        }
    }
}
